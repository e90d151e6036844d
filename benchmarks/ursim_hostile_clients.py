"""The simulated controller's 500 Hz loop under hostile local clients, a URRobot syncing.

Phases, each measured from ``sim reset_stats`` to ``sim status`` with the robot streaming a hold
target and syncing every period: ``baseline`` (nothing else), ``flood`` (30 MB without a newline
on the dashboard port), ``idle`` (270 idle sockets on each of the dashboard, script and RTDE
ports, opened as fast as possible, then closed) and ``malformed`` (1 000 malformed RTDE
packages). Reports the loop's max lateness [ms] and overruns (cycles started more than one
period late), and whether the robot stayed fault-free. Prints; asserts nothing. The issue's goal
is a max lateness under 5 ms in every phase; a loaded machine shows in ``baseline``.

    python benchmarks/ursim_hostile_clients.py [--kinematic] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import struct
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

from tendtree.sim.ursim.process import UrsimProcess  # noqa: E402
from tendtree.skills.robot import Fault  # noqa: E402
from tendtree.skills.ur.config import CameraConfig as URCameraConfig  # noqa: E402
from tendtree.skills.ur.config import ConnectionConfig, URConfig  # noqa: E402
from tendtree.skills.ur.robot import URRobot  # noqa: E402


def _flood() -> None:
    with socket.create_connection(("127.0.0.1", 29999), timeout=5.0) as s:
        s.recv(4096)
        try:
            for _ in range(30):
                s.sendall(b"x" * (1 << 20))
        except OSError:
            pass  # cut by the server


def _idle() -> None:
    socks = []
    for port in (29999, 30003, 30004):
        for _ in range(270):
            try:
                socks.append(socket.create_connection(("127.0.0.1", port), timeout=5.0))
            except OSError:
                pass
    time.sleep(0.5)
    for s in socks:
        s.close()
    time.sleep(0.5)


def _malformed() -> None:
    with socket.create_connection(("127.0.0.1", 30004), timeout=5.0) as s:
        bad = struct.pack(">HB", 4, ord("O")) + b"\x01"
        for _ in range(1000):
            s.sendall(bad)
            s.recv(4096)


def _phase(sim: UrsimProcess, robot: URRobot, name: str, load: Callable[[], None] | None):
    q = robot.joint_positions()
    sim.dashboard("sim reset_stats")
    t = threading.Thread(target=load) if load else None
    if t:
        t.start()
    n = 0
    while (t is not None and t.is_alive()) or n < 2500:
        robot.servo_joints(q)
        robot.sync()
        n += 1
        if robot.fault() is not Fault.NONE:
            break
    status = sim.dashboard("sim status")
    late = float(status.split("max_late_ms=")[1].split()[0])
    overruns = int(status.split("overruns=")[1].split()[0])
    return {
        "phase": name,
        "periods": n,
        "max_late_ms": late,
        "overruns": overruns,
        "robot_fault": robot.fault_reason(),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--kinematic", action="store_true", help="the contact-free arm, no MuJoCo")
    p.add_argument("--json", type=Path, help="write the rows here")
    a = p.parse_args(argv)
    args = ["--camera-port", "0"] + (["--kinematic"] if a.kinematic else [])
    cfg = URConfig(
        connection=ConnectionConfig(host="127.0.0.1"),
        camera=URCameraConfig(source="0", calibration="x", enabled=False),
    )
    rows: list[dict[str, Any]] = []
    with UrsimProcess(args) as sim, URRobot(cfg) as robot:
        for _ in range(250):
            robot.sync()
        for name, load in (
            ("baseline", None),
            ("flood", _flood),
            ("idle", _idle),
            ("malformed", _malformed),
        ):
            rows.append(_phase(sim, robot, name, load))
            if rows[-1]["robot_fault"]:
                break
    print(f"load average {os.getloadavg()[0]:.2f}")
    print(f"{'phase':<10s} {'periods':>8s} {'max late ms':>12s} {'overruns':>9s}  robot")
    for r in rows:
        print(
            f"{r['phase']:<10s} {r['periods']:8d} {r['max_late_ms']:12.2f} {r['overruns']:9d}  "
            f"{r['robot_fault'] or 'ok'}"
        )
    if a.json:
        a.json.write_text(json.dumps({"rows": rows, "loadavg": os.getloadavg()}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
