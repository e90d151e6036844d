"""What keeps the simulated controller's 500 Hz loop on time: its cycle writes the RTDE output
packages itself and never blocks on a client (a client that stops reading loses whole packages,
the framing survives), the loop can run at real-time priority (and the client: the episode's
thread and the ur_rtde driver), and the camera renderer stays below the loop's priority whoever
renices the controller. (The loop's lateness is measured by
benchmarks/ursim_realtime.py, not asserted.)"""

from __future__ import annotations

import os
import socket
import struct
import threading
import time
from pathlib import Path

import pytest
from _ursim_helpers import small_cell, ur_config
from _view_helpers import free_port

from tendtree.experiments.ursim_session import _client_real_time
from tendtree.sim.ursim.process import UrsimProcess
from tendtree.sim.ursim.remote_operator import DashboardClient
from tendtree.sim.ursim.rtde_server import (
    DATA_PACKAGE,
    OUTPUT_TYPES,
    Recipe,
    RTDEServer,
    StateBoard,
    _Connection,
)
from tendtree.skills.ur.robot import URRobot


def _recipe() -> Recipe:
    names = ["timestamp"] + [n for n, t in OUTPUT_TYPES.items() if t == "VECTOR6D"]
    return Recipe(1, names, [OUTPUT_TYPES[n] for n in names], 500.0)


def _outputs(cycle: int, recipe: Recipe) -> dict:
    out: dict = {n: (float(cycle),) * 6 for n in recipe.names}
    out["timestamp"] = cycle * 0.002
    return out


def _tcp_pair() -> tuple[socket.socket, socket.socket]:
    """(controller side, client side) of a loopback TCP connection with small buffers."""
    with socket.socket() as lst:
        lst.bind(("127.0.0.1", 0))
        lst.listen(1)
        theirs = socket.socket()
        theirs.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        theirs.connect(lst.getsockname())
        ours, _ = lst.accept()
    ours.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 4096)
    return ours, theirs


def test_a_client_that_stops_reading_loses_whole_packages_and_never_blocks_the_cycle() -> None:
    server = RTDEServer(StateBoard(cycle_hz=500.0))
    ours, theirs = _tcp_pair()
    conn = _Connection(server, ours, "test")
    recipe = _recipe()
    conn.output, conn.started, conn.streaming = recipe, True, True
    n = 400  # ~370 kB of packages into a few kB of buffers, the client reading none of them
    for cycle in range(1, n + 1):
        conn.push(cycle, _outputs(cycle, recipe))  # would hang here if a write blocked
    assert conn.dropped > 0
    # the client reads again: what arrives is whole packages, in order, none repeated
    theirs.settimeout(0.5)
    data = b""
    while True:
        try:
            chunk = theirs.recv(65536)
        except TimeoutError:
            break
        if not chunk:
            break
        data += chunk
    size = 3 + 1 + recipe.fmt.size
    assert len(data) % size == 0 and len(data) // size == n - conn.dropped
    stamps = []
    for i in range(0, len(data), size):
        length, ptype, rid = struct.unpack(">HBB", data[i : i + 4])
        assert (length, ptype, rid) == (size, DATA_PACKAGE, 1)
        values = recipe.unpack(data[i + 4 : i + size])
        assert values["actual_q"] == (values["timestamp"] / 0.002,) * 6  # one cycle's values
        stamps.append(values["timestamp"])
    assert stamps == sorted(set(stamps)) and stamps[0] == 0.002
    ours.close()
    theirs.close()


class _ShortWrites:
    """A real socket whose ``send`` takes at most ``limit`` bytes per call, as a kernel does when
    its buffer has room for part of a package only."""

    def __init__(self, sock: socket.socket, limit: int) -> None:
        self._sock, self.limit = sock, limit

    def send(self, data: bytes, flags: int = 0) -> int:
        return self._sock.send(data[: self.limit], flags)

    def __getattr__(self, name: str):
        return getattr(self._sock, name)


def test_a_package_the_kernel_took_in_part_is_finished_before_anything_else() -> None:
    server = RTDEServer(StateBoard(cycle_hz=500.0))
    ours, theirs = _tcp_pair()
    short = _ShortWrites(ours, 100)
    conn = _Connection(server, short, "test")  # type: ignore[arg-type]
    recipe = _recipe()
    conn.output, conn.started, conn.streaming = recipe, True, True
    size = 3 + 1 + recipe.fmt.size
    conn.push(1, _outputs(1, recipe))  # 100 bytes out, the rest pending
    assert len(conn._partial) == size - 100
    conn.push(2, _outputs(2, recipe))  # the rest of package 1 first (100 more): 2 is dropped
    assert conn.dropped == 1
    short.limit = 1 << 20
    conn.push(3, _outputs(3, recipe))  # the tail of 1, then all of 3
    conn._send(struct.pack(">HB", 4, 86) + b"\x01")  # a protocol reply from the reader thread
    ours.close()
    body = _read_all(theirs)
    theirs.close()
    assert len(body) == 2 * size + 4
    stamps = [recipe.unpack(body[i + 4 : i + size])["timestamp"] for i in (0, size)]
    assert stamps == [0.002, 0.006]
    assert body[2 * size :] == struct.pack(">HB", 4, 86) + b"\x01"


