"""Against a real UR robot or URSim: only when TENDTREE_UR_HOST is set.

The motion is small and slow (0.05 rad on the last joint at 0.1 rad/s and back). Keep the cell
clear and a hand on the emergency stop.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from tendtree.skills.robot import Fault
from tendtree.skills.ur.config import CameraConfig, ConnectionConfig, URConfig
from tendtree.skills.ur.robot import URRobot

HOST = os.environ.get("TENDTREE_UR_HOST", "")
pytestmark = [
    pytest.mark.hardware,
    pytest.mark.skipif(not HOST, reason="set TENDTREE_UR_HOST to the robot's (or URSim's) address"),
]


@pytest.fixture
def robot():
    path = os.environ.get("TENDTREE_UR_CONFIG", "")
    cfg = URConfig.load(path) if path else URConfig()
    cfg = cfg.replace(
        connection=ConnectionConfig(host=HOST),
        camera=CameraConfig(
            enabled=bool(path) and cfg.camera.enabled,
            source=cfg.camera.source,
            calibration=cfg.camera.calibration,
        ),
    )
    with URRobot(cfg) as r:
        yield r


def test_connect_and_read_state(robot) -> None:
    for _ in range(50):
        robot.sync()
    assert robot.fault() is Fault.NONE, robot.fault_reason()
    q = robot.joint_positions()
    assert q.shape == (6,) and np.all(np.isfinite(q))
    assert np.all(np.isfinite(robot.wrench()))
    T = robot.tcp_pose()
    assert np.linalg.norm(T[:3, 3] - robot.kinematics.fk(q)[:3, 3]) < 0.01


def test_small_safe_motion(robot) -> None:
    q0 = robot.joint_positions()
    n = int(0.5 / robot.period)  # 0.05 rad in 0.5 s
    for target in (0.05, 0.0):
        start = robot.joint_positions()[5]
        goal = q0[5] + target
        for i in range(1, n + 1):
            q = q0.copy()
            q[5] = start + (goal - start) * i / n
            robot.servo_joints(q)
            robot.sync()
        for _ in range(250):
            robot.servo_joints(q)
            robot.sync()
        assert abs(robot.joint_positions()[5] - goal) < 0.005
    robot.stop()
    assert robot.fault() is Fault.NONE
