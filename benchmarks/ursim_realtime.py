"""Does the simulated controller hold its 500 Hz with the camera streaming, and does the client?

One controller session per variant on the MuJoCo cell (320×240 camera, as the UR teaching test),
each with a URRobot streaming a hold target every period and reading + detecting the marker at
30 Hz, as IBVS following does. Variants: the controller's loop and the client (the episode's
thread and the ur_rtde driver) time-shared or at real-time priority (``UrsimOptions.rt_priority``
/ ``client_rt_priority``), the camera on or off. Per variant: the controller's cycles and
overruns (cycles that started more than a period late), its mean cycle cost and largest
lateness, its cell clock against the wall clock, the client's periods (robot clock) against the
wall clock, the client's overruns, and how many controller cycles passed between two client
reads (1 in a perfect world). Also the host's load average. Reports numbers; asserts nothing.

    python benchmarks/ursim_realtime.py --seconds 8 --json ursim_realtime.json
"""

from __future__ import annotations

import argparse
import json
import os
import re
import time
from pathlib import Path
from typing import Any

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

from tendtree.experiments.ursim_session import UrsimOptions, ursim_session  # noqa: E402
from tendtree.sim.config import CameraConfig, CellConfig  # noqa: E402
from tendtree.skills.markers import detect_marker  # noqa: E402


def _run(seconds: float, rt_priority: int, client_rt: int, camera: bool) -> dict[str, Any]:
    cfg = CellConfig(camera=CameraConfig(width=320, height=240))
    marker = cfg.part.marker_id
    opt = UrsimOptions(rt_priority=rt_priority, client_rt_priority=client_rt)
    with ursim_session(cfg, opt, camera=camera) as s:
        r, dash = s.robot, s.operator.dashboard
        q = r.joint_positions()
        dash.request("sim reset_stats")
        r.overruns = 0
        t_cell0 = s.truth()["time"]
        stamps, next_frame, frames, seen = [], 0.0, 0, 0
        w0 = time.perf_counter()
        for _ in range(int(seconds / r.period)):
            if camera and r.time >= next_frame:
                next_frame += 1.0 / 30.0
                frames += 1
                seen += detect_marker(r.camera_image(), marker) is not None
            r.servo_joints(q)
            r.sync()
            stamps.append(r._last_ts)
        wall = time.perf_counter() - w0
        status = dash.request("sim status")
        cell = s.truth()["time"] - t_cell0
    stats = dict(re.findall(r"(\w+)=([-\d.]+)", status))
    steps = np.round(np.diff(stamps) / 0.002).astype(int)
    return {
        "rt_priority": rt_priority,
        "client_rt_priority": client_rt,
        "camera": camera,
        "wall_s": wall,
        "client_robot_time_s": seconds,
        "cell_time_s": cell,
        "controller_cycles": int(stats["cycles"]),
        "controller_overruns": int(stats["overruns"]),
        "controller_mean_cycle_ms": float(stats["mean_cycle_ms"]),
        "controller_max_late_ms": float(stats["max_late_ms"]),
        "client_overruns": r.overruns,
        "reads_without_new_state": float(np.mean(steps == 0)),
        "reads_one_cycle_on": float(np.mean(steps == 1)),
        "reads_3_or_more_cycles_on": float(np.mean(steps >= 3)),
        "frames": frames,
        "marker_seen": seen,
        "load_avg_1min": os.getloadavg()[0],
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--seconds", type=float, default=8.0, help="client robot time per variant [s]")
    p.add_argument(
        "--variants",
        nargs="+",
        default=["0:0", "20:0", "20:15"],
        help="CONTROLLER:CLIENT real-time priorities (0: time-shared)",
    )
    p.add_argument("--no-camera-rows", action="store_true", help="only the camera-on variants")
    p.add_argument("--json", type=Path, help="write the rows here")
    a = p.parse_args(argv)
    rows = []
    cams = (True,) if a.no_camera_rows else (True, False)
    for cam in cams:
        for v in a.variants:
            prio, client = (int(x) for x in v.split(":"))
            rows.append(_run(a.seconds, prio, client, cam))
            print(json.dumps(rows[-1]), flush=True)
    keys = [k for k in rows[0] if k not in ("rt_priority", "client_rt_priority", "camera")]
    head = " ".join(
        f"{'{}:{}{}'.format(r['rt_priority'], r['client_rt_priority'], '/cam' * r['camera']):>10s}"
        for r in rows
    )
    print(f"{'':>28s} {head}")
    for k in keys:
        print(f"{k:>28s} " + " ".join(f"{float(r[k]):10.3f}" for r in rows))
    if a.json:
        a.json.write_text(json.dumps({"rows": rows}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
