"""The tool's inertial load on the wrist F/T sensor, estimated from the robot's reported motion.

A wrist sensor between flange and tool reads the force that accelerates the tool: with the
payload's weight compensated, an arm that accelerates the tool by ``a`` (at its centre of mass)
reads ``m a`` as if the tool were pressing on something, and the "push on the tool" a contact
detector sees is ``-m a`` although nothing touches it. While following a person's hand the
IBVS accelerations are several m/s² (on the UR path up to 4 N read with a 0.28 kg tool), so a
yield-on-contact threshold of a few newtons fires falsely. A UR controller's ``actual_TCP_force``
compensates the payload's weight, not its inertia.

:class:`ToolInertia` estimates ``m a`` from the state the robot reports every period: the
centre of mass's velocity ``v = J(q) q̇ + ω × r`` (the reported joint speeds, no double
differencing of positions), differenced on the robot clock and passed through the same
low-pass as the wrench reading, so that the estimate has the reading's delay: the filters are
linear, ``LP(f) + m LP(a) = LP(f + m a)``.

    inertia = ToolInertia(mass_kg=0.28, com_tcp=[0, 0.018, -0.05], dt=robot.period)
    push = f_ext_base + inertia.update(robot.kinematics, robot.joint_positions(),
                                        robot.joint_velocities(), robot.time)
"""

from __future__ import annotations

import numpy as np

from tendtree.skills.config_io import check_value
from tendtree.skills.filters import FT_CUTOFF_HZ, LowPass
from tendtree.skills.kinematics import Kinematics
from tendtree.skills.transforms import cross3


class ToolInertia:
    """The filtered inertial force ``m a_com`` of the tool [N], base axes.

    Args:
        mass_kg: the tool's mass (the payload, without a part held by a person) [kg].
        com_tcp: its centre of mass in the TCP frame (3,) [m].
        dt: the control period [s] (the filter's sample time).
        cutoff_hz: the low-pass of the wrench reading it is compared with [Hz].
    """

    def __init__(
        self,
        mass_kg: float,
        com_tcp: np.ndarray,
        dt: float,
        cutoff_hz: float = FT_CUTOFF_HZ,
    ) -> None:
        check_value("mass_kg", mass_kg, bounds=(0.0, 20.0), unit="kg")
        self.mass = float(mass_kg)
        self.com_tcp = np.asarray(com_tcp, float).reshape(3)
        self._lp = LowPass(cutoff_hz, dt, 3)
        self._prev: tuple[float, np.ndarray] | None = None  # (t, v_com)
        self.force = np.zeros(3)

    def reset(self) -> None:
        self._lp.reset(np.zeros(3))
        self._prev = None
        self.force = np.zeros(3)

    def update(self, kin: Kinematics, q: np.ndarray, qd: np.ndarray, t: float) -> np.ndarray:
        """Fold in one period's state (joints [rad], joint speeds [rad/s], robot time [s]);
        returns ``m a_com`` filtered [N] (base axes). A period without new time adds nothing."""
        T, J = kin.pose_and_jacobian(q)
        tw = J @ np.asarray(qd, float)  # TCP twist [v; w], base axes
        r = T[:3, :3] @ self.com_tcp
        v = tw[:3] + cross3(tw[3:], r)
        prev, self._prev = self._prev, (t, v)
        if prev is None or t <= prev[0]:
            if prev is not None and t <= prev[0]:
                self._prev = prev
            return self.force
        a = (v - prev[1]) / (t - prev[0])
        self.force = self.mass * self._lp(a)
        return self.force
