"""Hand-guiding teaching (baseline 2 of the paper): the person drags the arm in freedrive and
pushes the part into the holder, then confirms; the TCP pose at the confirm is the DFP.

Freedrive here is a servo-level admittance on the wrist F/T sensor: every tick the external
force on the tool, ``f_ext = −R_tcp · F`` (the wrist reading is the force the tool exerts on its
surroundings; the hand pushing the tool and the holder pushing back both act on the tool),
becomes a TCP velocity by :func:`~tendtree.skills.operator_models.freedrive_velocity` (breakaway
dead band, viscous gain that falls near the edge of the reach), integrated into the set point
streamed with ``servo_tcp``; the orientation is held (translation-only freedrive). At rest the
arm therefore pushes the holder with exactly the hand's force: the suction cup between the
sensor and the part is compressed by it, and the pose read from the joints at the confirm
carries that deformation. Why not UR force mode with all axes compliant: its linear admittance
has no breakaway and no position-dependent resistance, both of which the person feels.

On a real cell the person holds the tool below the wrist sensor (F/T-based hand guiding) and
confirms with a key, completing :data:`~tendtree.skills.operator_models.HAND_GUIDE`; a UR's
native freedrive (joint-torque based, RTDE ``freedriveMode``) would be another implementation of
the same leaf behind the Robot protocol. The leaf writes ``BASE_T_DFP`` (TCP pose at the
confirm) and ``CAM_T_OBJ`` (``inv(tcp_T_cam)``: the robot carried the part at its TCP).
"""

from __future__ import annotations

import numpy as np
from py_trees.common import Status

from tendtree.behaviours import keys
from tendtree.behaviours.base import DEFAULT_NAMESPACE, RobotLeaf
from tendtree.skills.operator_models import (
    HAND_GUIDE,
    FreedriveConfig,
    freedrive_velocity,
    reach_of,
)
from tendtree.skills.transforms import inv_T


class HandGuideTeach(RobotLeaf):
    """Freedrive until the operator confirms; writes BASE_T_DFP and CAM_T_OBJ.

    Args:
        config: the freedrive admittance.
        force_limit_n: a wrist force beyond this fails the leaf (protective stop) [N].
        timeout_s: the operator must confirm within this time [s] (robot clock).
        name: the leaf's name.
        namespace: the episode's blackboard namespace.
    """

    def __init__(
        self,
        config: FreedriveConfig | None = None,
        *,
        force_limit_n: float = 150.0,
        timeout_s: float = 600.0,
        name: str = "Hand guiding: freedrive and confirm",
        namespace: str = DEFAULT_NAMESPACE,
    ) -> None:
        super().__init__(name, namespace)
        self.cfg = config or FreedriveConfig()
        self.force_limit_n, self.timeout_s = float(force_limit_n), float(timeout_s)
        self.writes(keys.BASE_T_DFP, keys.CAM_T_OBJ)
        self._target = np.eye(4)
        self.max_force_n = 0.0

    def start(self) -> None:
        self.operator.request(HAND_GUIDE)
        self.robot.zero_ft()  # the held part's weight is payload, not a push
        self._target = self.robot.tcp_pose()
        self.max_force_n = 0.0

    def step(self) -> Status:
        r = self.robot
        if self.operator.done(HAND_GUIDE):
            r.servo_tcp(self._target)
            self.bb.set(keys.BASE_T_DFP, r.tcp_pose())
            self.bb.set(keys.CAM_T_OBJ, inv_T(r.tcp_T_cam()))
            return Status.SUCCESS
        T = r.tcp_pose()
        f_ext = -T[:3, :3] @ r.wrench()[:3]
        f = float(np.linalg.norm(f_ext))
        self.max_force_n = max(self.max_force_n, f)
        if f > self.force_limit_n:
            return self.fail(
                f"wrist force {f:.0f} N beyond the limit {self.force_limit_n:.0f} N "
                "(protective stop in freedrive)"
            )
        if self.elapsed > self.timeout_s:
            return self.fail(f"the operator did not confirm within {self.timeout_s:.0f} s")
        flange = r.kinematics.fk(r.joint_positions(), "flange")
        v = freedrive_velocity(f_ext, reach_of(flange[:3, 3]), self.cfg)
        # the set point follows the arm: it never runs ahead of the actual TCP by more than 5 mm
        p = self._target[:3, 3] + v * r.period
        lag = p - T[:3, 3]
        d = float(np.linalg.norm(lag))
        if d > 0.005:
            p = T[:3, 3] + lag * (0.005 / d)
        self._target[:3, 3] = p
        r.servo_tcp(self._target)
        return Status.RUNNING
