"""The simulated controller's protocol layer, driven by the unmodified ur_rtde 1.6.5 client.

In-process: RTDE recipes and the URScript splitter. Over loopback: a controller subprocess with
the contact-free kinematic arm (``--kinematic``), so these tests check the protocol, not physics
(physics is in test_ur_backend.py).
"""

from __future__ import annotations

import struct
import time

import numpy as np
import pytest

from tendtree.sim.ursim.process import UrsimProcess
from tendtree.sim.ursim.rtde_server import Recipe, variable_type
from tendtree.sim.ursim.script_server import ProgramSplitter

rtde_control = pytest.importorskip("rtde_control")
rtde_receive = pytest.importorskip("rtde_receive")
rtde_io = pytest.importorskip("rtde_io")


def test_variable_types() -> None:
    assert variable_type("actual_q", "output") == "VECTOR6D"
    assert variable_type("safety_status_bits", "output") == "UINT32"
    assert variable_type("actual_digital_output_bits", "output") == "UINT64"
    assert variable_type("input_double_register_23", "input") == "DOUBLE"
    assert variable_type("input_int_register_48", "input") is None
    assert variable_type("output_int_register_0", "input") is None  # outputs are not writable
    assert variable_type("no_such_field", "output") is None


def test_recipe_round_trip() -> None:
    r = Recipe(
        3,
        ["input_int_register_0", "input_double_register_0", "tool_digital_output_mask"],
        ["INT32", "DOUBLE", "UINT8"],
    )
    data = r.pack(
        {"input_int_register_0": 11, "input_double_register_0": 0.25, "tool_digital_output_mask": 1}
    )
    assert data == bytes([3]) + struct.pack(">idB", 11, 0.25, 1)
    assert r.unpack(data[1:]) == {
        "input_int_register_0": 11,
        "input_double_register_0": 0.25,
        "tool_digital_output_mask": 1,
    }
    v = Recipe(1, ["actual_q"], ["VECTOR6D"])
    assert v.unpack(v.pack({"actual_q": (1, 2, 3, 4, 5, 6)})[1:])["actual_q"] == (1, 2, 3, 4, 5, 6)


def test_program_splitter() -> None:
    sp = ProgramSplitter()
    assert sp.feed("def prog():\n  textmsg(1)\n") == []
    assert sp.feed("  if True:\n    x = 1\n  end\nend\nstopj(2)\n") == [
        "def prog():\n  textmsg(1)\n  if True:\n    x = 1\n  end\nend\n",
        "stopj(2)\n",
    ]


@pytest.fixture(scope="module")
def ursim():
    with UrsimProcess(["--kinematic", "--unlock-delay", "0.2"]) as sim:
        yield sim


def test_clients_connect_and_read_state(ursim) -> None:
    t0 = time.monotonic()
    r = rtde_receive.RTDEReceiveInterface("127.0.0.1")  # all default variables, 500 Hz
    c = rtde_control.RTDEControlInterface("127.0.0.1")
    connect_s = time.monotonic() - t0
    try:
        assert connect_s < 3.0
        assert c.isProgramRunning()
        ts0 = r.getTimestamp()
        time.sleep(0.2)
        dt = r.getTimestamp() - ts0
        assert 0.1 < dt < 0.4  # the controller clock runs in real time
        q = np.array(r.getActualQ())
        np.testing.assert_allclose(
            q, [-np.pi / 2, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0], atol=1e-9
        )
        assert r.getSafetyMode() == 1 and not r.isProtectiveStopped()
        assert r.getRobotMode() == 7 and r.getRuntimeState() == 2
        # a second control client finds the command registers taken, as on a real controller
        with pytest.raises(RuntimeError, match="already in use"):
            rtde_control.RTDEControlInterface("127.0.0.1")
    finally:
        c.disconnect()
        r.disconnect()


