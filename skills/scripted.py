"""Blocking motion helpers for scripts, checks and tests (not for leaves: leaves never block).

They drive any :class:`~tendtree.skills.robot.Robot` one control period at a time.
"""

from __future__ import annotations

import numpy as np

from tendtree.skills.errors import RobotFaultError
from tendtree.skills.robot import Fault, Robot
from tendtree.skills.transforms import exp6, inv_T, log6


def _smoothstep(s: float) -> float:
    return s * s * (3.0 - 2.0 * s)


def move_tcp_linear(
    robot: Robot, base_T_goal: np.ndarray, duration: float, settle: float = 0.2
) -> None:
    """Move the TCP along a straight line (and a geodesic in rotation) with a smooth time law,
    then hold the goal for ``settle`` seconds.

    Raises:
        RobotFaultError: the robot faulted during the motion.
    """
    T0 = robot.tcp_pose()
    xi = log6(inv_T(T0) @ base_T_goal)
    n = max(1, int(round(duration / robot.period)))
    for i in range(1, n + 1):
        robot.servo_tcp(T0 @ exp6(xi * _smoothstep(i / n)))
        robot.sync()
        _check(robot)
    hold(robot, settle, base_T_goal)


def hold(robot: Robot, seconds: float, base_T_tcp: np.ndarray | None = None) -> None:
    """Keep streaming a fixed target (the current pose when None) for ``seconds``."""
    target = robot.tcp_pose() if base_T_tcp is None else base_T_tcp
    for _ in range(int(round(seconds / robot.period))):
        robot.servo_tcp(target)
        robot.sync()
        _check(robot)


def _check(robot: Robot) -> None:
    if robot.fault() is not Fault.NONE:
        raise RobotFaultError(
            f"robot fault during scripted motion: {robot.fault().value}: {robot.fault_reason()}"
        )
