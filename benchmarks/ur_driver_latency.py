"""What the ur_rtde driver process costs: the same 500 Hz servo loop in-process and through it.

Against the simulated controller (``--kinematic``: the contact-free arm, so the controller's own
load stays small), one run measures side by side:

- ``inproc``: ur_rtde used directly in this process (what URRobot did before the driver
  process): per period ``servoJ`` + the 12 state getters the backend reads, then
  ``waitPeriod``;
- ``driver``: :class:`URRobot` (``servo_joints`` + ``sync``, i.e. one real-time request and one
  state exchange per period through :mod:`tendtree.skills.ur.driver`).

For each: the time spent in the calls per period (what the tree loses of its 2 ms), the period
length seen by the loop (median / p99 / max), and the periods longer than 1.5 x 2 ms. Reports
numbers; asserts nothing.

    python benchmarks/ur_driver_latency.py --seconds 10 --json ur_driver_latency.json
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

from tendtree.sim.ursim.process import UrsimProcess  # noqa: E402
from tendtree.skills.ur.config import CameraConfig as URCameraConfig  # noqa: E402
from tendtree.skills.ur.config import ConnectionConfig, URConfig  # noqa: E402
from tendtree.skills.ur.robot import RECEIVE_VARIABLES, URRobot  # noqa: E402

DT = 0.002


def _pct(x_s: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(x_s) * 1e6, q))


def _stats(
    name: str, servo_s: list[float], state_s: list[float], periods_s: list[float]
) -> dict[str, Any]:
    p = np.asarray(periods_s) * 1e3
    return {
        "path": name,
        "periods": len(p),
        "servo_median_us": _pct(servo_s, 50),
        "servo_p99_us": _pct(servo_s, 99),
        "state_median_us": _pct(state_s, 50),
        "state_p99_us": _pct(state_s, 99),
        "period_median_ms": float(np.median(p)),
        "period_p99_ms": float(np.percentile(p, 99)),
        "period_max_ms": float(p.max()),
        "overruns": int(np.sum(p > 1.5 * DT * 1e3)),
    }


def _read_state(r: Any) -> tuple[Any, ...]:
    """The 12 getters URRobot reads every period (the driver's ``state``)."""
    return (
        r.getTimestamp(),
        r.isConnected(),
        r.isEmergencyStopped(),
        r.isProtectiveStopped(),
        r.getSafetyMode(),
        r.getRuntimeState(),
        r.getActualDigitalOutputBits(),
        r.getActualDigitalInputBits(),
        r.getActualQ(),
        r.getActualQd(),
        r.getActualTCPPose(),
        r.getActualTCPForce(),
    )


def _inproc(n: int) -> dict[str, Any]:
    import rtde_control
    import rtde_receive

    r = rtde_receive.RTDEReceiveInterface("127.0.0.1", 500.0, RECEIVE_VARIABLES)
    c = rtde_control.RTDEControlInterface("127.0.0.1", 500.0)
    q = list(r.getActualQ())
    servo, state, periods = [], [], []
    last = time.perf_counter()
    try:
        for i in range(n):
            t_start = c.initPeriod()
            target = list(q)
            target[5] += 0.05 * np.sin(2 * np.pi * i * DT)
            t0 = time.perf_counter()
            c.servoJ(target, 0.0, 0.0, DT, 0.1, 300)
            t1 = time.perf_counter()
            _read_state(r)
            t2 = time.perf_counter()
            servo.append(t1 - t0)
            state.append(t2 - t1)
            c.waitPeriod(t_start)
            now = time.perf_counter()
            periods.append(now - last)
            last = now
        c.servoStop(10.0)
    finally:
        c.stopScript()
        c.disconnect()
        r.disconnect()
    return _stats("inproc", servo, state, periods[1:])


def _driver(n: int) -> dict[str, Any]:
    cfg = URConfig(
        connection=ConnectionConfig(host="127.0.0.1"),
        camera=URCameraConfig(source="0", calibration="x", enabled=False),
    )
    servo, state, periods = [], [], []
    with URRobot(cfg) as robot:
        q = robot.joint_positions()
        last = time.perf_counter()
        for i in range(n):
            target = q.copy()
            target[5] += 0.05 * np.sin(2 * np.pi * i * DT)
            t0 = time.perf_counter()
            robot.servo_joints(target)
            servo.append(time.perf_counter() - t0)
            robot.sync()
            now = time.perf_counter()
            periods.append(now - last)
            last = now
        robot.stop()
        for _ in range(1000):  # the state round trip alone (sync = this + the period's wait)
            t1 = time.perf_counter()
            robot._exchange("state")
            state.append(time.perf_counter() - t1)
        assert robot.fault().value == "none", robot.fault_reason()
    return _stats("driver", servo, state, periods[1:])


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--seconds", type=float, default=10.0, help="loop length per path [s]")
    p.add_argument("--json", type=Path, help="write the rows here")
    a = p.parse_args(argv)
    n = int(a.seconds / DT)
    rows = []
    with UrsimProcess(["--kinematic", "--camera-port", "0"]):
        for fn in (_inproc, _driver):
            rows.append(fn(n))
            time.sleep(0.5)
    keys = [k for k in rows[0] if k != "path"]
    print(f"{'':>24s} " + " ".join(f"{r['path']:>10s}" for r in rows))
    for k in keys:
        print(f"{k:>24s} " + " ".join(f"{r.get(k, float('nan')):10.1f}" for r in rows))
    if a.json:
        a.json.write_text(json.dumps({"rows": rows}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