def test_blocking_moves_and_servo(ursim) -> None:
    r = rtde_receive.RTDEReceiveInterface("127.0.0.1")
    c = rtde_control.RTDEControlInterface("127.0.0.1")
    try:
        q0 = np.array(r.getActualQ())
        goal = q0 + np.array([0.2, -0.1, 0.1, 0.0, 0.0, 0.3])
        t = time.monotonic()
        assert c.moveJ(goal.tolist(), 1.0, 2.0)
        took = time.monotonic() - t
        np.testing.assert_allclose(r.getActualQ(), goal, atol=2e-4)
        assert 0.7 * (0.3 / 1.0 + 0.5) < took < 3.0  # trapezoid: 0.3 rad at 1 rad/s, 2 rad/s²
        # streamed servoJ with initPeriod/waitPeriod, 0.5 s at 0.2 rad/s on the last joint
        target = goal.copy()
        for _ in range(250):
            t_start = c.initPeriod()
            target[5] += 0.2 * 0.002
            assert c.servoJ(target.tolist(), 0.0, 0.0, 0.002, 0.1, 300)
            c.waitPeriod(t_start)
        time.sleep(0.1)
        assert abs(r.getActualQ()[5] - target[5]) < 0.01
        assert c.servoStop()
        pose = np.array(r.getActualTCPPose())
        pose[2] += 0.02
        assert c.moveL(pose.tolist(), 0.1, 0.5)
        assert abs(r.getActualTCPPose()[2] - pose[2]) < 1e-4
        assert c.setTcp([0.0, 0.0, 0.15, 0.0, 0.0, 0.0])
        assert np.allclose(c.getTCPOffset(), [0.0, 0.0, 0.15, 0.0, 0.0, 0.0])
    finally:
        c.stopScript()
        c.disconnect()
        r.disconnect()


def test_io_read_back(ursim) -> None:
    r = rtde_receive.RTDEReceiveInterface("127.0.0.1")
    io = rtde_io.RTDEIOInterface("127.0.0.1")
    try:
        assert io.setToolDigitalOut(0, True)
        assert io.setStandardDigitalOut(3, True)
        time.sleep(0.05)
        assert r.getDigitalOutState(16) and r.getDigitalOutState(3)
        assert r.getActualDigitalOutputBits() == (1 << 16) | (1 << 3)
        # the kinematic arm's cup seals whenever the pump is on: vacuum switch on tool DI0
        assert r.getActualDigitalInputBits() & (1 << 16)
        assert io.setToolDigitalOut(0, False) and io.setStandardDigitalOut(3, False)
        time.sleep(0.05)
        assert r.getActualDigitalOutputBits() == 0
    finally:
        io.disconnect()
        r.disconnect()


def test_dashboard_and_protective_stop(ursim) -> None:
    assert ursim.dashboard("PolyscopeVersion").startswith("URSoftware 5.")
    assert ursim.dashboard("robotmode") == "Robotmode: RUNNING"
    r = rtde_receive.RTDEReceiveInterface("127.0.0.1")
    c = rtde_control.RTDEControlInterface("127.0.0.1")
    try:
        assert ursim.dashboard("sim protective_stop test") == "protective stop"
        time.sleep(0.05)
        assert r.isProtectiveStopped() and r.getSafetyMode() == 3
        assert not c.isProgramRunning()
        assert not c.servoJ(r.getActualQ(), 0.0, 0.0, 0.002, 0.1, 300)  # refused at once
        assert ursim.dashboard("safetystatus") == "Safetystatus: PROTECTIVE_STOP"
        time.sleep(0.25)  # the controller refuses to unlock before --unlock-delay
        assert ursim.dashboard("unlock protective stop") == "Protective stop releasing"
        time.sleep(0.05)
        assert not r.isProtectiveStopped()
        assert not c.isProgramRunning()  # a protective stop ends the program: upload it again
        assert c.reuploadScript()
        time.sleep(0.1)
        assert c.isProgramRunning()
    finally:
        c.stopScript()
        c.disconnect()
        r.disconnect()
