"""The simulated controller against hostile local clients: a flood on the dashboard, hundreds of
idle sockets, malformed RTDE packages and bad fault-injection requests. A URRobot connected and
syncing meanwhile never faults, nothing leaks threads, and every bad request gets an answer
instead of a traceback. (The loop's lateness under these loads is measured, not asserted, by
benchmarks/ursim_hostile_clients.py.)"""

from __future__ import annotations

import socket
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from _ursim_helpers import small_cell, ur_config

from tendtree.sim.ursim.process import UrsimProcess
from tendtree.sim.ursim.tcp_server import MAX_CLIENTS, TcpServer, read_lines
from tendtree.skills.robot import Fault
from tendtree.skills.ur.robot import URRobot

pytest.importorskip("rtde_control")


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    _, path = small_cell(tmp_path_factory.mktemp("ursim"))
    with UrsimProcess(["--kinematic", "--camera-port", "0"]) as s:
        yield s


def _threads_of(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("Threads:"):
            return int(line.split()[1])
    raise AssertionError("no Threads line")


def _sync_while(robot: URRobot, busy: threading.Thread) -> int:
    """Stream a hold target and sync until ``busy`` ends; return the periods synced."""
    q = robot.joint_positions()
    n = 0
    while busy.is_alive() or n < 250:
        robot.servo_joints(q)
        robot.sync()
        n += 1
        assert robot.fault() is Fault.NONE, robot.fault_reason()
    return n


def _robot(sim: UrsimProcess, tmp_path: Path) -> URRobot:
    cfg, _ = small_cell(tmp_path)
    return URRobot(ur_config(cfg, sim.info, camera=False))


def _dashboard_socket() -> socket.socket:
    s = socket.create_connection(("127.0.0.1", 29999), timeout=5.0)
    s.recv(4096)  # welcome
    return s


def test_a_dashboard_flood_is_cut_and_the_loop_keeps_time(sim, tmp_path) -> None:
    reply: list[bytes] = []

    def flood() -> None:
        s = _dashboard_socket()
        try:
            chunk = b"x" * (1 << 20)
            for _ in range(30):  # 30 MB, no newline
                s.sendall(chunk)
        except OSError:
            pass  # the server closed the connection: what it should do
        try:
            reply.append(s.recv(4096))
        except OSError:
            reply.append(b"")
        s.close()

    with _robot(sim, tmp_path) as robot:
        for _ in range(100):
            robot.sync()
        t = threading.Thread(target=flood)
        t.start()
        _sync_while(robot, t)
    assert b"more than 4096 bytes without a newline" in reply[0]
    assert sim.dashboard("robotmode") == "Robotmode: RUNNING"  # the server still answers


def test_hundreds_of_idle_sockets_are_capped(sim, tmp_path) -> None:
    pid = sim.info["pid"]
    before = _threads_of(pid)
    socks: list[socket.socket] = []

    def open_many() -> None:
        for port in (29999, 30003, 30004):
            for _ in range(270):
                try:
                    socks.append(socket.create_connection(("127.0.0.1", port), timeout=5.0))
                except OSError:
                    pass

    with _robot(sim, tmp_path) as robot:
        for _ in range(100):
            robot.sync()
        during_connect = _threads_of(pid)
        t = threading.Thread(target=open_many)
        t.start()
        _sync_while(robot, t)
        time.sleep(0.3)
        held = _threads_of(pid)
        for s in socks:
            s.close()
    print(
        f"{len(socks)} idle sockets: controller threads {before} -> {held} "
        f"(with the robot connected: {during_connect})"
    )
    assert len(socks) > 3 * MAX_CLIENTS  # the connects beyond the cap were accepted, then cut
    # each server serves at most MAX_CLIENTS (one thread each; RTDE two per client)
    assert held <= during_connect + 4 * MAX_CLIENTS
    deadline = time.monotonic() + 5.0
    while _threads_of(pid) > during_connect and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _threads_of(pid) <= during_connect  # every slot is free again
    assert sim.dashboard("robotmode") == "Robotmode: RUNNING"


class _Echo(TcpServer):
    def _serve(self, c: socket.socket) -> None:
        for line in read_lines(c.recv, 64):
            c.sendall(line + b"\n")


def test_a_silent_client_is_closed_after_the_idle_time_out() -> None:
    srv = _Echo("127.0.0.1", 0, "echo", idle_timeout_s=0.3)
    srv.start()
    try:
        assert srv._sock is not None
        port = srv._sock.getsockname()[1]
        with socket.create_connection(("127.0.0.1", port), timeout=5.0) as c:
            c.sendall(b"ping\n")
            assert c.recv(16) == b"ping\n"
            t = time.monotonic()
            assert c.recv(16) == b""  # closed by the server, not by us
            waited = time.monotonic() - t
        assert 0.25 < waited < 3.0
        assert srv.client_count() == 0
    finally:
        srv.stop()


def _rtde_package(ptype: int, payload: bytes = b"") -> bytes:
    return struct.pack(">HB", 3 + len(payload), ptype) + payload


def _read_package(s: socket.socket) -> tuple[int, bytes]:
    head = b""
    while len(head) < 3:
        head += s.recv(3 - len(head))
    size, ptype = struct.unpack(">HB", head)
    body = b""
    while len(body) < size - 3:
        body += s.recv(size - 3 - len(body))
    return ptype, body


def test_malformed_rtde_packages_get_a_protocol_error(sim) -> None:
    with socket.create_connection(("127.0.0.1", 30004), timeout=5.0) as s:
        for bad in (
            _rtde_package(ord("O"), b"\x01"),  # output set-up without its frequency
            _rtde_package(ord("I"), b"\xff\xfe"),  # input set-up that is not text
            _rtde_package(ord("V"), b""),  # protocol request without a version
            _rtde_package(ord("U"), b""),  # data package without a recipe id
        ):
            s.sendall(bad)
            ptype, body = _read_package(s)
            assert ptype == ord("M"), (bad, ptype, body)
            assert b"malformed package" in body
        s.sendall(_rtde_package(ord("V"), struct.pack(">H", 2)))  # the connection still works
        assert _read_package(s) == (ord("V"), b"\x01")


@pytest.mark.parametrize("arg", ["abc", "nan", "-1", "inf", "1e9"])
def test_bad_stall_requests_are_refused(sim, arg) -> None:
    reply = sim.dashboard(f"sim stall {arg}")
    assert reply.startswith("error: sim stall takes seconds"), reply


def test_ipv6_loopback_binds() -> None:
    ports = ["--rtde-port", "40004", "--dashboard-port", "40999", "--script-port", "40003"]
    p = subprocess.Popen(
        [sys.executable, "-m", "tendtree.sim.ursim", "--kinematic", "--host", "::1", *ports],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert p.stdout is not None
        line = p.stdout.readline()
        assert line.startswith("URSIM READY"), line + (p.stderr.read() if p.stderr else "")
        with socket.create_connection(("::1", 40999), timeout=5.0) as s:
            f = s.makefile("rwb")
            f.readline()
            f.write(b"robotmode\n")
            f.flush()
            assert f.readline().decode().strip() == "Robotmode: RUNNING"
    finally:
        p.terminate()
        p.wait(10)
