"""The ur_rtde driver process: a crash, a hang or a stalled controller is a fault for the tree,
never the end of the process that ticks it. Its own module: it needs its own simulated
controller (UR's ports admit one per host)."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import pytest
from _ursim_helpers import small_cell, ur_config
from test_ur_faults import _assert_refuses_motion, _servo_step, _threads, _threads_gone

from tendtree.sim.ursim.process import UrsimProcess
from tendtree.skills.errors import RobotFaultError
from tendtree.skills.robot import Fault
from tendtree.skills.ur.config import ConnectionConfig
from tendtree.skills.ur.driver import DriverError, DriverProcess
from tendtree.skills.ur.robot import URRobot

pytest.importorskip("rtde_control")


def _children() -> set[int]:
    """Process ids of this process's live children (Linux /proc)."""
    pids: set[int] = set()
    for task in Path(f"/proc/{os.getpid()}/task").iterdir():
        text = (task / "children").read_text().split()
        pids.update(int(p) for p in text)
    return pids


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return False
    return state != "Z"


def test_driver_answers_and_refuses_what_it_does_not_know() -> None:
    drv = DriverProcess()
    try:
        assert drv.call("ping", 1, "x", timeout=5.0) == [1, "x"]
        with pytest.raises(DriverError, match="not a driver call"):
            drv.call("rt", "c", "__del__", [], timeout=1.0)
        with pytest.raises(DriverError, match="unknown driver operation"):
            drv.call("format_disk", timeout=1.0)
        with pytest.raises(DriverError, match="not connected"):
            drv.call("rt", "c", "servoJ", [[0.0] * 6, 0, 0, 0.002, 0.1, 300], timeout=1.0)
        assert drv.alive()
    finally:
        drv.close()
    assert not drv.alive() and not _alive(drv.pid)


@pytest.fixture(scope="module")
def cell_and_sim(tmp_path_factory):
    cfg, path = small_cell(tmp_path_factory.mktemp("ursim"))
    sim = UrsimProcess(["--cell", str(path), "--camera-port", "0"])
    sim.start()
    yield cfg, sim
    sim.stop()
    assert sim.proc is None


@pytest.fixture
def robot(cell_and_sim):
    cfg, sim = cell_and_sim
    before_threads, before_children = _threads(), _children()
    r = URRobot(ur_config(cfg, sim.info, camera=False))
    r.connect()
    yield r
    r.disconnect()
    assert not _threads_gone(before_threads)
    assert _children() <= before_children, "a driver process was left behind"


def _step_until_fault(robot, step, max_time: float = 0.5) -> tuple[float, float]:
    t0, w0 = robot.time, time.monotonic()
    while robot.fault() is Fault.NONE and robot.time - t0 < max_time:
        try:
            step()
        except RobotFaultError:
            pass
        robot.sync()
    return robot.fault_time - t0, time.monotonic() - w0


def test_a_driver_crash_is_a_lost_connection_and_reconnect_recovers(robot) -> None:
    step = _servo_step(robot)
    for _ in range(50):
        step()
        robot.sync()
    old = robot.driver_pid
    os.kill(old, signal.SIGSEGV)  # what ur_rtde's reconnect race did to the whole process
    latency, wall = _step_until_fault(robot, step)
    assert robot.fault() is Fault.DISCONNECTED
    assert "SIGSEGV" in robot.fault_reason()
    assert latency <= 0.1 and wall < 0.5
    _assert_refuses_motion(robot)
    robot.reconnect()
    assert robot.fault() is Fault.NONE and robot.driver_pid != old
    assert not _alive(old)
    for _ in range(20):
        step()
        robot.sync()
    assert robot.fault() is Fault.NONE


def test_a_driver_that_stops_answering_is_faulted_and_replaced(robot) -> None:
    step = _servo_step(robot)
    for _ in range(20):
        step()
        robot.sync()
    old = robot.driver_pid
    os.kill(old, signal.SIGSTOP)  # alive, but answers nothing
    latency, wall = _step_until_fault(robot, step)
    assert robot.fault() is Fault.DISCONNECTED
    assert "did not answer" in robot.fault_reason()
    assert latency <= 0.1 and wall < 0.5
    t = time.monotonic()
    robot.stop()  # must not block on the silent driver
    assert time.monotonic() - t < 0.2
    robot.reconnect()
    assert robot.fault() is Fault.NONE and not _alive(old)


def test_connect_has_a_deadline_while_the_state_stream_is_stalled(cell_and_sim) -> None:
    cfg, sim = cell_and_sim
    before = _children()
    base = ur_config(cfg, sim.info, camera=False)
    conn = ConnectionConfig(host="127.0.0.1", connect_timeout_s=1.0, connect_retries=2)
    r = URRobot(type(base)(connection=conn, tool=base.tool, camera=base.camera))
    assert sim.dashboard("sim stall 30").startswith("stalling")
    try:
        t = time.monotonic()
        with pytest.raises(RobotFaultError, match="connect_timeout_s = 1.0 s"):
            r.connect()
        took = time.monotonic() - t
    finally:
        sim.dashboard("sim stall 0")
    print(f"connect to a stalled controller failed after {took:.2f} s (2 attempts of 1 s)")
    # bounded by the attempts' deadlines plus the driver's start and tear-down (before: it never
    # returned); generous, as a loaded machine starts processes slowly
    assert took < 2 * 1.0 + 4.0
    assert not r.connected
    assert _children() <= before
    time.sleep(0.2)
    # the stream is back: a robot connects (with the default deadline: on a loaded machine a
    # healthy connect can itself take longer than the 1 s used to provoke the time-out)
    with URRobot(base) as again:
        again.sync()
        assert again.fault() is Fault.NONE
