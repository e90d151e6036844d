"""n-step returns: the accumulator by hand, and the transitions the trainer stores with it."""

from __future__ import annotations

import numpy as np
import pytest
from _counter_env import Counter

from tendtree.skills.errors import ConfigError
from tendtree.skills.rrrl.dqn import DQNConfig
from tendtree.skills.rrrl.learner import Learner
from tendtree.skills.rrrl.nstep import NStepAccumulator
from tendtree.skills.rrrl.trainer import train


def s(t: float) -> np.ndarray:
    return np.array([t, 0.0])


def test_a_chain_of_five_steps_with_n_3_then_cut() -> None:
    acc = NStepAccumulator(3, gamma=0.5)
    rewards = [1.0, 2.0, 4.0, 8.0, 16.0]
    out = []
    for t, r in enumerate(rewards):
        out += acc.push(s(t), t % 4, r, s(t + 1), terminated=False)
    assert len(out) == 3 and len(acc) == 2
    out += acc.flush()
    assert len(acc) == 0
    starts = [int(o.obs[0]) for o in out]
    ends = [int(o.next_obs[0]) for o in out]
    assert starts == [0, 1, 2, 3, 4] and ends == [3, 4, 5, 5, 5]
    assert [o.steps for o in out] == [3, 3, 3, 2, 1]
    assert [o.action for o in out] == [0, 1, 2, 3, 0]
    # R = r_t + 0.5 r_{t+1} + 0.25 r_{t+2}, fewer terms after the cut.
    assert [o.reward for o in out] == [1 + 1 + 1, 2 + 2 + 2, 4 + 4 + 4, 8 + 8, 16]
    assert not any(o.done for o in out)


def test_a_terminal_step_ends_every_pending_transition_without_bootstrap() -> None:
    acc = NStepAccumulator(3, gamma=0.5)
    out = []
    for t, r in enumerate([1.0, 2.0, 4.0]):
        out += acc.push(s(t), 0, r, s(t + 1), terminated=False)
    out += acc.push(s(3), 1, 8.0, s(4), terminated=True)
    assert [int(o.obs[0]) for o in out] == [0, 1, 2, 3]
    assert [int(o.next_obs[0]) for o in out] == [3, 4, 4, 4]
    assert [o.done for o in out] == [False, True, True, True]
    assert [o.steps for o in out] == [3, 3, 2, 1]
    assert [o.reward for o in out] == [3.0, 2 + 2 + 2, 4 + 4, 8]
    assert acc.flush() == []


def test_one_step_returns_pass_every_transition_through() -> None:
    acc = NStepAccumulator(1, gamma=0.5)
    (o,) = acc.push(s(0), 2, -0.25, s(1), terminated=False)
    assert (o.action, o.reward, o.done, o.steps, o.next_obs[0]) == (2, -0.25, False, 1, 1.0)
    (o,) = acc.push(s(1), 3, 1.0, s(2), terminated=True)
    assert o.done and o.steps == 1
    assert acc.flush() == []


@pytest.mark.parametrize("n", [0, 2.5, True])
def test_bad_n_is_refused(n: object) -> None:
    with pytest.raises(ConfigError, match="n_step"):
        NStepAccumulator(n, gamma=0.5)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="n_step"):
        DQNConfig(n_step=n)  # type: ignore[arg-type]


def test_the_learner_breaks_the_chain_at_a_pi_h_step_and_at_the_episode_end() -> None:
    learner = Learner(2, 4, DQNConfig(n_step=3, learning_starts=100), seed=0, beta_steps=10)
    learner.observe(s(0), 0, 1.0, s(1), terminated=False)
    learner.observe(s(1), 1, 2.0, s(2), terminated=False)
    assert len(learner.buffer) == 0  # the chain is shorter than n
    learner.observe(s(2), 2, 4.0, s(3), terminated=False, alpha=0)  # π_H moved
    stored = learner.buffer.stored()
    np.testing.assert_array_equal(stored.obs[:, 0], [0, 1])
    np.testing.assert_array_equal(stored.next_obs[:, 0], [2, 2])  # bootstrap where π_H began
    np.testing.assert_array_equal(stored.steps, [2, 1])
    np.testing.assert_allclose(stored.rewards, [1 + 0.5 * 2, 2])
    learner.observe(s(3), 3, 8.0, s(4), terminated=False)
    learner.end_episode()  # cut at k_max: stored, bootstrapping
    learner.end_episode()  # nothing pending: a no-op
    stored = learner.buffer.stored()
    assert len(learner.buffer) == 3 and learner.step == 4
    assert (stored.obs[2, 0], stored.next_obs[2, 0], stored.steps[2]) == (3, 4, 1)
    assert stored.dones.sum() == 0


def test_the_trainer_stores_each_rl_step_once_as_an_n_step_transition_of_its_episode() -> None:
    env = Counter()
    gamma, n = 0.5, 3
    config = DQNConfig(n_step=n, gamma=gamma, learning_starts=8, batch_size=4)
    result = train(env, config, episodes=7, seed=0, k_max=5)
    assert result.buffer is not None
    b = result.buffer.stored()
    starts = [(int(e), int(t)) for e, t in b.obs]
    rl_steps = [(e, t) for e in range(7) for t in range(4 if e % 2 else 5) if not env.pi_h(e, t)]
    assert sorted(starts) == rl_steps  # every α = 1 step exactly once, no π_H step
    for (e, t), (e2, t2), k, r, done in zip(
        starts, b.next_obs, b.steps, b.rewards, b.dones, strict=True
    ):
        assert e2 == e and t2 == t + k and 1 <= k <= n  # never across an episode
        chain = range(t, t + int(k))
        assert not any(env.pi_h(e, i) for i in chain)  # never across a π_H step
        assert r == pytest.approx(sum(gamma ** (i - t) * (10 * e + i) for i in chain))
        assert bool(done) == (e % 2 == 1 and t2 == 4)  # only a true end stops bootstrapping
        if k < n:  # a short chain ends at the episode's end or where π_H took over
            assert t2 in (4, 5) or env.pi_h(e, int(t2))
    assert result.agent is not None and result.agent.n_updates > 0
