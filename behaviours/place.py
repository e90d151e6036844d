"""Set the held part down on a surface, within a lateral tolerance of a target.

Blackboard: reads ``PLACE_TARGET`` (the TCP pose, as the part is held, with the part standing at
the target: the tree moves the robot above it first, e.g. a
:class:`~tendtree.behaviours.move_to_pose.MoveToPose` with a tool offset); writes ``PLACEMENT``
(a dict: ``success``, ``reason``, ``lateral_error_m`` (TCP from the target, across the tool axis
[m]), ``travel_m`` (descent [m]), ``contact_force_n``, ``max_wrench_n`` [N], ``time_s``,
``t_start``/``t_end``) also when it fails or is pre-empted, and on success ``PART_GRASP`` (the
grasp pose of the part where it stands: the TCP corrected by the cup's deflection and
compression, :func:`tendtree.skills.part_estimate.part_grasp_estimate`).

Motion: UR force mode in the target's frame, pressing ``press_force_n`` along the tool axis at
no more than ``speed``, every other axis position-held at the target. The part is down when the
axial force has held ``contact_force_n`` for ``settle_s``; the leaf then checks the TCP is within
``tolerance_m`` of the target across the tool axis. It fails (force mode stopped, the robot
still) when the seal breaks, when it travelled ``max_travel_m`` past the target without contact
(no surface where it was expected), on a lateral error beyond the tolerance, or after
``time_budget_s``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from py_trees.common import Status

from tendtree.behaviours import keys
from tendtree.behaviours.base import DEFAULT_NAMESPACE, RobotLeaf
from tendtree.behaviours.force_settings import ForceModeSettings
from tendtree.behaviours.insertion import pose_from_blackboard
from tendtree.skills.config_io import field
from tendtree.skills.part_estimate import CupCompliance, part_grasp_estimate
from tendtree.skills.robot import ForceModeCommand


@dataclass(frozen=True)
class PlaceConfig(ForceModeSettings):
    """Parameters of :class:`Place`."""

    SECTION: ClassVar[str] = "place"

    press_force_n: float = field(
        6.0, "force pressing the part onto the surface [N]", unit="N", positive=True
    )
    contact_force_n: float = field(
        4.0,
        "the part is down once the axial force reaches this [N] (below press_force_n)",
        unit="N",
        positive=True,
    )
    settle_s: float = field(
        0.1, "the contact force must hold this long [s]", unit="s", bounds=(0.0, 2.0)
    )
    speed: float = field(
        0.015,
        "force-mode speed limit along the tool axis [m/s] (contacts at <= 10-20 mm/s)",
        unit="m/s",
        positive=True,
        bounds=(0.0, 0.02),
    )
    tolerance_m: float = field(
        0.002,
        "largest lateral distance of the TCP from the target at contact [m]",
        unit="m",
        positive=True,
    )
    max_travel_m: float = field(
        0.01,
        "no contact this far past the target along the tool axis: no surface [m]",
        unit="m",
        positive=True,
    )
    lateral_limit_m: float = field(
        0.005,
        "allowed deviation of the position-held axes [m] (beyond it the controller stops)",
        unit="m",
        positive=True,
    )
    time_budget_s: float = field(5.0, "the leaf fails after this long [s]", unit="s", positive=True)
    cup: CupCompliance = field(
        default_factory=CupCompliance,
        doc="the cup's compliance, to estimate where the part stands once released",
    )

    def check(self) -> None:
        if self.contact_force_n >= self.press_force_n:
            raise self.error(
                "contact_force_n",
                f"= {self.contact_force_n!r} must be below press_force_n = "
                f"{self.press_force_n!r} N",
            )


class Place(RobotLeaf):
    """Set the part down at ``PLACE_TARGET`` (see the module docstring).

    Args:
        config: placing parameters.
        target_key: the target's key (default ``PLACE_TARGET``).
        name: the leaf's name.
        namespace: the episode's blackboard namespace.
    """

    def __init__(
        self,
        config: PlaceConfig | None = None,
        *,
        target_key: str = keys.PLACE_TARGET,
        name: str = "Place",
        namespace: str = DEFAULT_NAMESPACE,
    ) -> None:
        super().__init__(name, namespace)
        self.cfg = config or PlaceConfig()
        self.target_key = target_key
        self.reads(target_key)
        self.writes(keys.PLACEMENT, keys.PART_GRASP)
        self._target = np.eye(4)
        self._max_f = 0.0
        self._fz = 0.0
        self._contact_since: float | None = None
        self._result: dict[str, Any] | None = None

    def command(self) -> ForceModeCommand:
        c = self.cfg
        lim, rot = c.lateral_limit_m, c.rotation_limit_rad
        return ForceModeCommand(
            task_frame=self._target,
            selection=np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0]),
            wrench=np.array([0.0, 0.0, c.press_force_n, 0.0, 0.0, 0.0]),
            limits=np.array([lim, lim, c.speed, rot, rot, rot]),
            damping=c.damping,
            gain_scaling=c.gain_scaling,
        )

    def start(self) -> None:
        r = self.robot
        self._target = pose_from_blackboard(self.bb, self.target_key)
        self._max_f, self._fz, self._contact_since, self._result = 0.0, 0.0, None, None
        r.zero_ft()  # the part hangs in the air above the target
        r.force_mode(self.command())

    def _offsets(self) -> tuple[float, float]:
        """(past the target along the tool axis [m], across it [m]) of the TCP."""
        d = self.robot.tcp_pose()[:3, 3] - self._target[:3, 3]
        z = self._target[:3, 2]
        along = float(d @ z)
        return along, float(np.linalg.norm(d - z * along))

    def step(self) -> Status:
        r, c = self.robot, self.cfg
        w = r.wrench()
        self._max_f = max(self._max_f, float(np.linalg.norm(w[:3])))
        self._fz = float(r.tcp_pose()[:3, :3] @ w[:3] @ self._target[:3, 2])
        along, across = self._offsets()
        problem = None
        if not r.suction_sealed():
            problem = "the seal broke before the part was down"
        elif self._fz >= c.contact_force_n:
            if self._contact_since is None:
                self._contact_since = r.time
            if r.time - self._contact_since >= c.settle_s:
                if across > c.tolerance_m:
                    problem = (
                        f"set down {across * 1e3:.1f} mm from the target (tolerance "
                        f"{c.tolerance_m * 1e3:.1f} mm)"
                    )
                else:
                    self._result = self._record(True, "")
                    grasp = part_grasp_estimate(r.tcp_pose(), w, c.cup)
                    self.bb.set(keys.PART_GRASP, grasp)
                    return Status.SUCCESS
        else:
            self._contact_since = None
            if along > c.max_travel_m:
                problem = (
                    f"no surface: {along * 1e3:.1f} mm past the target without contact "
                    f"({self._fz:.1f} N)"
                )
        if problem is None and self.elapsed > c.time_budget_s:
            problem = f"not down within {c.time_budget_s:.1f} s ({self._fz:.1f} N along the tool)"
        if problem is not None:
            self._result = self._record(False, problem)
            return self.fail(problem)
        return Status.RUNNING

    def finish(self, new_status: Status) -> None:
        if self._robot is None:
            return
        self._robot.force_mode_stop()
        if self._result is None:
            reason = "pre-empted" if new_status is Status.INVALID else f"ended {new_status.value}"
            self._result = self._record(False, reason)
        self.bb.set(keys.PLACEMENT, self._result)

    def _record(self, success: bool, reason: str) -> dict[str, Any]:
        t = self.robot.time
        along, across = self._offsets()
        return {
            "success": bool(success),
            "reason": reason,
            "lateral_error_m": across,
            "travel_m": along,
            "contact_force_n": self._fz,
            "max_wrench_n": self._max_f,
            "time_s": t - self.t_start,
            "t_start": self.t_start,
            "t_end": t,
        }
