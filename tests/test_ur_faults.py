"""Fault injection on the simulated controller: the UR backend reports each fault within 100 ms
of robot time with a clear reason, refuses motion, does not hang and leaves no thread behind."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from _ursim_helpers import small_cell, ur_config

from tendtree.sim.ursim.process import UrsimProcess
from tendtree.skills.errors import RobotFaultError
from tendtree.skills.robot import Fault, ForceModeCommand
from tendtree.skills.transforms import make_T
from tendtree.skills.ur.robot import URRobot

pytest.importorskip("rtde_control")

UNLOCK_DELAY = 0.3


@pytest.fixture(scope="module")
def cell_and_sim(tmp_path_factory):
    cfg, path = small_cell(tmp_path_factory.mktemp("ursim"))
    sim = UrsimProcess(
        ["--cell", str(path), "--camera-port", "0", "--unlock-delay", str(UNLOCK_DELAY)]
    )
    sim.start()
    yield cfg, sim
    sim.stop()
    assert sim.proc is None


def _threads() -> set[str]:
    return {t.name for t in threading.enumerate()}


def _threads_gone(before: set[str], within_s: float = 15.0) -> set[str]:
    """Threads still alive beyond ``before`` after waiting up to ``within_s`` (closing ur_rtde
    interfaces after a stall can take several seconds, but must end)."""
    deadline = time.monotonic() + within_s
    while time.monotonic() < deadline and not _threads() <= before:
        time.sleep(0.1)
    return _threads() - before


@pytest.fixture
def robot(cell_and_sim):
    cfg, sim = cell_and_sim
    before = _threads()
    r = URRobot(ur_config(cfg, sim.info, camera=False))
    r.connect()
    yield r
    r.disconnect()
    left = _threads_gone(before)
    assert not left, f"threads left behind: {left}"


def _until_fault(robot, step, max_time: float = 0.5) -> tuple[float, float]:
    """Keep stepping until a fault is reported; return (robot time, wall time) it took [s]."""
    t0, w0 = robot.time, time.monotonic()
    while robot.fault() is Fault.NONE and robot.time - t0 < max_time:
        try:
            step()
        except RobotFaultError:
            pass
        robot.sync()
    return robot.fault_time - t0, time.monotonic() - w0


def _servo_step(robot):
    q = robot.joint_positions()
    q[5] += 0.001
    return lambda: robot.servo_joints(q)


def _assert_refuses_motion(robot) -> None:
    t = time.monotonic()
    with pytest.raises(RobotFaultError, match="refused"):
        robot.servo_joints(robot.joint_positions())
    with pytest.raises(RobotFaultError):
        robot.force_mode(ForceModeCommand(np.eye(4), np.zeros(6), np.zeros(6), np.full(6, 0.01)))
    with pytest.raises(RobotFaultError):
        robot.zero_ft()
    robot.stop()  # must not raise or block
    assert time.monotonic() - t < 0.05


def test_protective_stop_mid_insertion(robot, cell_and_sim) -> None:
    _, sim = cell_and_sim
    start = robot.tcp_pose()
    for i in range(1, 301):  # down 9 cm at 0.15 m/s, then press along the tool axis
        robot.servo_tcp(start @ make_T(p=[0.0, 0.0, 0.09 * i / 300]))
        robot.sync()
    robot.zero_ft()
    robot.force_mode(
        ForceModeCommand(
            robot.tcp_pose(),
            np.array([0, 0, 1, 0, 0, 0.0]),
            np.array([0, 0, 10.0, 0, 0, 0]),
            np.array([0.01, 0.01, 0.05, 0.05, 0.05, 0.05]),
        )
    )
    for _ in range(100):
        robot.sync()
    assert sim.dashboard("sim protective_stop collision with the holder") == "protective stop"
    latency, wall = _until_fault(robot, lambda: None)
    print(
        f"protective stop detected after {latency * 1e3:.0f} ms robot time, "
        f"{wall * 1e3:.0f} ms wall"
    )
    assert robot.fault() is Fault.PROTECTIVE_STOP
    assert "protective stop" in robot.fault_reason() and "teach pendant" in robot.fault_reason()
    assert latency <= 0.1 and wall < 0.5
    _assert_refuses_motion(robot)
    # never unlocked automatically: reconnecting while stopped fails and says why
    with pytest.raises(RobotFaultError, match="protective stop"):
        robot.reconnect()
    time.sleep(UNLOCK_DELAY)
    assert sim.dashboard("unlock protective stop") == "Protective stop releasing"  # the person
    robot.reconnect()
    assert robot.fault() is Fault.NONE
    robot.sync()
    robot.servo_joints(robot.joint_positions())


def test_dropped_connection(robot, cell_and_sim) -> None:
    _, sim = cell_and_sim
    step = _servo_step(robot)
    for _ in range(50):
        step()
        robot.sync()
    assert sim.dashboard("sim drop") == "dropping connections"
    latency, wall = _until_fault(robot, step)
    print(
        f"dropped connection detected after {latency * 1e3:.0f} ms robot time, "
        f"{wall * 1e3:.0f} ms wall"
    )
    assert robot.fault() is Fault.DISCONNECTED
    assert "connection" in robot.fault_reason() or "stalled" in robot.fault_reason()
    assert latency <= 0.1 and wall < 0.5
    _assert_refuses_motion(robot)
    robot.reconnect()  # explicit
    assert robot.fault() is Fault.NONE
