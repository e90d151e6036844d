"""A stalled RTDE stream: reported within 100 ms of robot time, motion refused, explicit
reconnect, and no thread left once the controller is gone. In a module of its own: it needs its
own controller (UR's ports admit one per host)."""

from __future__ import annotations

import time

import pytest
from _ursim_helpers import small_cell, ur_config
from test_ur_faults import (
    _assert_refuses_motion,
    _servo_step,
    _threads,
    _threads_gone,
    _until_fault,
)

from tendtree.sim.ursim.process import UrsimProcess
from tendtree.skills.robot import Fault
from tendtree.skills.ur.robot import URRobot

pytest.importorskip("rtde_control")


def test_stalled_rtde_stream(tmp_path) -> None:
    # its own controller: after a stall ur_rtde's stale receive interface only finishes closing
    # when the controller drops that connection, so the thread check comes after the controller
    # has gone (the backend never blocks on it: the close is bounded to 5 s)
    cfg, path = small_cell(tmp_path)
    sim = UrsimProcess(["--cell", str(path), "--camera-port", "0"])
    before = _threads()
    sim.start()
    robot = URRobot(ur_config(cfg, sim.info, camera=False))
    try:
        robot.connect()
        step = _servo_step(robot)
        for _ in range(50):
            step()
            robot.sync()
        assert sim.dashboard("sim stall 0.6").startswith("stalling")
        latency, wall = _until_fault(robot, step)
        print(
            f"stalled stream detected after {latency * 1e3:.0f} ms robot time, "
            f"{wall * 1e3:.0f} ms wall"
        )
        assert robot.fault() is Fault.DISCONNECTED
        assert "stalled" in robot.fault_reason()
        assert 0.04 <= latency <= 0.1 and wall < 0.5
        _assert_refuses_motion(robot)
        time.sleep(0.6)
        robot.reconnect()
        assert robot.fault() is Fault.NONE
    finally:
        robot.disconnect()
        sim.stop()
    assert sim.proc is None
    left = _threads_gone(before)
    assert not left, f"threads left behind: {left}"
