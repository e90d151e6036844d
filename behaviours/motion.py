"""A straight-line TCP motion on the robot clock, for the short Cartesian moves of tending.

Descending onto a part, lifting it and backing off along the tool axis are a few centimetres
long and must stay on the tool axis (a joint-space line would bend them). :class:`TcpLine`
gives the set point of such a move as a pure function of the time since its start: a screw
motion from ``base_T_start`` to ``base_T_goal`` with a minimum-jerk time law whose peak speed is
``max_speed``. A leaf streams ``pose(robot.time - t0)`` with ``servo_tcp`` once per period.
"""

from __future__ import annotations

import numpy as np

from tendtree.skills.errors import ConfigError
from tendtree.skills.transforms import exp6, inv_T, log6

#: Peak speed of a minimum-jerk profile over its mean speed.
_MIN_JERK_PEAK = 1.875


class TcpLine:
    """Minimum-jerk screw motion between two TCP poses.

    Args:
        base_T_start: start pose (4, 4).
        base_T_goal: goal pose (4, 4).
        max_speed: peak linear speed of the TCP [m/s].
        max_angular_speed: peak angular speed [rad/s].
        min_duration: lower bound of the duration [s] (a tiny move still takes this long).

    Raises:
        ConfigError: a non-positive speed or a negative minimum duration.
    """

    def __init__(
        self,
        base_T_start: np.ndarray,
        base_T_goal: np.ndarray,
        max_speed: float,
        max_angular_speed: float = 0.5,
        min_duration: float = 0.05,
    ) -> None:
        if not (max_speed > 0.0 and max_angular_speed > 0.0):
            raise ConfigError(
                f"TcpLine speeds must be > 0, got {max_speed} m/s, {max_angular_speed} rad/s"
            )
        if min_duration < 0.0:
            raise ConfigError(f"min_duration must be >= 0 [s], got {min_duration}")
        self.start = np.array(base_T_start, dtype=float)
        self.goal = np.array(base_T_goal, dtype=float)
        self._xi = log6(inv_T(self.start) @ self.goal)  # body-frame screw of the whole move
        dist = float(np.linalg.norm(self.goal[:3, 3] - self.start[:3, 3]))
        ang = float(np.linalg.norm(self._xi[3:]))
        self.duration = max(
            min_duration,
            _MIN_JERK_PEAK * dist / max_speed,
            _MIN_JERK_PEAK * ang / max_angular_speed,
        )

    def pose(self, t: float) -> np.ndarray:
        """Set point base_T_tcp (4, 4) at time t [s] since the start (held outside [0, T])."""
        s = min(max(t / self.duration, 0.0), 1.0)
        u = s**3 * (10.0 + s * (-15.0 + 6.0 * s))
        return self.start.dot(exp6(self._xi * u))  # .dot: @'s BLAS gemm at half the cost

    def finished(self, t: float) -> bool:
        """Whether the set point has arrived at the goal at time t [s]."""
        return t >= self.duration
