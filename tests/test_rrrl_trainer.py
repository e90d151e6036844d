"""RRRL trainer: α-gated storage, seeded determinism, and learning on a toy "find the hole" task."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch

from tendtree.skills.errors import ConfigError
from tendtree.skills.rrrl.actions import PAPER_4, WrenchNormaliser, reward
from tendtree.skills.rrrl.checkpoint import Policy, save_checkpoint
from tendtree.skills.rrrl.dqn import DQNConfig
from tendtree.skills.rrrl.trainer import EpisodeStats, train


class FindTheHole(gym.Env):
    """2-D toy search: the part starts 2–4 mm from the hole in a random direction.

    The observation is a wrench-like vector [N, N·m]: a steady push ``Fz ≈ 10 N`` and moments
    that point towards the hole (as when a tilted part presses on the rim), all with noise. The
    four actions are the signs of the paper's set (±Fx, ±Fy, +Fz): each moves the part 0.5 mm
    along x and y. Success when both offsets are below 0.5 mm (a square hole); at most ``k_max``
    steps. Reward: eq. (9) via :func:`reward`. With ``radius_d_mm``, a step starting outside
    that radius is taken by a fixed position policy (1 mm straight towards the hole, not one of
    the actions) and reported as ``alpha = 0``.
    """

    k_max = 20
    step_mm = 0.5
    tolerance_mm = 0.5

    def __init__(self, noise: float = 1.0, radius_d_mm: float | None = None) -> None:
        self.noise = noise
        self.radius_d_mm = radius_d_mm
        self.action_space = gym.spaces.Discrete(4)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (6,), np.float64)
        self.offset_mm = np.zeros(2)
        self.k = 0
        self.rl_obs: list[np.ndarray] = []  # observations at which the RL policy acted

    def _wrench(self) -> np.ndarray:
        dx, dy = self.offset_mm
        n = self.noise * self.np_random.normal(size=6)
        return np.array(
            [0.5 * n[0], 0.5 * n[1], 10.0 + 0.5 * n[2], -0.3 * np.tanh(dy) + 0.05 * n[3],
             0.3 * np.tanh(dx) + 0.05 * n[4], 0.05 * n[5]]
        )  # fmt: skip

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        r = self.np_random.uniform(2.0, 4.0)
        theta = self.np_random.uniform(0.0, 2.0 * np.pi)
        self.offset_mm = r * np.array([np.cos(theta), np.sin(theta)])
        self.k = 0
        self._obs = self._wrench()
        return self._obs, {}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        distance = float(np.linalg.norm(self.offset_mm))
        alpha = 1 if self.radius_d_mm is None or distance < self.radius_d_mm else 0
        if alpha:
            self.rl_obs.append(self._obs)
            self.offset_mm = self.offset_mm - self.step_mm * PAPER_4.wrenches[action, :2]
        else:
            self.offset_mm = self.offset_mm * (1.0 - 1.0 / distance)
        self.k += 1
        success = bool(np.all(np.abs(self.offset_mm) < self.tolerance_mm))
        cp = np.array([*self.offset_mm, 0.0]) * 1e-3
        r = reward(success, self.k, self.k_max, cp, np.zeros(3))
        truncated = not success and self.k >= self.k_max
        self._obs = self._wrench()
        return self._obs, r, success, truncated, {"alpha": alpha, "success": success}


def run_policy(env: FindTheHole, choose: Any, episodes: int, seed: int) -> float:
    """Success rate of ``choose(obs) -> action`` over ``episodes`` episodes."""
    successes = 0
    obs, _ = env.reset(seed=seed)
    for _ in range(episodes):
        while True:
            obs, _, terminated, truncated, info = env.step(choose(obs))
            if terminated or truncated:
                successes += info["success"]
                obs, _ = env.reset()
                break
    return successes / episodes


# A short run: shorter warm-up and ε decay than the defaults (which are sized for 200 x 50 steps).
FAST = DQNConfig(lr=1e-3, learning_starts=64, target_sync_steps=50, epsilon_decay_steps=1000)


def test_random_policy_rarely_finds_the_hole() -> None:
    rng = np.random.default_rng(0)
    rate = run_policy(FindTheHole(), lambda obs: int(rng.integers(4)), 400, seed=7)
    # Measured 0.10 (0.106 over 1000 episodes): the level the learning test must beat clearly.
    assert rate <= 0.25


def test_trained_policy_finds_the_hole(tmp_path: Path) -> None:
    normaliser = WrenchNormaliser()
    result = train(FindTheHole(), FAST, episodes=150, seed=0, normaliser=normaliser)
    assert result.agent is not None
    path = save_checkpoint(
        tmp_path / "toy.pt",
        result.agent,
        action_set=PAPER_4,
        normaliser=normaliser,
        radius_d_m=0.005,
        k_max=FindTheHole.k_max,
        training=result.summary(),
    )
    policy = Policy.from_file(path, expected_action_set="paper_4")
    # Greedy, through the checkpoint, on unseen start offsets. Measured 1.00 for training seeds
    # 0-7 (random policy 0.10).
    rate = run_policy(FindTheHole(), policy.act, 200, seed=123)
    assert rate >= 0.9
    assert result.success_rate(last=30) >= 0.8  # training episodes succeed too, with ε = 0.05
    assert np.mean(result.lengths[-30:]) < np.mean(result.lengths[:30])
    assert policy.checkpoint.training["episodes"] == 150


def test_same_seed_gives_identical_runs_and_other_seed_does_not() -> None:
    config = FAST.replace(learning_starts=32)

    def run(seed: int) -> tuple[Any, np.ndarray]:
        result = train(FindTheHole(), config, episodes=12, seed=seed, normaliser=WrenchNormaliser())
        assert result.agent is not None
        weights = np.concatenate(
            [p.detach().numpy().ravel() for p in result.agent.q_network.parameters()]
        )
        return result, weights

    a, wa = run(3)
    b, wb = run(3)
    c, wc = run(4)
    assert a.agent is not None and a.agent.n_updates > 0  # the runs did learn something
    assert a.returns == b.returns and a.lengths == b.lengths and a.success == b.success
    assert a.epsilon == b.epsilon
    np.testing.assert_array_equal(wa, wb)
    assert a.returns != c.returns
    assert not np.array_equal(wa, wc)


def test_only_rl_steps_are_stored() -> None:
    env = FindTheHole(radius_d_mm=3.0)
    normaliser = WrenchNormaliser()
    result = train(env, FAST, episodes=20, seed=1, normaliser=normaliser)
    assert result.buffer is not None
    stored = result.buffer.stored()
    n_rl = len(env.rl_obs)
    assert 0 < n_rl < result.env_steps  # π_H did act in some steps
    assert len(result.buffer) == n_rl == result.stored_transitions == sum(result.rl_steps)
    np.testing.assert_array_equal(stored.obs, normaliser(np.array(env.rl_obs)))
    # Successes end with an RL step and are terminal; time-limit ends are not (bootstrapped).
    assert 0 < stored.dones.sum() == sum(result.success) < len(result.success)


def test_schedules_and_callback() -> None:
    seen: list[tuple[int, EpisodeStats]] = []
    config = FAST.replace(epsilon_decay_steps=50, target_sync_steps=7)
    result = train(
        FindTheHole(), config, episodes=5, seed=0, on_episode=lambda i, s: seen.append((i, s))
    )
    assert [i for i, _ in seen] == [0, 1, 2, 3, 4]
    assert [s.length for _, s in seen] == result.lengths
    assert seen[-1][1].env_steps == result.env_steps == sum(result.lengths)
    # β is annealed over episodes × env.k_max unless told otherwise.
    assert result.beta_steps == 5 * FindTheHole.k_max
    steps = np.cumsum(result.lengths)
    expected_eps = [config.epsilon_at(int(s) - 1) for s in steps]
    np.testing.assert_allclose(result.epsilon, expected_eps)
    # One update per env step once learning_starts transitions are stored.
    assert result.agent is not None
    assert result.env_steps > config.learning_starts
    assert result.agent.n_updates == result.env_steps - config.learning_starts + 1
    assert train(FindTheHole(), config, episodes=1, beta_steps=777).beta_steps == 777


def test_c1_updates_per_step() -> None:
    config = FAST.replace(updates_per_step=3, learning_starts=10)
    result = train(FindTheHole(), config, episodes=3, seed=0)
    assert result.agent is not None
    assert result.agent.n_updates == 3 * (result.env_steps - 10 + 1)


def test_bad_arguments() -> None:
    with pytest.raises(ConfigError, match="episodes"):
        train(FindTheHole(), FAST, episodes=0)

    class NoHorizon(FindTheHole):
        k_max = None  # type: ignore[assignment]  # and no spec: the β horizon is unknown

    with pytest.raises(ConfigError, match="k_max"):
        train(NoHorizon(), FAST, episodes=1)


def test_fine_tuning_starts_from_the_given_network_and_keeps_its_skill() -> None:
    normaliser = WrenchNormaliser()
    trained = train(FindTheHole(), FAST, episodes=150, seed=0, normaliser=normaliser)
    assert trained.agent is not None
    weights = trained.agent.q_network.state_dict()
    # no update yet (learning starts later): the start is the given network, bit for bit
    frozen = train(
        FindTheHole(),
        FAST.replace(learning_starts=10_000, buffer_size=10_000),
        episodes=2,
        seed=5,
        normaliser=normaliser,
        init_network=weights,
    )
    assert frozen.agent is not None
    for k, v in frozen.agent.q_network.state_dict().items():
        assert torch.equal(v, weights[k])
    # fine-tuned greedily from the start: it succeeds from the first episodes, unlike a fresh
    # start whose first episodes explore at random (ε = 1)
    low_eps = FAST.replace(epsilon_start=0.05, epsilon_end=0.05)
    tuned = train(
        FindTheHole(), low_eps, episodes=20, seed=5, normaliser=normaliser, init_network=weights
    )
    fresh = train(FindTheHole(), FAST, episodes=20, seed=5, normaliser=normaliser)
    assert tuned.success_rate() >= 0.8 and tuned.success_rate() > fresh.success_rate() + 0.3


def test_an_initial_network_of_another_shape_is_refused() -> None:
    other = train(FindTheHole(), FAST.replace(hidden_sizes=(16, 16)), episodes=1, seed=0)
    assert other.agent is not None
    with pytest.raises(ConfigError, match="does not fit"):
        train(FindTheHole(), FAST, episodes=1, init_network=other.agent.q_network.state_dict())
