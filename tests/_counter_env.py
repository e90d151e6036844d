"""A counting environment for tests of what the trainer stores."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np


class Counter(gym.Env):
    """Observation (episode, t); reward 10 e + t; π_H acts at t = 2 of every third episode;
    odd episodes terminate after step t = 3, the others are truncated after t = 4."""

    def __init__(self) -> None:
        self.action_space = gym.spaces.Discrete(2)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (2,), np.float64)
        self.episode, self.t = -1, 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.episode, self.t = self.episode + 1, 0
        return np.array([self.episode, 0.0]), {}

    def pi_h(self, episode: int, t: int) -> bool:
        return episode % 3 == 0 and t == 2

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        e, t = self.episode, self.t
        r = 10.0 * e + t
        self.t += 1
        terminated = e % 2 == 1 and t == 3
        truncated = not terminated and t == 4
        info = {"alpha": 0 if self.pi_h(e, t) else 1, "success": terminated}
        return np.array([e, self.t], float), r, terminated, truncated, info
