"""Move straight back along the tool axis (away from the holder or the table).

Blackboard: none. Used after a release (the cup leaves the part) and to back off holding the
part after a failed or guarded insertion. The move starts from the pose at the start of the
leaf, at most ``speed`` [m/s], and succeeds when the set point has arrived and the TCP is within
``tolerance_m`` of it.
"""

from __future__ import annotations

import numpy as np
from py_trees.common import Status

from tendtree.behaviours.base import DEFAULT_NAMESPACE, RobotLeaf
from tendtree.behaviours.motion import TcpLine
from tendtree.skills.errors import ConfigError
from tendtree.skills.transforms import make_T


class Retreat(RobotLeaf):
    """Back off ``distance_m`` along -z of the tool.

    Args:
        distance_m: retreat distance [m].
        speed: peak TCP speed [m/s].
        tolerance_m: arrival tolerance [m].
        timeout_s: time allowed beyond the planned duration to arrive [s].
        name: the leaf's name.
        namespace: the episode's blackboard namespace.
    """

    def __init__(
        self,
        *,
        distance_m: float = 0.05,
        speed: float = 0.05,
        tolerance_m: float = 1e-3,
        timeout_s: float = 1.0,
        name: str = "Retreat",
        namespace: str = DEFAULT_NAMESPACE,
    ) -> None:
        super().__init__(name, namespace)
        for what, v in (
            ("distance_m", distance_m),
            ("speed", speed),
            ("tolerance_m", tolerance_m),
            ("timeout_s", timeout_s),
        ):
            if not v > 0.0:
                raise ConfigError(f"Retreat.{what} must be > 0, got {v!r}")
        self.distance_m, self.speed = float(distance_m), float(speed)
        self.tolerance_m, self.timeout_s = float(tolerance_m), float(timeout_s)
        self._line: TcpLine | None = None

    def start(self) -> None:
        T = self.robot.tcp_pose()
        self._line = TcpLine(T, T @ make_T(p=[0.0, 0.0, -self.distance_m]), self.speed)

    def step(self) -> Status:
        assert self._line is not None
        t = self.elapsed
        self.robot.servo_tcp(self._line.pose(t))
        if not self._line.finished(t):
            return Status.RUNNING
        err = float(np.linalg.norm(self.robot.tcp_pose()[:3, 3] - self._line.goal[:3, 3]))
        if err < self.tolerance_m:
            return Status.SUCCESS
        if t > self._line.duration + self.timeout_s:
            return self.fail(f"did not arrive: {err * 1e3:.1f} mm from the retreat pose")
        return Status.RUNNING
