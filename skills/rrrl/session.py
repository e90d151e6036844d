"""A learning-by-exploration run on a robot: the learner, its checkpoint every episode, resume.

The training tree (:mod:`tendtree.trees.exploration_training`) runs one RRRL search per episode
with learning on; after each episode :meth:`LearningSession.end_episode` writes the policy
checkpoint (atomically: a crash never leaves half a file), whose ``training.online`` entry
records the episodes done, the env steps, the per-episode success and the seed. Starting a
session on an existing checkpoint resumes it: the network, the step counter (so ε and β go on
along their schedules) and the record continue.

Beside the checkpoint, ``<checkpoint>.learner`` holds the rest of the learner after every
episode: the replay buffer (transitions, priorities, FIFO position), the target network, the
optimiser's moments and the random streams. A run resumed with it goes on exactly as if it had
never stopped: the same actions, samples and weights (with the run's learner settings and
planned episodes; other ones are used, logged, and the record says ``resumed_exactly`` False).
Without it (deleted, or out of step with
the checkpoint after a crash between the two writes) a resumed run starts from the checkpoint's
network and step counter with an empty buffer (``learning_starts`` transitions before its first
update) and says so (``resumed_exactly`` False in the record, a logged warning). A learner file
that cannot be read is an error, not a silent fresh start.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import Any

import numpy as np
import torch

from tendtree.skills.config_io import to_dict
from tendtree.skills.errors import ArtefactError, ConfigError
from tendtree.skills.rrrl.checkpoint import Policy, save_atomically, save_checkpoint
from tendtree.skills.rrrl.dqn import DQNConfig
from tendtree.skills.rrrl.insertion import RRRLConfig
from tendtree.skills.rrrl.learner import Learner

log = logging.getLogger(__name__)

#: ``format`` entry of a learner file.
LEARNER_FORMAT = "tendtree-rrrl-learner"
LEARNER_FORMAT_VERSION = 1


def learner_path(checkpoint: str | os.PathLike[str]) -> Path:
    """The learner file that goes with a policy checkpoint: ``<checkpoint>.learner``."""
    p = Path(checkpoint)
    return p.with_name(p.name + ".learner")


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
        rrrl.check_training_length("a learning session")
        self.rrrl = rrrl
        self.dqn = dqn
        self.path = Path(checkpoint)
        self.seed = int(seed)
        self.normaliser = rrrl.normaliser
        self.success: list[bool] = []
        self.returns: list[float] = []
        start_step = 0
        init_network = None
        recorded: dict[str, Any] = {}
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
                recorded = {
                    "dqn_config": ckpt.training.get("dqn_config"),
                    "episodes_planned": online.get("episodes_planned"),
                }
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
        self.episodes_planned = int(episodes_planned)
        self.resumed_from = len(self.success)
        self.resumed_exactly = False
        if source == self.path:
            restored = self._load_learner(start_step)
            changed = self._changed_settings(recorded)
            if restored and changed:
                log.warning(
                    "%s: resumed with other settings than the run's (%s): the buffer and "
                    "optimiser go on, but not exactly as the run would have",
                    self.path,
                    ", ".join(changed),
                )
            self.resumed_exactly = restored and not changed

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
        self._save_learner()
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
                "resumed_exactly": self.resumed_exactly,
                "episodes_planned": self.episodes_planned,
            },
            "dqn_config": to_dict(self.dqn),
            "rrrl": to_dict(self.rrrl),
        }

    def _changed_settings(self, recorded: dict[str, Any]) -> list[str]:
        """The learner settings (DQN fields, planned episodes: β's schedule) that differ from
        those the checkpoint recorded (the planned episodes only under prioritized replay);
        entries it did not record are not compared."""
        changed = []
        saved = recorded.get("dqn_config")
        if isinstance(saved, dict):
            now = to_dict(self.dqn)
            changed += [k for k in sorted(now) if k in saved and saved[k] != now[k]]
        planned = recorded.get("episodes_planned")
        # the planned episodes set β's annealing, which weighs nothing under uniform replay
        if planned is not None and int(planned) != self.episodes_planned and self.dqn.per_alpha:
            changed.append("episodes_planned")
        return changed

    def _save_learner(self) -> None:
        """Write the learner file atomically (temporary file, then rename)."""
        payload = {
            "format": LEARNER_FORMAT,
            "format_version": LEARNER_FORMAT_VERSION,
            "episodes": len(self.success),
            "env_steps": self.learner.step,
            "state": _tensors(self.learner.state_dict()),
        }
        save_atomically(payload, learner_path(self.path))

    def _load_learner(self, env_steps: int) -> bool:
        """Restore the learner file if it belongs to the checkpoint; False if there is none or
        it is out of step (then the run goes on with an empty buffer, logged).

        Raises:
            ArtefactError: a learner file that cannot be read or does not fit this learner.
        """
        path = learner_path(self.path)
        if not path.exists():
            log.warning("%s: no learner file; resuming with an empty replay buffer", self.path)
            return False
        try:
            raw = torch.load(path, map_location="cpu", weights_only=True)
        except Exception as e:  # torch raises several types for a damaged file
            raise ArtefactError(
                f"{path}: not a readable learner file ({type(e).__name__}: {e}); remove it to "
                "resume from the checkpoint with an empty replay buffer"
            ) from e
        if not isinstance(raw, dict) or raw.get("format") != LEARNER_FORMAT:
            raise ArtefactError(f"{path}: not a {LEARNER_FORMAT} file")
        if raw.get("format_version") != LEARNER_FORMAT_VERSION:
            raise ArtefactError(
                f"{path}: learner file version {raw.get('format_version')!r}, this tendtree "
                f"reads {LEARNER_FORMAT_VERSION}"
            )
        if raw.get("episodes") != len(self.success) or raw.get("env_steps") != env_steps:
            log.warning(
                "%s: learner file of episode %s / step %s, checkpoint of episode %d / step %d "
                "(a stop between the two writes); resuming with an empty replay buffer",
                self.path,
                raw.get("episodes"),
                raw.get("env_steps"),
                len(self.success),
                env_steps,
            )
            return False
        try:
            self.learner.load_state_dict(_arrays(raw["state"]))
        except (ConfigError, KeyError, TypeError, ValueError) as e:
            raise ArtefactError(
                f"{path}: does not fit this learner ({e}); resume with the run's learner settings, "
                "or remove the file to resume from the checkpoint with an empty replay buffer"
            ) from e
        return True


def _tensors(value: Any) -> Any:
    """numpy arrays as tensors, recursively (``torch.load(weights_only=True)`` reads them)."""
    if isinstance(value, np.ndarray):
        return torch.from_numpy(np.ascontiguousarray(value))
    if isinstance(value, dict):
        return {k: _tensors(v) for k, v in value.items()}
    return value


def _arrays(state: Any) -> Any:
    """The learner state as :meth:`Learner.load_state_dict` takes it: the replay buffer's
    entries back as numpy arrays (the agent's stay tensors)."""
    if not isinstance(state, dict) or not isinstance(state.get("buffer"), dict):
        raise ConfigError("learner state without a replay buffer entry")
    buffer = {
        k: v.numpy() if isinstance(v, torch.Tensor) else v for k, v in state["buffer"].items()
    }
    return {**state, "buffer": buffer}
