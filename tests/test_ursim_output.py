"""The simulated controller's own output: read as it comes (a full pipe must never block the
controller) and throttled where a client can provoke it at will."""

from __future__ import annotations

import logging
import socket
import struct
import time

import pytest
from _ursim_helpers import small_cell, ur_config

from tendtree.sim.ursim.process import UrsimProcess
from tendtree.sim.ursim.tcp_server import ThrottledLog
from tendtree.skills.robot import Fault
from tendtree.skills.ur.robot import URRobot

pytest.importorskip("rtde_control")


def test_a_chatty_controller_does_not_block_on_its_own_log(tmp_path) -> None:
    """The controller's output pipe is read as it comes: with debug logging, 1 500 RTDE
    connections opened and closed write ~100 kB (more than a pipe holds); a pipe nobody read
    would block every log call, and the RTDE connection threads with it (none would be
    forgotten, the 16-client cap would refuse the robot)."""
    with UrsimProcess(["--kinematic", "--camera-port", "0", "--log-level", "DEBUG"]) as s:
        for _ in range(1500):
            with socket.create_connection(("127.0.0.1", 30004), timeout=5.0) as c:
                c.sendall(struct.pack(">HBH", 5, ord("V"), 2))
                c.recv(16)
        cfg, _ = small_cell(tmp_path)
        with URRobot(ur_config(cfg, s.info, camera=False)) as robot:
            for _ in range(250):
                robot.sync()
            assert robot.fault() is Fault.NONE, robot.fault_reason()
        out = s.stop()
    assert sum(len(line) for line in s.output) > 65536
    assert "rtde connection" in out
    assert len(s.output) <= s.output.maxlen  # bounded: the newest lines


def test_repeated_refusals_are_logged_once_a_second() -> None:
    """A client that provokes the same warning again and again gets one line a second."""
    records: list[str] = []

    class Keep(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            records.append(record.getMessage())

    logger = logging.getLogger("tendtree.test.throttle")
    logger.addHandler(Keep())
    logger.setLevel(logging.INFO)
    log = ThrottledLog(logger, interval_s=0.2)
    for _ in range(1000):
        log(logging.WARNING, "refused", "closing client %d", 7)
    log(logging.WARNING, "other", "another kind")
    time.sleep(0.25)
    log(logging.WARNING, "refused", "closing client %d", 8)
    assert records == [
        "closing client 7",
        "another kind",
        "closing client 8 (999 more like it in the last 0.2 s not logged)",
    ]
