"""The contract every insertion leaf keeps, and the base class of the force-mode insertions.

Insertion leaves are swapped by name in the tending tree (``none``, ``spiral``, ``rrrl``), so they
share one blackboard contract:

- **reads** ``PRE_INSERT`` (base_T_tcp above the DFP where the insertion starts; the leaf fails
  at once if the TCP is not within ``start_tolerance_m`` of it) and ``BASE_T_DFP`` (the taught
  final pose; the depth is measured along its tool axis);
- **zeroes** the wrist F/T at the start (the part hangs in the air at the pre-insertion pose);
- **fails** at once if the cup's seal breaks (the part is lost);
- **succeeds** when the TCP has been at least ``success_fraction`` of ``bore_depth_m`` deep for
  ``settle_s``, depth = ``bore_depth_m - (DFP - TCP) · z_DFP`` (0 at the bore mouth for a TCP at
  the DFP height minus the bore depth, ``bore_depth_m`` at the DFP);
- **writes** ``INSERTION``: a dict with ``leaf`` (the registry name, :attr:`InsertionLeaf
  .leaf_name`), ``success`` (bool), ``reason`` (str, "" on success),
  ``time_s`` (robot-clock duration [s]), ``t_start``/``t_end`` (robot clock [s]),
  ``max_wrench_n`` (largest wrist force magnitude [N]), ``depth_m`` (final depth [m]) and
  ``max_depth_m`` [m], also when it fails or is pre-empted;
- **writes** ``PART_GRASP`` on success: the grasp pose of the part where it will be once
  released (the DFP's height and orientation, the lateral position from the TCP corrected by
  the cup's deflection, :func:`tendtree.skills.part_estimate.part_grasp_estimate`), so that a
  later step can pick it again;
- **stops force mode** when it ends, also when pre-empted (``terminate(INVALID)``).

:class:`InsertionLeaf` implements all of that; a subclass starts its motion in :meth:`begin`
and does one control step in :meth:`control`; it may set up per-episode state in
:meth:`prepare` and change :meth:`settle_s`, :meth:`budget_s`, :meth:`depth` and
:meth:`stop_motion` (the RRRL leaf ends at the depth threshold, as in training). The leaves by
name: :mod:`tendtree.behaviours.insertion_leaves`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from py_trees.common import Status

from tendtree.behaviours import keys
from tendtree.behaviours.base import DEFAULT_NAMESPACE, RobotLeaf
from tendtree.skills.config_io import Config, field
from tendtree.skills.errors import TendtreeError
from tendtree.skills.part_estimate import CupCompliance, part_grasp_estimate
from tendtree.skills.robot import ForceModeCommand


@dataclass(frozen=True)
class InsertionConfig(Config):
    """Parameters shared by the insertion leaves."""

    SECTION: ClassVar[str] = "insert"

    bore_depth_m: float = field(
        0.02,
        "depth of the bore [m] (from the cell or the skill's metadata).",
        unit="m",
        positive=True,
    )
    success_fraction: float = field(
        0.8,
        "inserted when the depth reaches this fraction of the bore depth.",
        bounds=(0.0, 1.0),
        positive=True,
    )
    settle_s: float = field(
        0.2,
        "the depth must hold this long [s] (the part has come to rest in the bore).",
        unit="s",
        bounds=(0.0, None),
    )
    time_budget_s: float = field(
        5.0,
        "the leaf fails after this long [s] (the spiral leaf: to find contact).",
        unit="s",
        positive=True,
    )
    start_tolerance_m: float = field(
        1e-3,
        "the TCP must start this close to ``PRE_INSERT`` [m].",
        unit="m",
        positive=True,
    )
    approach_speed: float = field(
        0.02,
        "force-mode speed limit along the tool axis [m/s] (contacts at <= 10-20 mm/s: faster "
        "impacts give large transient penetrations).",
        unit="m/s",
        bounds=(0.0, 0.02),
        positive=True,
    )
    lateral_limit_m: float = field(
        0.01,
        "allowed deviation of the position-held axes from their set point [m] (beyond it the "
        "controller protective-stops).",
        unit="m",
        positive=True,
    )
    rotation_limit_rad: float = field(
        0.1,
        "allowed deviation of the held rotations [rad].",
        unit="rad",
        positive=True,
    )
    damping: float = field(
        0.025,
        "force-mode damping in [0, 1] (set explicitly: the UR script default differs).",
        bounds=(0.0, 1.0),
    )
    gain_scaling: float = field(0.5, "force-mode gain scaling in [0, 2].", bounds=(0.0, 2.0))
    cup: CupCompliance = field(
        default_factory=CupCompliance,
        doc="the cup's compliance, to estimate where the part is when it is released",
    )

    @property
    def min_depth_m(self) -> float:
        """Depth counted as inserted [m]."""
        return self.success_fraction * self.bore_depth_m


class InsertionLeaf(RobotLeaf):
    """Base of the insertion leaves: the contract of the module docstring.

    Subclasses set :attr:`leaf_name` to their name in the insertion registry
    (:mod:`tendtree.behaviours.insertion_leaves`); it is the ``leaf`` of the INSERTION record.

    Args:
        config: shared insertion parameters.
        name: the leaf's name.
        namespace: the episode's blackboard namespace.
    """

    #: The leaf's name in the insertion registry ("" for a leaf that is not registered: the
    #: record then names its class).
    leaf_name: ClassVar[str] = ""

    def __init__(
        self,
        config: InsertionConfig | None = None,
        *,
        name: str,
        namespace: str = DEFAULT_NAMESPACE,
    ) -> None:
        super().__init__(name, namespace)
        self.cfg = config or InsertionConfig()
        self.reads(keys.PRE_INSERT, keys.BASE_T_DFP)
        self.writes(keys.INSERTION, keys.PART_GRASP)
        self.pre = np.eye(4)
        self.dfp = np.eye(4)
        self._max_f = 0.0
        self._depth = 0.0
        self._max_depth = 0.0
        self._deep_since: float | None = None
        self._result: dict[str, Any] | None = None

    # --- for subclasses ------------------------------------------------------------------------
    def prepare(self) -> None:
        """Set up this episode's state once ``self.pre`` and ``self.dfp`` are read (before the
        start-tolerance check; raise TendtreeError to fail at once)."""

    def begin(self) -> None:
        """Start the motion (F/T already zeroed, TCP at ``self.pre``)."""

    def control(self) -> str | None:
        """One control step; return a failure reason to give up, None to go on."""
        return None

    def force_command(
        self, force_n: float, task_frame: np.ndarray | None = None
    ) -> ForceModeCommand:
        """Force mode pressing ``force_n`` [N] along the tool axis of ``task_frame`` (default
        the pre-insertion pose), all other axes position-held."""
        c = self.cfg
        lim = c.lateral_limit_m
        rot = c.rotation_limit_rad
        return ForceModeCommand(
            task_frame=self.pre if task_frame is None else task_frame,
            selection=np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0]),
            wrench=np.array([0.0, 0.0, float(force_n), 0.0, 0.0, 0.0]),
            limits=np.array([lim, lim, c.approach_speed, rot, rot, rot]),
            damping=c.damping,
            gain_scaling=c.gain_scaling,
        )

    def depth(self) -> float:
        """Insertion depth of the TCP along the DFP's tool axis [m] (see the module docstring)."""
        gap = float((self.dfp[:3, 3] - self.robot.tcp_pose()[:3, 3]) @ self.dfp[:3, 2])
        return self.cfg.bore_depth_m - gap

    # --- the contract ----------------------------------------------------------------------------
    def start(self) -> None:
        r = self.robot
        self.pre = pose_from_blackboard(self.bb, keys.PRE_INSERT)
        self.dfp = pose_from_blackboard(self.bb, keys.BASE_T_DFP)
        self._max_f = 0.0
        self._max_depth = -np.inf
        self._deep_since = None
        self._result = None
        self.prepare()
        self._depth = self.depth()
        off = float(np.linalg.norm(r.tcp_pose()[:3, 3] - self.pre[:3, 3]))
        if off > self.cfg.start_tolerance_m:
            tol = self.cfg.start_tolerance_m
            self._result = self._record(
                False,
                f"not at the pre-insertion pose ({off * 1e3:.1f} "
                f"mm away, tolerance {tol * 1e3:.1f} mm); move the robot to {keys.PRE_INSERT}",
            )
            raise TendtreeError(self._result["reason"])
        r.zero_ft()
        self.begin()

    def step(self) -> Status:
        r = self.robot
        self._max_f = max(self._max_f, float(np.linalg.norm(r.wrench()[:3])))
        self._depth = self.depth()
        self._max_depth = max(self._max_depth, self._depth)
        if not r.suction_sealed():  # without the part the TCP would sink and fake a success
            reason = "the part was lost: the cup's seal broke during the insertion"
            self._result = self._record(False, reason)
            return self.fail(reason)
        if self._depth >= self.cfg.min_depth_m:
            if self._deep_since is None:
                self._deep_since = r.time
            if r.time - self._deep_since >= self.settle_s():
                self._result = self._record(True, "")
                # released, the part drops to the bore floor: the DFP's height, the part's
                # lateral position from the TCP and the cup's deflection
                grasp = part_grasp_estimate(r.tcp_pose(), r.wrench(), self.cfg.cup, self.dfp)
                self.bb.set(keys.PART_GRASP, grasp)
                return Status.SUCCESS
        else:
            self._deep_since = None
        problem = self.control()
        if problem is None and self.elapsed > self.budget_s():
            problem = (
                f"not inserted within {self.budget_s():.1f} s (depth "
                f"{self._depth * 1e3:.1f} mm of {self.cfg.bore_depth_m * 1e3:.1f} mm)"
            )
        if problem is not None:
            self._result = self._record(False, problem)
            return self.fail(problem)
        return Status.RUNNING

    def budget_s(self) -> float:
        """Time after which the leaf fails [s]."""
        return self.cfg.time_budget_s

    def settle_s(self) -> float:
        """How long the depth must hold before the leaf succeeds [s]."""
        return self.cfg.settle_s

    def stop_motion(self) -> None:
        """Leave force mode (called when the leaf ends, also when pre-empted)."""
        self.robot.force_mode_stop()

    def finish(self, new_status: Status) -> None:
        if self._robot is not None:
            self.stop_motion()
        if self._result is None:
            if new_status is Status.INVALID:
                reason = "pre-empted"
            else:
                reason = self.feedback_message or f"ended {new_status.value}"
            self._result = self._record(False, reason)
        self.bb.set(keys.INSERTION, self._result)

    def _record(self, success: bool, reason: str) -> dict[str, Any]:
        t = self.robot.time
        return {
            "leaf": self.leaf_name or type(self).__name__,
            "success": bool(success),
            "reason": reason,
            "time_s": t - self.t_start,
            "t_start": self.t_start,
            "t_end": t,
            "max_wrench_n": self._max_f,
            "depth_m": self._depth,
            "max_depth_m": max(self._max_depth, self._depth),
        }


def pose_from_blackboard(bb: Any, key: str) -> np.ndarray:
    """The (4, 4) pose under ``key``; a TendtreeError names the key when it is unset or not a
    finite pose."""
    try:
        value = bb.get(key)
    except KeyError:
        raise TendtreeError(f"blackboard key '{key}' is not set") from None
    T = np.asarray(value, dtype=np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise TendtreeError(f"blackboard key '{key}' must be a finite (4, 4) pose")
    return T
