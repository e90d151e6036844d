"""Demonstrations (DQfD): kept in the replay buffer, their priority bonus, the large-margin loss,
pretraining, the trainer's use of them and the bore-aware demonstrator in the simulated cell."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from _counter_env import Counter

from tendtree.experiments.train import default_dqn_config, train_policy
from tendtree.sim.config import CellConfig
from tendtree.sim.insertion_env import InsertionEnv, InsertionEnvConfig
from tendtree.sim.oracle_demos import collect_demonstrations
from tendtree.skills.errors import ConfigError
from tendtree.skills.rrrl.checkpoint import Policy
from tendtree.skills.rrrl.demonstrations import DemoStep, margin_loss
from tendtree.skills.rrrl.dqn import DoubleDQN, DQNConfig
from tendtree.skills.rrrl.insertion import RRRLConfig
from tendtree.skills.rrrl.learner import Learner
from tendtree.skills.rrrl.replay import PrioritizedReplayBuffer
from tendtree.skills.rrrl.trainer import torch_single_thread, train


def _add(buf: PrioritizedReplayBuffer, x: float, demo: bool = False) -> int:
    return buf.add(np.array([x]), 0, x, np.array([x + 1]), False, demo=demo)


def test_demonstrations_are_never_overwritten_and_carry_a_priority_bonus() -> None:
    buf = PrioritizedReplayBuffer(1, capacity=5, alpha=1.0, demo_bonus=2.0)
    assert [_add(buf, x, demo=True) for x in (100, 101)] == [0, 1]
    slots = [_add(buf, x) for x in range(7)]
    assert slots == [2, 3, 4, 2, 3, 4, 2]  # the FIFO cycles over the slots after the demos
    stored = buf.stored()
    np.testing.assert_array_equal(stored.obs[:, 0], [100, 101, 6, 4, 5])
    np.testing.assert_array_equal(stored.demo, [1, 1, 0, 0, 0])
    # New: max priority (1) plus the bonus for demonstrations.
    np.testing.assert_allclose(buf.priorities(), [3.0, 3.0, 1.0, 1.0, 1.0])
    buf.update_priorities(np.array([0, 2]), np.array([0.5, -0.5]))
    np.testing.assert_allclose(buf.priorities()[:3], [0.5 + 1e-6 + 2.0, 3.0, 0.5 + 1e-6])
    assert buf.max_priority == 1.0  # the bonus does not raise what new own steps get
    batch = buf.sample(64, beta=0.4)
    np.testing.assert_array_equal(batch.demo, (batch.indices < 2).astype(np.float32))


def test_demonstrations_only_first_and_never_the_whole_buffer() -> None:
    buf = PrioritizedReplayBuffer(1, capacity=3)
    _add(buf, 0)
    with pytest.raises(ConfigError, match="before any own step"):
        _add(buf, 1, demo=True)
    buf = PrioritizedReplayBuffer(1, capacity=3)
    _add(buf, 0, demo=True)
    _add(buf, 1, demo=True)
    with pytest.raises(ConfigError, match="fill the replay buffer"):
        _add(buf, 2, demo=True)


def test_margin_loss_by_hand() -> None:
    q = torch.tensor([[1.0, 2.0, 0.5], [3.0, 0.0, 2.9]])
    j = margin_loss(q, torch.tensor([0, 0]), margin=0.8).numpy()
    # 1: max(1, 2.8, 1.3) - 1 = 1.8; 2: max(3, 0.8, 3.7) - 3 = 0.7.
    np.testing.assert_allclose(j, [1.8, 0.7], rtol=1e-6)
    # Zero once the demonstrated action leads by the margin.
    assert margin_loss(torch.tensor([[2.0, 1.0]]), torch.tensor([0]), 0.8).item() == 0.0


def test_the_update_adds_the_weighted_margin_loss_on_demonstration_samples_only() -> None:
    cfg = DQNConfig(hidden_sizes=(8, 8), demo_loss_weight=0.5, demo_margin=0.8, gamma=0.0)
    obs = np.random.default_rng(0).normal(size=(4, 3)).astype(np.float32)
    batch = (
        PrioritizedReplayBuffer(3)
        .stored()
        ._replace(
            obs=obs,
            actions=np.array([0, 1, 2, 0]),
            rewards=np.zeros(4, np.float32),
            next_obs=obs,
            dones=np.ones(4, np.float32),
            weights=np.ones(4, np.float32),
            indices=np.arange(4),
            steps=np.ones(4, np.float32),
            demo=np.array([1, 0, 1, 0], np.float32),
        )
    )
    a, b = DoubleDQN(3, 3, cfg, seed=1), DoubleDQN(3, 3, cfg, seed=1)
    with torch.no_grad():
        q = a.q_network(torch.as_tensor(obs))
    q_taken = q.gather(1, torch.as_tensor(batch.actions).unsqueeze(1)).squeeze(1)
    huber = torch.nn.functional.huber_loss(q_taken, torch.zeros(4), reduction="none")
    j_e = margin_loss(q, torch.as_tensor(batch.actions), 0.8)
    expected = (huber + 0.5 * torch.tensor([1.0, 0, 1, 0]) * j_e).mean().item()
    a.update(batch)
    b.update(batch._replace(demo=None))
    assert a.last_loss == pytest.approx(expected, rel=1e-5)
    assert b.last_loss == pytest.approx(huber.mean().item(), rel=1e-5)
    assert j_e[[0, 2]].sum() > 0  # the demonstration term did contribute


def _demo_steps(n: int, seed: int = 0) -> list[DemoStep]:
    """Searches of 4 steps on 2-D states; the expert's action is 0 if x > 0 else 1."""
    rng = np.random.default_rng(seed)
    steps = []
    for _ in range(n):
        for t in range(4):
            s, s2 = rng.normal(size=2), rng.normal(size=2)
            steps.append(DemoStep(s, int(s[0] <= 0), -1.0, s2, t == 3, t == 3))
    return steps


