"""IBVS-follow: keep the marker where it was in RF1 while the demonstrator carries the part.

At the camera rate (robot clock) the leaf detects the marker, computes the camera twist
``v_c = −λ L⁺ (s − s*)`` (s* from RF1, depths from the marker's known size, ViSP-style adaptive
gain), maps it to a TCP twist through the hand–eye transform and to joint velocities by damped
least squares under the joint position, joint velocity and collision constraints of eqs. (4)–(7)
(``skills.ibvs.constrained_joint_step``). Between frames it integrates ``q_{k+1} = q_k + δ q̇_k``
at the control rate and streams the joint target.

Success: the feature error has stayed below ``settle_error_px`` for ``settle_time_s`` and the
demonstrator is done (the operator says so). Lost features (occlusion, part out of view): the
robot holds still; after ``lost_grace_s`` the leaf fails with the reason.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from py_trees.common import Status

from tendtree.behaviours import keys
from tendtree.behaviours.base import DEFAULT_NAMESPACE, RobotLeaf
from tendtree.skills import operator as op
from tendtree.skills.config_io import Config, field
from tendtree.skills.ibvs import (
    IbvsConfig,
    IbvsController,
    camera_to_tcp_twist,
    constrained_joint_step,
    point_depths,
)
from tendtree.skills.markers import detect_marker, marker_object_points, marker_pose


def _following_gains() -> IbvsConfig:
    # following a moving part needs a higher gain than ViSP's static-target defaults (lag ∝ 1/λ)
    return IbvsConfig(
        gain_zero=6.0, gain_inf=2.5, gain_slope=60.0, max_linear_speed=0.25, max_angular_speed=1.0
    )


@dataclass(frozen=True)
class IbvsFollowConfig(Config):
    """Parameters of IBVS following."""

    SECTION: ClassVar[str] = "follow"

    ibvs: IbvsConfig = field(
        default_factory=_following_gains, doc="the control law's parameters (following gains)"
    )
    camera_rate_hz: float = field(
        30.0, "rate at which frames are processed [Hz]", unit="Hz", bounds=(1.0, 120.0)
    )
    settle_error_px: float = field(
        0.5, "RMS feature error counted as converged [px]", unit="px", positive=True
    )
    settle_time_s: float = field(
        1.0, "how long the error must stay converged [s]", unit="s", bounds=(0.0, None)
    )
    lost_grace_s: float = field(
        0.5,
        "how long the marker may be missing before the leaf fails [s]",
        unit="s",
        bounds=(0.0, None),
    )
    qd_scale: float = field(
        0.5, "fraction of the joint speed limits IBVS may use", positive=True, bounds=(0.0, 1.0)
    )
    timeout_s: float = field(180.0, "longest demonstration accepted [s]", unit="s", positive=True)
    wait_for_operator: bool = field(
        True, "also require the operator to report the demonstration done"
    )


class IbvsFollow(RobotLeaf):
    def __init__(
        self,
        *,
        marker_id: int,
        marker_side_m: float,
        config: IbvsFollowConfig | None = None,
        name: str = "IBVS follow",
        namespace: str = DEFAULT_NAMESPACE,
    ) -> None:
        super().__init__(name, namespace)
        self.marker_id, self.side = marker_id, marker_side_m
        self.cfg = config or IbvsFollowConfig()
        self.reads(keys.RF1)
        self.writes(keys.IBVS_ERROR_PX, keys.IBVS_HISTORY)
        self._ctrl = IbvsController(self.cfg.ibvs)
        self._obj_pts = marker_object_points(marker_side_m)

    def start(self) -> None:
        rf1 = self.bb.get(keys.RF1)
        self._s_star = np.asarray(rf1.corners, float)
        self._Z_star = point_depths(rf1.cam_T_marker, self._obj_pts)
        self._ctrl.reset()
        self._q_cmd = self.robot.joint_positions()
        self._qd = np.zeros(6)
        self._next_frame = self.robot.time
        self._lost_since: float | None = None
        self._settled_since: float | None = None
        self._rms = float("inf")
        self._history: list[tuple[float, float]] = []
        self.bounds: set[str] = set()

    def _frame(self) -> str | None:
        """Process one camera frame; returns a failure reason or None."""
        r = self.robot
        det = detect_marker(r.camera_image(), self.marker_id)
        t = r.time
        if det is None:
            self._qd = np.zeros(6)  # hold still while the features are lost
            self._settled_since = None
            if self._lost_since is None:
                self._lost_since = t
            if t - self._lost_since > self.cfg.lost_grace_s:
                return (
                    f"features lost: marker {self.marker_id} not seen for "
                    f"{t - self._lost_since:.2f} s (occluded or out of view)"
                )
            return None
        self._lost_since = None
        K = r.camera_intrinsics().K
        Z = point_depths(marker_pose(det.corners, self.side, K), self._obj_pts)
        res = self._ctrl.compute(det.corners, self._s_star, Z, K, t, Z_star=self._Z_star)
        twist = camera_to_tcp_twist(r.tcp_T_cam(), r.kinematics.fk(self._q_cmd), res.twist)
        dt_frame = 1.0 / self.cfg.camera_rate_hz
        _, qd, info = constrained_joint_step(
            r.kinematics, self._q_cmd, twist, dt_frame, self.cfg.qd_scale
        )
        self.bounds.update(info.bounds)
        self._qd = qd
        self._rms = res.rms_px
        self._history.append((t, res.rms_px))
        self.bb.set(keys.IBVS_ERROR_PX, res.rms_px)
        if res.rms_px < self.cfg.settle_error_px:
            if self._settled_since is None:
                self._settled_since = t
        else:
            self._settled_since = None
        return None

    def step(self) -> Status:
        r = self.robot
        if r.time + 1e-9 >= self._next_frame:
            self._next_frame += 1.0 / self.cfg.camera_rate_hz
            reason = self._frame()
            if reason:
                return self.fail(reason)
        self._q_cmd = self._q_cmd + self._qd * r.period
        r.servo_joints(self._q_cmd)
        if (
            self._settled_since is not None
            and r.time - self._settled_since >= self.cfg.settle_time_s
        ):
            if (
                not self.cfg.wait_for_operator
                or self._operator is None
                or self.operator.done(op.DEMONSTRATE)
            ):
                self._qd = np.zeros(6)
                return Status.SUCCESS
        if self.elapsed > self.cfg.timeout_s:
            return self.fail(
                f"did not converge within {self.cfg.timeout_s:.0f} s "
                f"(last error {self._rms:.2f} px)"
            )
        return Status.RUNNING

    def finish(self, new_status: Status) -> None:
        self.bb.set(keys.IBVS_HISTORY, list(self._history))
