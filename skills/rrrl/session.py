"""A learning-by-exploration run on a robot: the learner, its checkpoint every episode, resume.

The training tree (:mod:`tendtree.trees.exploration_training`) runs one RRRL search per episode
with learning on; after each episode :meth:`LearningSession.end_episode` writes the policy
checkpoint (atomically: a crash never leaves half a file), whose ``training.online`` entry
records the episodes done, the env steps, the per-episode success and the seed. Starting a
session on an existing checkpoint resumes it: the network, the step counter (so ε and β go on
along their schedules) and the record continue. The replay buffer is not saved: a resumed run
refills it (``learning_starts`` transitions before its first update).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from tendtree.skills.config_io import to_dict
from tendtree.skills.errors import ConfigError
from tendtree.skills.rrrl.checkpoint import Policy, save_checkpoint
from tendtree.skills.rrrl.dqn import DQNConfig
from tendtree.skills.rrrl.insertion import RRRLConfig
from tendtree.skills.rrrl.learner import Learner


class LearningSession:
    """The learner of a run on a robot and its checkpoint file.

    Args:
        rrrl: the search's parameters (policy fields included).
        dqn: the learner's hyper-parameters.
        checkpoint: where the policy is written after every episode; if it exists, the run
            resumes from it (its policy fields must match ``rrrl``).
        seed: seed of the learner's streams (a resumed run draws from ``seed + episodes``).
        episodes_planned: the episodes of the whole run (sizes the β annealing).
        init: a policy to start from when ``checkpoint`` does not exist yet (fine-tuning).
    """

    def __init__(
        self,
        rrrl: RRRLConfig,
        dqn: DQNConfig,
        checkpoint: str | os.PathLike[str],
        *,
        seed: int = 0,
        episodes_planned: int = 50,
        init: str | os.PathLike[str] | None = None,
    ) -> None:
        self.rrrl = rrrl
        self.dqn = dqn
        self.path = Path(checkpoint)
        self.seed = int(seed)
        self.normaliser = rrrl.normaliser
        self.success: list[bool] = []
        self.returns: list[float] = []
        start_step = 0
        init_network = None
        source = self.path if self.path.exists() else (Path(init) if init is not None else None)
        if source is not None:
            ckpt = Policy.from_file(source, expected_action_set=rrrl.actions).checkpoint
            rrrl.check_matches(ckpt)
            init_network = ckpt.state_dict
            if source == self.path:
                online = ckpt.training.get("online", {})
                self.success = [bool(x) for x in online.get("success", [])]
                self.returns = [float(x) for x in online.get("returns", [])]
                start_step = int(online.get("env_steps", 0))
        beta_steps = max(1, episodes_planned * rrrl.k_max)
        self.learner = Learner(
            len(self.normaliser.scale),
            rrrl.actions.n_actions,
            dqn,
            self.seed + len(self.success),
            beta_steps,
            init_network=init_network,
            start_step=start_step,
        )
        self.resumed_from = len(self.success)

    @property
    def episodes(self) -> int:
        """Episodes done, resumed ones included."""
        return len(self.success)

    def state(self, raw: np.ndarray) -> np.ndarray:
        """The network's input for a raw state of ``rrrl.state_layout`` (wrench [N, N·m] first)."""
        return np.asarray(self.normaliser(raw), dtype=np.float32)

    def end_episode(self, success: bool, episode_return: float) -> Path:
        """Record an episode and write the checkpoint; returns its path."""
        if not np.isfinite(episode_return):
            raise ConfigError(f"episode return must be finite, got {episode_return!r}")
        self.learner.end_episode()  # n-step chains cut by k_max or a stop are stored now
        self.success.append(bool(success))
        self.returns.append(float(episode_return))
        rrrl = self.rrrl
        return save_checkpoint(
            self.path,
            self.learner.agent,
            action_set=rrrl.actions,
            normaliser=rrrl.normaliser,
            radius_d_m=rrrl.radius_d_m,
            amplitude_n=rrrl.amplitude_n,
            k_max=rrrl.k_max,
            training=self.summary(),
            cell={"trained_on": "robot (learning by exploration)"},
            state_layout=rrrl.state_layout,
        )

    def summary(self) -> dict[str, Any]:
        """Plain data: the run's record (the checkpoint's ``training`` entry)."""
        n = len(self.success)
        return {
            "episodes": n,
            "seed": self.seed,
            "env_steps": self.learner.step,
            "updates": self.learner.agent.n_updates,
            "success_rate": float(np.mean(self.success)) if n else 0.0,
            "online": {
                "episodes": n,
                "env_steps": self.learner.step,
                "success": list(self.success),
                "returns": list(self.returns),
                "resumed_from": self.resumed_from,
            },
            "dqn_config": to_dict(self.dqn),
            "rrrl": to_dict(self.rrrl),
        }