def test_pretraining_on_demonstrations_makes_the_demonstrated_actions_greedy() -> None:
    cfg = DQNConfig(demo_pretrain_updates=300, learning_starts=1, lr=3e-3)
    learner = Learner(2, 2, cfg, seed=0, beta_steps=100)
    steps = _demo_steps(25)
    with torch_single_thread():
        assert learner.add_demonstrations(steps) == 100
    assert learner.buffer.n_demo == 100 and learner.step == 0
    assert learner.agent.n_updates == 300
    greedy = [learner.agent.greedy(st.obs) for st in steps]
    agree = np.mean([g == st.action for g, st in zip(greedy, steps, strict=True)])
    assert agree >= 0.95
    untrained = Learner(2, 2, cfg, seed=0, beta_steps=100)
    before = np.mean([untrained.agent.greedy(st.obs) == st.action for st in steps])
    assert before < 0.8


def test_demonstrations_are_n_step_chains_that_stop_at_their_ends() -> None:
    learner = Learner(2, 2, DQNConfig(n_step=3, demo_pretrain_updates=0), seed=0, beta_steps=10)
    assert learner.add_demonstrations(_demo_steps(2)) == 8
    b = learner.buffer.stored()
    np.testing.assert_array_equal(b.steps, [3, 3, 2, 1] * 2)  # each search ends with a terminal
    np.testing.assert_array_equal(b.dones, [0, 1, 1, 1] * 2)
    np.testing.assert_allclose(b.rewards[:4], [-1.75, -1.75, -1.5, -1.0])
    assert learner.agent.n_updates == 0


def test_the_trainer_puts_normalised_demonstrations_first() -> None:
    env = Counter()
    demos = _demo_steps(3)
    demos = [d._replace(obs=np.array([50.0, 1.0]), next_obs=np.array([50.0, 2.0])) for d in demos]
    cfg = DQNConfig(learning_starts=8, batch_size=4, demo_pretrain_updates=20)
    result = train(
        env, cfg, episodes=3, seed=0, k_max=5, normaliser=lambda x: 2 * x, demonstrations=demos
    )
    assert result.buffer is not None and result.demo_transitions == 12
    b = result.buffer.stored()
    np.testing.assert_array_equal(b.demo[:12], 1)
    np.testing.assert_array_equal(b.obs[:12], [[100.0, 2.0]] * 12)
    assert b.demo[12:].sum() == 0 and len(b.obs) == 12 + result.stored_transitions
    assert result.summary()["demo_transitions"] == 12


def test_the_bore_aware_demonstrator_seats_the_part_in_the_simulated_cell() -> None:
    env = InsertionEnv(
        CellConfig(), RRRLConfig(radius_d_m=0.007), InsertionEnvConfig(offset_mm=(3.0, 4.0))
    )
    demos = collect_demonstrations(env, 2, seed=5)
    assert demos.success == [True, True]
    assert len(demos.steps) == demos.env_steps and [s.last for s in demos.steps].count(True) == 2
    assert demos.steps[-1].terminated and all(s.alpha == 1 for s in demos.steps)
    # The first decision pushes from the start towards the bore: its lateral force, in the
    # base frame, points along -δP (the part was moved by δP from above the bore).
    first = demos.steps[0]
    env.reset(seed=5)
    f_task = env.rrrl.actions.wrenches[first.action, :3]
    f_base = env.base_T_task[:3, :3] @ f_task
    towards = -(env._holder_R @ np.r_[env.offset_m, 0.0])
    assert f_base[:2] @ towards[:2] > 0.5 * np.linalg.norm(towards[:2]) * np.linalg.norm(f_base[:2])
    with pytest.raises(ConfigError, match="positive integer"):
        collect_demonstrations(env, 0, seed=5)


def test_train_policy_records_the_demonstrations_in_the_checkpoint(tmp_path: Path) -> None:
    dqn = default_dqn_config().replace(demo_pretrain_updates=5, learning_starts=1)
    rep = train_policy(
        episodes=1, seed=3, demo_episodes=1, dqn=dqn, rrrl=RRRLConfig(radius_d_m=0.007),
        out=tmp_path / "p.pt",
    )  # fmt: skip
    s = rep.summary
    assert (s["demo_episodes"], s["demo_success"]) == (1, 1)
    assert s["demo_transitions"] == s["demo_env_steps"] > 0  # every step α = 1, n = 1
    assert rep.checkpoint is not None
    training = Policy.from_file(rep.checkpoint).checkpoint.training
    assert training["demo_env_steps"] == s["demo_env_steps"]
    assert training["dqn_config"]["demo_pretrain_updates"] == 5
