"""A contact-free UR5e for exercising the controller's protocol without the MuJoCo cell.

Joints follow servo targets as a first-order lag clipped to the joint speed limit; the wrench
is zero, suction seals whenever it is on, and the camera sees a grey image. It implements the
part of the Robot protocol the simulated controller uses, plus the fault hooks of SimRobot.
"""

from __future__ import annotations

import numpy as np

from tendtree.skills import ur5e
from tendtree.skills.kinematics import Kinematics
from tendtree.skills.robot import CameraIntrinsics, Fault, ForceModeCommand
from tendtree.skills.transforms import make_T, rot_x


class KinematicArm:
    """First-order joint-space arm without physics (period 2 ms).

    Args:
        q0: initial joints (6,) [rad]; default: UR home.
        time_constant: servo lag [s].
        flange_T_tcp: TCP in the flange frame (4, 4).
    """

    def __init__(
        self,
        q0: np.ndarray | None = None,
        time_constant: float = 0.02,
        flange_T_tcp: np.ndarray | None = None,
    ) -> None:
        self._kin = Kinematics(flange_T_tcp if flange_T_tcp is not None else make_T(p=[0, 0, 0.1]))
        self._q = np.array(ur5e.HOME_Q if q0 is None else q0, dtype=float)
        self._qd = np.zeros(6)
        self._target = self._q.copy()
        self._tau = time_constant
        self._t = 0.0
        self._suction = False
        self._fault = Fault.NONE
        self._reason = ""
        self._intr = CameraIntrinsics(64, 48, 60.0, 60.0, 32.0, 24.0)
        self._tcp_T_cam = make_T(rot_x(0.0), [0.0, 0.05, -0.08])

    @property
    def time(self) -> float:
        return self._t

    @property
    def period(self) -> float:
        return 0.002

    @property
    def kinematics(self) -> Kinematics:
        return self._kin

    def sync(self) -> None:
        dt = self.period
        if self._fault is Fault.NONE:
            qd = (self._target - self._q) / max(self._tau, dt)
            qd = self._kin.clip_velocity(qd)
        else:
            qd = np.zeros(6)
        self._q = self._q + qd * dt
        self._qd = qd
        self._t += dt

    def joint_positions(self) -> np.ndarray:
        return self._q.copy()

    def joint_velocities(self) -> np.ndarray:
        return self._qd.copy()

    def tcp_pose(self) -> np.ndarray:
        return self._kin.fk(self._q)

    def wrench(self) -> np.ndarray:
        return np.zeros(6)

    def raw_tcp_wrench_base(self) -> np.ndarray:
        return np.zeros(6)

    def fault(self) -> Fault:
        return self._fault

    def fault_reason(self) -> str:
        return self._reason

    def inject_fault(self, fault: Fault, reason: str) -> None:
        self._fault, self._reason = fault, reason
        self._target = self._q.copy()

    def clear_fault(self) -> None:
        self._fault, self._reason = Fault.NONE, ""
        self._target = self._q.copy()

    def servo_joints(self, q: np.ndarray) -> np.ndarray:
        if self._fault is not Fault.NONE:
            return self._q.copy()
        step = self._kin.clip_velocity((np.asarray(q, float) - self._q) / self.period) * self.period
        self._target = self._q + step
        return self._target.copy()

    def servo_tcp(self, base_T_tcp: np.ndarray) -> np.ndarray:
        return self.servo_joints(self._kin.ik(base_T_tcp, self._q))

    def force_mode(self, command: ForceModeCommand) -> None:
        pass

    def force_mode_stop(self) -> None:
        self._target = self._q.copy()

    def zero_ft(self) -> None:
        pass

    def stop(self) -> None:
        self._target = self._q.copy()

    def set_suction(self, on: bool) -> None:
        self._suction = bool(on)

    def suction_on(self) -> bool:
        return self._suction

    def suction_sealed(self) -> bool:
        return self._suction

    def camera_image(self) -> np.ndarray:
        return np.full((self._intr.height, self._intr.width, 3), 128, np.uint8)

    def camera_intrinsics(self) -> CameraIntrinsics:
        return self._intr

    def tcp_T_cam(self) -> np.ndarray:
        return self._tcp_T_cam.copy()