def _read_all(s: socket.socket) -> bytes:
    out = b""
    while chunk := s.recv(65536):
        out += chunk
    return out


def _can_use_real_time() -> bool:
    ok = [False]

    def probe() -> None:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
            ok[0] = True
        except (OSError, AttributeError):
            pass

    t = threading.Thread(target=probe)
    t.start()
    t.join()
    return ok[0]


def _policies(pid: int) -> list[int]:
    out = []
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            out.append(os.sched_getscheduler(int(tid)))
        except OSError:
            pass
    return out


def test_the_loop_runs_at_real_time_priority_when_asked_and_time_shared_by_default() -> None:
    if not _can_use_real_time():
        pytest.skip("this host does not let this user use SCHED_FIFO (needs CAP_SYS_NICE)")
    with UrsimProcess(["--kinematic", "--camera-port", "0", "--rt-priority", "10"]) as sim:
        assert sim.proc is not None
        assert _policies(sim.proc.pid).count(os.SCHED_FIFO) == 1  # the loop's thread only
        dash = DashboardClient("127.0.0.1", int(sim.info["dashboard_port"])).connect()
        try:
            assert "real-time priority 10 (SCHED_FIFO)" in dash.request("sim messages")
        finally:
            dash.close()
    with UrsimProcess(["--kinematic", "--camera-port", "0"]) as sim:
        assert sim.proc is not None
        assert os.SCHED_FIFO not in _policies(sim.proc.pid)


def _children(pid: int) -> list[int]:
    text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    return [int(c) for c in text.split()]


def _nices(pid: int) -> set[int]:
    out = set()
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            out.add(os.getpriority(os.PRIO_PROCESS, int(tid)))
        except OSError:
            pass
    return out


def test_the_camera_renderer_stays_ten_nice_levels_below_the_controller(tmp_path) -> None:
    _, path = small_cell(tmp_path)
    with UrsimProcess(["--cell", str(path), "--camera-port", str(free_port())]) as sim:
        assert sim.proc is not None
        base = os.getpriority(os.PRIO_PROCESS, sim.proc.pid)
        cams = [c for c in _children(sim.proc.pid) if "spawn_main" in _cmdline(c)]
        assert len(cams) == 1
        assert _nices(cams[0]) == {min(19, base + 10)}
        # the session renices the whole group (the camera with it): the camera moves back down
        os.setpriority(os.PRIO_PGRP, os.getpgid(sim.proc.pid), base + 3)
        deadline = time.monotonic() + 10.0
        while _nices(cams[0]) != {min(19, base + 13)} and time.monotonic() < deadline:
            time.sleep(0.1)
        assert _nices(cams[0]) == {min(19, base + 13)}


def _cmdline(pid: int) -> str:
    return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()


def test_the_driver_and_the_episodes_thread_run_real_time_when_asked(tmp_path) -> None:
    if not _can_use_real_time():
        pytest.skip("this host does not let this user use SCHED_FIFO (needs CAP_SYS_NICE)")
    cell, _ = small_cell(tmp_path)
    with UrsimProcess(["--kinematic", "--camera-port", "0"]) as sim:
        base = ur_config(cell, sim.info, camera=False)
        fast = base.replace(connection=base.connection.replace(rt_priority=12))
        with URRobot(fast) as robot:
            assert robot.driver_pid is not None
            # the request thread and ur_rtde's receive threads made from it
            assert _policies(robot.driver_pid).count(os.SCHED_FIFO) >= 2
        with URRobot(base) as robot:
            assert robot.driver_pid is not None
            assert os.SCHED_FIFO not in _policies(robot.driver_pid)
    before = os.sched_getscheduler(0)
    with _client_real_time(7):
        assert os.sched_getscheduler(0) == os.SCHED_FIFO
        assert os.sched_getparam(0).sched_priority == 7
    assert os.sched_getscheduler(0) == before


def test_a_full_server_frees_the_slots_of_clients_that_hung_up() -> None:
    """At the client cap, connections whose client has closed (end of stream waiting, their
    reader thread not yet run: a loaded host) are closed and forgotten before a new client is
    refused; open ones, with or without data waiting, are kept."""
    server = RTDEServer(StateBoard(cycle_hz=500.0))
    pairs = [_tcp_pair() for _ in range(6)]
    conns = [_Connection(server, ours, f"c{i}") for i, (ours, _) in enumerate(pairs)]
    server._conns.extend(conns)  # the readers are not started: nobody reads the end of stream
    for _, theirs in pairs[:3]:
        theirs.close()
    pairs[3][1].sendall(struct.pack(">HBH", 5, ord("V"), 2))  # open, a request waiting
    try:
        assert server._reap_hung_up() == 3
        assert server.connection_count() == 3
        assert all(c.closed.is_set() for c in conns[:3])
        assert not any(c.closed.is_set() for c in conns[3:])
        assert pairs[3][0].recv(5, socket.MSG_PEEK) == struct.pack(">HBH", 5, ord("V"), 2)
        assert server._reap_hung_up() == 0
    finally:
        for c in conns:
            c.close()
        for _, theirs in pairs:
            theirs.close()
