"""Demonstrations recorded in simulation by a demonstrator that knows where the bore is.

At every decision :meth:`InsertionEnv.oracle_action` picks the action whose lateral force points
most nearly from the TCP to the true seated pose. Its searches, with the states, rewards and
α the learner would see, become :class:`DemoStep` s for the replay buffer (DQfD). π_H and the
spiral move in ways that are not one of the discrete actions, so their motions cannot be
demonstrations of them; this demonstrator acts in the learner's own action set. It needs
simulator truth, so it exists only here; the searches it records cost env steps like any other,
and a benchmark counts them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tendtree.sim.insertion_env import InsertionEnv
from tendtree.skills.errors import ConfigError
from tendtree.skills.rrrl.demonstrations import DemoStep


@dataclass
class Demonstrations:
    """Recorded demonstration searches.

    Attributes:
        steps: every step, in order; ``last`` marks each search's end.
        success: per-search success.
        env_steps: decisions taken (α = 0 steps included).
    """

    steps: list[DemoStep] = field(default_factory=list)
    success: list[bool] = field(default_factory=list)
    env_steps: int = 0


def collect_demonstrations(env: InsertionEnv, episodes: int, seed: int) -> Demonstrations:
    """Record ``episodes`` searches of the bore-aware demonstrator on ``env``.

    Args:
        env: the environment (its RNG is reseeded with ``seed``).
        episodes: searches to record.
        seed: seed of the first ``env.reset``.

    Raises:
        ConfigError: ``episodes`` not a positive integer.
    """
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ConfigError(f"demonstration episodes must be a positive integer, got {episodes!r}")
    demos = Demonstrations()
    obs, _ = env.reset(seed=seed)
    for i in range(episodes):
        if i:
            obs, _ = env.reset()
        while True:
            action = env.oracle_action()
            next_obs, reward, terminated, truncated, info = env.step(action)
            last = terminated or truncated
            demos.steps.append(
                DemoStep(
                    np.asarray(obs, np.float64),
                    action,
                    float(reward),
                    np.asarray(next_obs, np.float64),
                    bool(terminated),
                    bool(last),
                    int(info["alpha"]),
                )
            )
            demos.env_steps += 1
            obs = next_obs
            if last:
                demos.success.append(bool(info["success"]))
                break
    return demos
