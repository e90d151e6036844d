"""RRRLLearn: one RRRL search with learning on, on any robot (learning by exploration).

The same control law as the tending leaf and the training environment
(:class:`~tendtree.skills.rrrl.insertion.RRRLInsertion`), with the ε-greedy learner of a
:class:`~tendtree.skills.rrrl.session.LearningSession` choosing the actions and learning from
every decision. What the reward needs is what a real cell measures, never a simulator's truth:

- the bore's position is ``BASE_T_SEATED``, the TCP pose measured when the cup sealed on the
  seated part (a :class:`~tendtree.behaviours.pick.Pick` with ``seal_key``);
- success is the TCP's depth past the bore's mouth (``success_fraction`` of the bore depth);
- the reward is eq. (9) on these: ``1 − k/k_max`` on success, else ``−‖CP − seated‖`` [mm],
  and ``failure_reward_scale`` times that when the search ends in failure (seal lost, fault).

One env step of the training environment is one decision here: the transition of decision k is
completed at decision k + 1 (its next state is the wrench sampled then), at the insertion, or at
the end. After every search the session writes the checkpoint. A search that reaches k_max
without seating the part is a finished episode (SUCCESS of the leaf, ``success`` False in
``TRAINING``); a lost seal or a robot fault ends the run (FAILURE). Force mode is left on every
end, pre-emption included.

Blackboard: reads ``TRAINING_DFP`` (the DFP the search believes), ``BASE_T_SEATED``; writes
``TRAINING`` (the episode's record) and ``STEP_LOG`` (one record per decision).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from py_trees.common import Status

from tendtree.behaviours import keys
from tendtree.behaviours.base import DEFAULT_NAMESPACE, RobotLeaf
from tendtree.skills.errors import ConfigError
from tendtree.skills.rrrl.actions import reward as eq9_reward
from tendtree.skills.rrrl.insertion import RRRLInsertion
from tendtree.skills.rrrl.session import LearningSession


class RRRLLearn(RobotLeaf):
    """One learning RRRL search from the robot's current pose toward ``TRAINING_DFP``.

    Args:
        session: the run's learner and checkpoint.
        failure_reward_scale: factor on eq. (9)'s penalty when the search fails for good [1].
        name: the leaf's name.
        namespace: the episode's blackboard namespace.
    """

    def __init__(
        self,
        session: LearningSession,
        *,
        failure_reward_scale: float = 5.0,
        name: str = "RRRL learn",
        namespace: str = DEFAULT_NAMESPACE,
    ) -> None:
        super().__init__(name, namespace)
        if not 1.0 <= failure_reward_scale <= 100.0:
            raise ConfigError(
                f"failure_reward_scale must be in [1, 100], got {failure_reward_scale}"
            )
        self.session = session
        self.failure_reward_scale = float(failure_reward_scale)
        self.reads(keys.TRAINING_DFP, keys.BASE_T_SEATED)
        self.writes(keys.TRAINING, keys.STEP_LOG)
        self._ctrl: RRRLInsertion | None = None
        self._pending: tuple[np.ndarray, int, int] | None = None  # (state, action, alpha)
        self._seated = np.eye(4)
        self._return = 0.0
        self._log: list[dict[str, Any]] = []

    def start(self) -> None:
        try:
            dfp = self.bb.get(keys.TRAINING_DFP)
            seated = self.bb.get(keys.BASE_T_SEATED)
        except KeyError:
            dfp = seated = None
        if dfp is None or seated is None:
            raise ConfigError("no training start: extract the part and move to an offset first")
        self._seated = np.asarray(seated, float)
        self._ctrl = RRRLInsertion(self.session.rrrl, np.asarray(dfp, float))
        self._ctrl.start(self.robot)
        self._pending = None
        self._return = 0.0
        self._log = []
        self.bb.set(keys.STEP_LOG, self._log)

    def _reward(self, success: bool) -> float:
        assert self._ctrl is not None
        cfg = self.session.rrrl
        cp = self.robot.tcp_pose()[:3, 3]
        return eq9_reward(success, self._ctrl.k, cfg.k_max, cp, self._seated[:3, 3])

    def _close(self, state: np.ndarray, reward: float, terminated: bool) -> None:
        """Complete the pending transition with ``state`` as its next state."""
        if self._pending is None:
            return
        obs, action, alpha = self._pending
        self.session.learner.observe(obs, action, reward, state, terminated, alpha)
        self._return += reward
        self._pending = None

    def _end(self, success: bool, reason: str) -> None:
        assert self._ctrl is not None
        # force mode off before the checkpoint and learner file are written: no pressing while
        # the tick blocks on file I/O (nor after a write that fails)
        self._ctrl.stop(self.robot)
        path = self.session.end_episode(success, self._return)
        self.bb.set(
            keys.TRAINING,
            {
                "episode": self.session.episodes,
                "success": success,
                "reason": reason,
                "k": int(self._ctrl.k),
                "return": self._return,
                "depth_m": self._ctrl.depth_m(self.robot),
                "epsilon": self.session.learner.epsilon,
                "env_steps": self.session.learner.step,
                "checkpoint": str(path),
            },
        )

    def step(self) -> Status:
        robot, ctrl, session = self.robot, self._ctrl, self.session
        assert ctrl is not None
        if not ctrl.approaching:
            state = session.state(ctrl.state(robot))
            if not robot.suction_sealed():
                self._close(state, self.failure_reward_scale * self._reward(False), True)
                self._end(False, "seal lost")
                return self.fail("the seal was lost during the search")
            if ctrl.inserted(robot):
                self._close(state, self._reward(True), True)
                self._end(True, "inserted")
                return Status.SUCCESS
            if ctrl.decision_due(robot):
                self._close(state, self._reward(False), False)
                if ctrl.exhausted:
                    self._end(False, f"no insertion after k_max = {ctrl.config.k_max} decisions")
                    return Status.SUCCESS
                action = session.learner.act(state)
                decision = ctrl.decide(robot, action)
                self._pending = (state, action, decision.alpha)
                self._log.append(decision.to_dict())
        ctrl.control(robot)
        return Status.RUNNING

    def finish(self, new_status: Status) -> None:
        if self._ctrl is not None and self._ctrl.started:
            self._ctrl.stop(self.robot)  # force mode off on every end, pre-emption included
