"""URRobot through the real ur_rtde client against the simulated controller on the MuJoCo cell."""

from __future__ import annotations

import time

import numpy as np
import pytest
from _ursim_helpers import small_cell, ur_config

from tendtree.sim.scene import build
from tendtree.sim.ursim.process import UrsimProcess
from tendtree.skills.errors import ForceLimitError
from tendtree.skills.robot import ForceModeCommand, check_robot
from tendtree.skills.transforms import make_T, pose_error
from tendtree.skills.ur.robot import URRobot

pytest.importorskip("rtde_control")


@pytest.fixture(scope="module")
def cell_and_sim(tmp_path_factory):
    cfg, path = small_cell(tmp_path_factory.mktemp("ursim"))
    with UrsimProcess(["--cell", str(path)]) as sim:
        yield cfg, sim


@pytest.fixture
def robot(cell_and_sim):
    cfg, sim = cell_and_sim
    r = URRobot(ur_config(cfg, sim.info))
    t0 = time.monotonic()
    with r:
        r.connect_seconds = time.monotonic() - t0  # type: ignore[attr-defined]
        yield r


def test_check_robot_passes(robot) -> None:
    passed = check_robot(robot)
    assert len(passed) == 18


def test_camera_and_calibration_match_the_cell(robot, cell_and_sim) -> None:
    cfg, _ = cell_and_sim
    geo = build(cfg)[1]
    dp, da = pose_error(robot.tcp_T_cam(), geo.tcp_T_cam)
    assert dp < 1e-9 and da < 1e-9
    k = robot.camera_intrinsics()
    assert (k.width, k.height) == (160, 120)
    img = robot.camera_image()
    assert img.shape == (120, 160, 3) and img.std() > 5.0  # a rendered scene, not a blank frame


def test_tcp_pose_is_the_cells_tcp(robot) -> None:
    q = robot.joint_positions()
    dp, da = pose_error(robot.tcp_pose(), robot.kinematics.fk(q))
    assert dp < 1e-6 and da < 1e-6
    # the default cell starts with the TCP 15 cm above the part on the table, tool pointing down
    assert robot.tcp_pose()[2, 2] < -0.999


def test_speed_and_force_limits_are_enforced(robot) -> None:
    q = robot.joint_positions()
    sent = robot.servo_joints(q + 1.0)
    step = robot.config.limits.max_joint_speed * robot.period
    np.testing.assert_allclose(np.abs(sent - q), step, rtol=1e-9, atol=1e-6)
    robot.stop()
    cmd = ForceModeCommand(
        robot.tcp_pose(),
        np.array([0, 0, 1, 0, 0, 0.0]),
        np.array([0, 0, 60.0, 0, 0, 0]),
        np.array([0.01, 0.01, 0.05, 0.1, 0.1, 0.1]),
    )
    with pytest.raises(ForceLimitError, match="max_force"):
        robot.force_mode(cmd)


def _sync_until(robot, cond, timeout: float = 0.5) -> float:
    """Sync until cond() holds; return the robot time it took [s] (inf on time-out)."""
    t0 = robot.time
    while robot.time - t0 < timeout:
        robot.sync()
        if cond():
            return robot.time - t0
    return float("inf")


def test_suction_read_back(robot) -> None:
    robot.set_suction(True)
    assert _sync_until(robot, robot.suction_on) < 0.1
    assert not robot.suction_sealed()  # the cup is 15 cm above the part: no vacuum
    robot.set_suction(False)
    assert _sync_until(robot, lambda: not robot.suction_on()) < 0.1


def test_force_mode_presses_with_the_protocol_sign(robot) -> None:
    """Lower the cup onto the part, press 10 N along the tool axis: the wrench reads +Fz."""
    start = robot.tcp_pose()
    goal = start @ make_T(p=[0.0, 0.0, 0.13])  # 2 cm above the part's top
    n = int(0.13 / (0.1 * robot.period))  # 0.1 m/s
    for i in range(1, n + 1):
        robot.servo_tcp(start @ make_T(p=[0.0, 0.0, 0.13 * i / n]))
        robot.sync()
    for _ in range(100):
        robot.servo_tcp(goal)
        robot.sync()
    robot.stop()
    robot.zero_ft()
    cmd = ForceModeCommand(
        robot.tcp_pose(),
        np.array([0, 0, 1, 0, 0, 0.0]),
        np.array([0, 0, 10.0, 0, 0, 0]),
        np.array([0.01, 0.01, 0.05, 0.05, 0.05, 0.05]),
        damping=0.05,
        gain_scaling=1.0,
    )
    robot.force_mode(cmd)
    t_end = robot.time + 2.0
    fz = []
    while robot.time < t_end:
        robot.sync()
        fz.append(robot.wrench()[2])
    robot.force_mode_stop()
    settled = float(np.mean(fz[-100:]))
    assert 7.0 < settled < 13.0, settled  # pressing down reads +Fz in the TCP frame
    assert robot.tcp_pose()[2, 3] < goal[2, 3] - 0.01  # it moved down onto the part


def test_servo_in_force_mode_moves_the_held_axes_and_stops_with_it(robot) -> None:
    """ur_rtde runs its servo thread beside force mode: a servo target moves the held axes (a
    spiral search's lateral set point) while the compliant axis follows the force, and leaving
    force mode ends the stream too (the arm must not be driven back to the last target)."""
    robot.stop()
    start = robot.tcp_pose()
    for i in range(1, 151):  # 3 cm up, away from anything below the tool
        robot.servo_tcp(start @ make_T(p=[0.0, 0.0, -0.03 * i / 150]))
        robot.sync()
    robot.stop()
    robot.zero_ft()  # free air reads zero
    p0 = robot.tcp_pose()
    cmd = ForceModeCommand(
        p0,
        np.array([0, 0, 1, 0, 0, 0.0]),
        np.array([0, 0, -5.0, 0, 0, 0]),  # in free air: climb along -z at the speed limit
        np.array([0.01, 0.01, 0.02, 0.05, 0.05, 0.05]),
        damping=0.05,
        gain_scaling=1.0,
    )
    robot.force_mode(cmd)
    for _ in range(10):  # the controller reads one command a cycle: let it take this one
        robot.sync()
    n = 250  # 0.5 s: 5 mm along the tool's x, held axis
    for i in range(1, n + 1):
        robot.servo_tcp(p0 @ make_T(p=[0.005 * i / n, 0.0, 0.0]))
        robot.sync()
    for _ in range(100):
        robot.servo_tcp(p0 @ make_T(p=[0.005, 0.0, 0.0]))
        robot.sync()
    moved = np.linalg.inv(p0) @ robot.tcp_pose()
    assert abs(moved[0, 3] - 0.005) < 0.5e-3, moved[:3, 3]  # the held axis followed the target
    assert moved[2, 3] < -0.004, moved[:3, 3]  # the compliant axis followed the force (climbed)
    robot.force_mode_stop()
    p_stop = robot.tcp_pose()
    for _ in range(250):
        robot.sync()
    drift = float(np.linalg.norm(robot.tcp_pose()[:3, 3] - p_stop[:3, 3]))
    assert drift < 0.5e-3, drift  # not pulled back to the last servo target's z
    assert float(np.max(np.abs(robot.joint_velocities()))) < 1e-2
