"""RRRLInsert: the region-limited residual RL insertion as a leaf of the tending tree.

The insertion-slot contract: the robot starts at PRE_INSERT holding the part above BASE_T_DFP;
the leaf tares the F/T sensor, searches, and succeeds once the TCP is ``success_fraction`` of the
bore depth past the mouth along the tool axis (relative to the DFP). It writes INSERTION (a dict)
at the end, whatever the outcome (``reason`` is '' on success, as for the other insertion
leaves of :mod:`tendtree.behaviours.insertion`), and one STEP_LOG record per decision (state,
action, α, wrench, time). Force mode is left on every end, pre-emption included.

Each tick is one control period of :class:`~tendtree.skills.rrrl.insertion.RRRLInsertion`: every
100 ms of robot time the greedy policy picks an action for the sampled wrench and the α guard
lets it act (inside the region of radius D around the DFP) or runs π_H (outside it).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from py_trees.common import Status

from tendtree.behaviours import keys
from tendtree.behaviours.base import DEFAULT_NAMESPACE, RobotLeaf
from tendtree.behaviours.insertion import InsertionConfig
from tendtree.skills.errors import TendtreeError
from tendtree.skills.rrrl.checkpoint import Policy
from tendtree.skills.rrrl.insertion import RRRLConfig, RRRLInsertion

#: The shipped default policy, ``trees/data/rrrl_default.pt`` (found by path, not by import:
#: behaviours do not import trees). The folders are siblings in a checkout and in a wheel.
DEFAULT_POLICY_PATH = Path(__file__).resolve().parent.parent / "trees" / "data" / "rrrl_default.pt"

#: How far the robot may be from PRE_INSERT when the leaf starts [m] (as the other leaves).
START_TOLERANCE_M = 0.001


class RRRLInsert(RobotLeaf):
    """Insert the held part with the RRRL policy (force actions at 10 Hz under the α guard).

    Args:
        name: the leaf's name in the tree.
        namespace: the episode's blackboard namespace.
        policy_path: the policy checkpoint; None for the shipped default. Loaded in ``setup``.
        config: the search's parameters; its policy fields must match the checkpoint's
            (``RRRLConfig.from_checkpoint`` builds a matching one). The tending tree's shared
            :class:`InsertionConfig` is accepted too: its bore depth, success fraction, approach
            speed, rotation limit, damping, gain scaling and start tolerance are used with the
            default RRRL search. Its ``settle_s`` is not: the search ends at the depth threshold,
            as in training (further decisions would push the part against the bore's wall).
    """

    def __init__(
        self,
        name: str = "RRRL insert",
        namespace: str = DEFAULT_NAMESPACE,
        policy_path: str | Path | None = None,
        config: RRRLConfig | InsertionConfig | None = None,
    ) -> None:
        super().__init__(name, namespace)
        self.policy_path = Path(policy_path) if policy_path is not None else DEFAULT_POLICY_PATH
        self.start_tolerance_m = START_TOLERANCE_M
        if isinstance(config, InsertionConfig):
            self.start_tolerance_m = config.start_tolerance_m
            config = RRRLConfig(
                bore_depth_m=config.bore_depth_m,
                success_fraction=config.success_fraction,
                axial_speed_m_s=config.approach_speed,
                rot_deviation_rad=config.rotation_limit_rad,
                damping=config.damping,
                gain_scaling=config.gain_scaling,
            )
        self.config = config if config is not None else RRRLConfig()
        self.reads(keys.PRE_INSERT, keys.BASE_T_DFP)
        self.writes(keys.INSERTION, keys.STEP_LOG)
        self.policy: Policy | None = None
        self._ctrl: RRRLInsertion | None = None
        self._log: list[dict[str, Any]] = []
        self._max_wrench = 0.0
        self._max_depth = -np.inf
        self._rl_decisions = 0
        self._written = False
        self._result_reason = ""

    # --- py_trees hooks ----------------------------------------------------------------------
    def setup(self, **kwargs: Any) -> None:
        """Receive the robot; load and check the policy (ArtefactError / ConfigError if bad)."""
        super().setup(**kwargs)
        if self.policy is None:
            policy = Policy.from_file(self.policy_path, expected_action_set=self.config.actions)
            self.config.check_matches(policy.checkpoint)
            self.policy = policy

    def start(self) -> None:
        if self.policy is None:
            raise TendtreeError("no policy loaded (call tree.setup(robot=...) first)")
        self._ctrl = None
        self._log = []
        self._max_wrench = 0.0
        self._max_depth = -np.inf
        self._rl_decisions = 0
        self._written = False
        self._result_reason = ""
        self.bb.set(keys.STEP_LOG, self._log)
        pre = _pose(self.bb, keys.PRE_INSERT)
        dfp = _pose(self.bb, keys.BASE_T_DFP)
        off = float(np.linalg.norm(self.robot.tcp_pose()[:3, 3] - pre[:3, 3]))
        if off > self.start_tolerance_m:
            raise TendtreeError(
                f"not at the pre-insertion pose ({off * 1e3:.1f} mm away, tolerance "
                f"{self.start_tolerance_m * 1e3:.1f} mm); move the robot to {keys.PRE_INSERT}"
            )
        self._ctrl = RRRLInsertion(self.config, dfp)
        self._ctrl.start(self.robot)

    def step(self) -> Status:
        robot, ctrl, policy = self.robot, self._ctrl, self.policy
        assert ctrl is not None and policy is not None
        wrench = ctrl.state(robot)
        self._max_wrench = max(self._max_wrench, float(np.linalg.norm(wrench[:3])))
        self._max_depth = max(self._max_depth, ctrl.depth_m(robot))
        if ctrl.inserted(robot):
            self._write(True, "")
            return Status.SUCCESS
        if not robot.suction_sealed():
            return self._failed("seal lost: the part is no longer held")
        if ctrl.decision_due(robot):
            if ctrl.exhausted:
                return self._failed(f"no insertion after k_max = {ctrl.config.k_max} decisions")
            action = policy.act(wrench)
            decision = ctrl.decide(robot, action, wrench)
            self._rl_decisions += decision.alpha
            record = decision.to_dict()
            record["wrench"] = record["state"]
            record["robot_time_s"] = robot.time
            self._log.append(record)
            self.bb.set(keys.STEP_LOG, self._log)
            self.feedback_message = (
                f"k={decision.k} alpha={decision.alpha} action={decision.action} "
                f"lateral={decision.lateral_error_m * 1e3:.1f} mm"
            )
        ctrl.control(robot)
        return Status.RUNNING

    def finish(self, new_status: Status) -> None:
        if self._ctrl is not None and self._ctrl.started and self._robot is not None:
            self._ctrl.stop(self._robot)  # leave force mode on every end, pre-emption included
        if not self._written and self._ctrl is not None:
            reason = self._result_reason or (
                "pre-empted" if new_status is Status.INVALID else self.feedback_message or "failed"
            )
            self._write(False, reason)

    # --- helpers -----------------------------------------------------------------------------
    def _failed(self, reason: str) -> Status:
        self._result_reason = reason
        self._write(False, reason)
        return self.fail(reason)

    def _write(self, success: bool, reason: str) -> None:
        ctrl = self._ctrl
        assert ctrl is not None
        robot = self.robot
        self.bb.set(
            keys.INSERTION,
            {
                "leaf": "rrrl",
                "success": bool(success),
                "reason": reason,
                "time_s": float(self.elapsed),
                "t_start": float(self.t_start),
                "t_end": float(robot.time),
                "max_wrench_n": float(self._max_wrench),
                "depth_m": float(ctrl.depth_m(robot)),
                "max_depth_m": float(max(self._max_depth, ctrl.depth_m(robot))),
                "decisions": int(ctrl.k),
                "rl_decisions": int(self._rl_decisions),
                "lateral_error_m": float(np.linalg.norm(ctrl.lateral_error(robot.tcp_pose()))),
                "policy": str(self.policy_path),
            },
        )
        self._written = True


def _pose(bb: Any, key: str) -> np.ndarray:
    try:
        value = bb.get(key)
    except KeyError:
        raise TendtreeError(f"blackboard key '{key}' is not set") from None
    T = np.asarray(value, dtype=np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise TendtreeError(f"blackboard key '{key}' must be a finite (4, 4) pose")
    return T
