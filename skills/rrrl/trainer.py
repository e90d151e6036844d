"""The RRRL training loop (the paper's Algorithm 1) for any gymnasium-style environment.

The environment owns the α guard: at each step it either executes the RL action (``α = 1``,
the part is inside the region of radius D around the DFP) or runs its fixed position policy
π_H and ignores the action (``α = 0``), and reports which in ``info["alpha"]``. Only α = 1
steps are stored: π_H's motion is not one of the discrete force actions, so a transition
``(s, a, r, s')`` labelled with the proposed ``a`` would teach the Q-network an effect that the
action did not have. Gradient updates and target syncs follow env steps, as in Algorithm 1.

Episode-end ``terminated`` (insertion succeeded or failed for good) stops bootstrapping;
``truncated`` (k_max reached) does not, since the state itself is not terminal.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import torch

from tendtree.skills.config_io import to_dict
from tendtree.skills.errors import ConfigError
from tendtree.skills.rrrl.actions import WrenchNormaliser
from tendtree.skills.rrrl.demonstrations import DemoStep
from tendtree.skills.rrrl.dqn import DoubleDQN, DQNConfig
from tendtree.skills.rrrl.learner import Learner
from tendtree.skills.rrrl.replay import PrioritizedReplayBuffer


class Env(Protocol):
    """What the trainer needs of an environment (gymnasium's ``Env`` API, discrete actions).

    ``action_space.n`` gives the number of actions; ``info`` of ``step`` carries ``"alpha"``
    (0 or 1, default 1) and, at the last step of an episode, ``"success"`` (bool).
    """

    action_space: Any

    def reset(self, *, seed: int | None = None) -> tuple[np.ndarray, dict[str, Any]]: ...

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]: ...


@dataclass(frozen=True)
class EpisodeStats:
    """Summary of one training episode, passed to the ``on_episode`` callback.

    Attributes:
        episode: episode index, from 0.
        success: ``info["success"]`` at the episode's last step.
        episode_return: sum of the rewards of all its steps (π_H steps included).
        length: number of env steps.
        rl_steps: steps in which the RL policy acted (α = 1), i.e. transitions stored.
        epsilon: exploration rate at the episode's last step.
        env_steps: env steps since the start of training.
        updates: gradient updates since the start of training.
        loss: loss of the last update (NaN before learning starts).
    """

    episode: int
    success: bool
    episode_return: float
    length: int
    rl_steps: int
    epsilon: float
    env_steps: int
    updates: int
    loss: float


@dataclass
class TrainResult:
    """Per-episode record of a training run, and the trained agent.

    Attributes:
        success: per-episode success flags.
        returns: per-episode returns.
        lengths: per-episode env steps.
        rl_steps: per-episode α = 1 steps.
        epsilon: per-episode exploration rate at the last step.
        agent: the trained agent (its online network is the policy).
        normaliser: the observation normaliser used, or None.
        config: the hyper-parameters used.
        seed: the seed of the run.
        env_steps: total env steps.
        stored_transitions: transitions put into the replay buffer (α = 1 steps).
        beta_steps: env steps over which β was annealed.
        wall_time_s: wall-clock duration of ``train`` (reporting only) [s].
        learner_time_s: wall-clock time outside ``env.reset``, ``env.step`` and
            ``on_episode``: action selection, replay and updates (reporting only) [s].
        buffer: the replay buffer at the end of training (for inspection).
        demo_transitions: demonstration transitions put into the buffer before training.
    """

    success: list[bool] = field(default_factory=list)
    returns: list[float] = field(default_factory=list)
    lengths: list[int] = field(default_factory=list)
    rl_steps: list[int] = field(default_factory=list)
    epsilon: list[float] = field(default_factory=list)
    agent: DoubleDQN | None = None
    normaliser: WrenchNormaliser | None = None
    config: DQNConfig | None = None
    seed: int = 0
    env_steps: int = 0
    stored_transitions: int = 0
    beta_steps: int = 0
    wall_time_s: float = 0.0
    learner_time_s: float = 0.0
    buffer: PrioritizedReplayBuffer | None = None
    demo_transitions: int = 0

    def success_rate(self, last: int | None = None) -> float:
        """Fraction of successful episodes, over the ``last`` ones if given."""
        flags = self.success[-last:] if last else self.success
        return float(np.mean(flags)) if flags else 0.0

    def summary(self) -> dict[str, Any]:
        """Plain-data summary (for a checkpoint's ``training`` entry or a JSON report)."""
        n = len(self.success)
        return {
            "episodes": n,
            "seed": self.seed,
            "env_steps": self.env_steps,
            "stored_transitions": self.stored_transitions,
            "demo_transitions": self.demo_transitions,
            "updates": self.agent.n_updates if self.agent is not None else 0,
            "success_rate": self.success_rate(),
            "success_rate_last_20": self.success_rate(min(20, n)),
            "mean_return": float(np.mean(self.returns)) if n else 0.0,
            "mean_length": float(np.mean(self.lengths)) if n else 0.0,
            "beta_steps": self.beta_steps,
            "wall_time_s": self.wall_time_s,
            "learner_time_s": self.learner_time_s,
            "dqn_config": to_dict(self.config) if self.config is not None else {},
        }


@contextmanager
def torch_single_thread() -> Iterator[None]:
    """Run torch on one intra-op thread, then restore the previous count.

    For 64 × 6 → 64 → 64 → 4 networks thread start-up costs more than it saves, the machines
    running training are shared, and one thread makes float reductions happen in one fixed
    order, so a seeded run gives bit-identical numbers whatever the core count.
    """
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


def train(
    env: Env,
    dqn_config: DQNConfig | None = None,
    episodes: int = 200,
    seed: int = 0,
    on_episode: Callable[[int, EpisodeStats], None] | None = None,
    *,
    k_max: int | None = None,
    beta_steps: int | None = None,
    normaliser: WrenchNormaliser | None = None,
    init_network: Mapping[str, torch.Tensor] | None = None,
    demonstrations: Sequence[DemoStep] = (),
) -> TrainResult:
    """Train a Double DQN with prioritized replay on ``env`` for ``episodes`` episodes.

    The same seed gives the same result: the seed goes to the first ``env.reset`` and, through
    three independent child streams, to the network initialisation, the ε-greedy choices and
    the replay sampling.

    Args:
        env: gymnasium-style environment with a discrete action space (see :class:`Env`).
        dqn_config: hyper-parameters; defaults to ``DQNConfig()``.
        episodes: number of episodes M (paper: 200).
        seed: seed of the run.
        on_episode: called as ``on_episode(episode_index, stats)`` after each episode.
        k_max: steps per episode used to size the β annealing (``episodes × k_max``); defaults
            to ``env.k_max`` or ``env.spec.max_episode_steps``.
        beta_steps: env steps over which β is annealed to its end value; overrides
            ``episodes × k_max``.
        normaliser: applied to every observation before the agent sees it (e.g. a
            :class:`WrenchNormaliser` for raw wrenches); None passes observations unchanged.
        init_network: Q-network weights to start from (fine-tuning a trained policy; its
            layer widths must be ``dqn_config.hidden_sizes``); None: a seeded random start.
        demonstrations: recorded steps (raw states, normalised here) put into the replay buffer
            for good before the first episode, followed by ``demo_pretrain_updates`` updates
            on them (DQfD; :mod:`tendtree.skills.rrrl.demonstrations`).

    Raises:
        ConfigError: bad counts, a non-discrete action space, or ``init_network`` that does not
            fit the network (named layer and shapes).
    """
    config = dqn_config if dqn_config is not None else DQNConfig()
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ConfigError(f"episodes must be a positive integer, got {episodes!r}")
    n_actions = getattr(getattr(env, "action_space", None), "n", None)
    if n_actions is None:
        raise ConfigError("env.action_space must be discrete (have an 'n' attribute)")
    anneal = beta_steps if beta_steps is not None else episodes * _episode_steps(env, k_max)
    if isinstance(anneal, bool) or not isinstance(anneal, int) or anneal < 1:
        raise ConfigError(f"beta_steps must be a positive integer, got {anneal!r}")

    def observe(obs: np.ndarray) -> np.ndarray:
        x = normaliser(obs) if normaliser is not None else obs
        return np.asarray(x, dtype=np.float32).reshape(-1)

    result = TrainResult(normaliser=normaliser, config=config, seed=seed, beta_steps=anneal)
    start = time.perf_counter()
    outside_time = 0.0

    with torch_single_thread():
        t0 = time.perf_counter()
        obs_raw, _ = env.reset(seed=seed)
        outside_time += time.perf_counter() - t0
        obs = observe(obs_raw)
        learner = Learner(obs.size, int(n_actions), config, seed, anneal, init_network=init_network)
        agent = learner.agent
        result.agent = agent
        result.buffer = learner.buffer
        result.demo_transitions = learner.add_demonstrations(
            st._replace(obs=observe(st.obs), next_obs=observe(st.next_obs)) for st in demonstrations
        )

        for episode in range(episodes):
            if episode > 0:
                t0 = time.perf_counter()
                obs_raw, _ = env.reset()  # gymnasium: seed once, the env's RNG continues
                outside_time += time.perf_counter() - t0
                obs = observe(obs_raw)
            episode_return, length, rl_steps = 0.0, 0, 0
            success = False
            while True:
                action = learner.act(obs)
                t0 = time.perf_counter()
                next_raw, reward, terminated, truncated, info = env.step(action)
                outside_time += time.perf_counter() - t0
                next_obs = observe(next_raw)
                alpha = int(info.get("alpha", 1))
                rl_steps += learner.observe(obs, action, reward, next_obs, terminated, alpha)
                episode_return += float(reward)
                length += 1
                obs = next_obs
                if terminated or truncated:
                    learner.end_episode()  # n-step chains cut by k_max are stored now
                    success = bool(info.get("success", False))
                    break
            epsilon = learner.epsilon
            step = learner.step

            result.success.append(success)
            result.returns.append(episode_return)
            result.lengths.append(length)
            result.rl_steps.append(rl_steps)
            result.epsilon.append(epsilon)
            if on_episode is not None:
                t0 = time.perf_counter()
                on_episode(
                    episode,
                    EpisodeStats(
                        episode=episode,
                        success=success,
                        episode_return=episode_return,
                        length=length,
                        rl_steps=rl_steps,
                        epsilon=epsilon,
                        env_steps=step,
                        updates=agent.n_updates,
                        loss=agent.last_loss,
                    ),
                )
                outside_time += time.perf_counter() - t0

    result.env_steps = step
    result.stored_transitions = sum(result.rl_steps)
    result.wall_time_s = time.perf_counter() - start
    result.learner_time_s = result.wall_time_s - outside_time
    return result


def _episode_steps(env: Env, k_max: int | None) -> int:
    """Expected steps per episode for the β schedule: k_max, env.k_max or the spec's limit."""
    if k_max is not None:
        return k_max
    for value in (
        getattr(env, "k_max", None),
        getattr(getattr(env, "spec", None), "max_episode_steps", None),
    ):
        if isinstance(value, int) and not isinstance(value, bool) and value > 0:
            return value
    raise ConfigError(
        "cannot size the β annealing: pass k_max or beta_steps, or give the env a 'k_max' "
        "attribute or a spec with max_episode_steps"
    )
