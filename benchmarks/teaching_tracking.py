"""Teaching at a person's speeds: success, DFP error, contact force and teaching time per
demonstrator speed, and the wall-time cost of the camera rate.

Reports, never asserts. Each row teaches ``--seeds`` seeded cells (320×240 camera by default)
whose demonstrator carries the part at the given peak speed; the simulated person is told to
ignore "slow down" (``slow_down_factor = 1``), so the speed is the one in the row. The bounds
column checks the issue's acceptance (DFP ≤ 0.5 mm / 0.3°, contact < 1 N, collision-free,
within limits)::

    nice -n 10 python benchmarks/teaching_tracking.py --speeds 0.10 0.20 0.30 0.40 --seeds 5 \\
        --extra 0.25:10 --json tracking.json
    python benchmarks/teaching_tracking.py --speeds 0.25 --seeds 1 --camera-rates 30 60
    python benchmarks/teaching_tracking.py --speeds 0.25 --seeds 1 --law proportional --lag
    nice -n 10 python benchmarks/teaching_tracking.py --speeds 0.25 --seeds 3 --lag \\
        --camera-latency 3 --latency-s 0 0.1 --workers 2
    nice -n 10 python benchmarks/teaching_tracking.py --speeds --occlusions 1.5 10 \\
        --occlusion-speed 0.25 --seeds 5 --workers 2

``--occlusions D ...`` adds rows whose hand hides the marker for D s from ``--occlusion-start``
(3 s into the demonstration; the person stops when told the part is lost): a row passes when a
short one (at most the follower's 3 s wait) is taught within the bounds after "I lost the part"
and "resumed", and a long one fails with "features lost" and a contact force ≤ 5 N.
``--camera-latency N`` delays the simulated camera by N frames (it gives the frame rendered N
frame periods earlier); ``--latency-s`` lists the latencies the follower compensates, one set of
rows each (0: off). Every run is printed as it ends (seed, speed, tracking error p95/max, DFP
error, pass); the summary gives the pass rate with its Wilson interval and the mean tracking
error and DFP error with their Student-t intervals (95 %).

``--lag`` also measures the camera's lag behind the part (ground truth): at every control
period while IBVS follows, the distance between the camera and where it would be if it kept
the pose relative to the part it had when following started (RF1) [mm].
"""

from __future__ import annotations

import argparse
import json
import os
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from typing import Any

#: The issue's acceptance bounds (a failed long occlusion: contact at most OCCLUDED_N).
DFP_MM, DFP_DEG, CONTACT_N, OCCLUDED_N = 0.5, 0.3, 1.0, 5.0


def run_one(
    speed: float,
    seed: int,
    law: str,
    rate_hz: float,
    width: int,
    lag: bool = False,
    occlusion: tuple[float, float] | None = None,
    latency_frames: int = 0,
    latency_s: float = 0.0,
) -> dict[str, Any]:
    """One teaching run and its figures; ``occlusion``: (start, duration) of a hand over the
    view [s after the demonstration starts]; ``latency_frames``: the camera's delay [frames];
    ``latency_s``: the latency the follower compensates [s]."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    from tendtree.behaviours.ibvs_follow import IbvsFollowConfig
    from tendtree.experiments.teach_sim import teach
    from tendtree.experiments.tracking_lag import TrackingLag
    from tendtree.sim.config import CameraConfig, CellConfig, DemonstratorConfig
    from tendtree.skills import operator as op
    from tendtree.trees.teaching import TeachingConfig

    demo = DemonstratorConfig(speed_m_s=speed, slow_down_factor=1.0)
    if occlusion is not None:
        demo = demo.replace(occlusion_start_s=occlusion[0], occlusion_s=occlusion[1])
    cell = CellConfig(
        camera=CameraConfig(
            width=width, height=width * 3 // 4, rate_hz=rate_hz, latency_frames=latency_frames
        ),
        demonstrator=demo,
    )
    config = TeachingConfig(
        follow=IbvsFollowConfig(law=law, camera_rate_hz=rate_hz, latency_s=latency_s)
    )
    probe = TrackingLag()
    t0 = time.perf_counter()
    res = teach("ibvs", cell, seed, config=config, post_tick=[probe] if lag else [])
    m = res.metrics
    said = [msg for _, msg in m.get("feedback", [])]
    ok = bool(
        res.success
        and m["dfp_error_mm"] <= DFP_MM
        and m["dfp_error_deg"] <= DFP_DEG
        and m["max_contact_force_n"] < CONTACT_N
        and m["collision_free"]
        and m["within_limits"]
    )
    if occlusion is not None and occlusion[1] <= config.follow.lost_grace_s:
        ok = ok and said[:2] == [op.LOST_PART, op.RESUMED]
    elif occlusion is not None:  # longer than the follower waits: must fail, touching little
        ok = bool(
            not res.success
            and "features lost" in (m["reason"] or "")
            and m["max_contact_force_n"] <= OCCLUDED_N
        )
    keys = (
        "success",
        "reason",
        "teach_time_s",
        "dfp_error_mm",
        "dfp_error_deg",
        "max_contact_force_n",
        "max_robot_contact_force_n",
        "collision_free",
        "within_limits",
        "ibvs_max_error_px",
        "ibvs_p95_error_px",
        "ibvs_final_error_px",
    )
    row = {k: m.get(k) for k in keys}
    if lag and probe.lags:
        row["max_lag_mm"] = 1e3 * max(probe.lags)
        row["mean_lag_mm"] = 1e3 * sum(probe.lags) / len(probe.lags)
        row["p95_lag_mm"] = probe.percentile_mm(95.0)
    return row | {
        "speed_m_s": speed,
        "seed": seed,
        "law": law,
        "camera_rate_hz": rate_hz,
        "occlusion_s": None if occlusion is None else occlusion[1],
        "camera_latency_frames": latency_frames,
        "latency_s": latency_s,
        "feedback": said,
        "within_bounds": ok,
        "wall_s": time.perf_counter() - t0,
    }


def _run_job(job: tuple[Any, ...]) -> dict[str, Any]:
    return run_one(*job)


def row_line(r: dict[str, Any]) -> str:
    """One run, one line: seed, speed, tracking error p95/max, DFP error, pass."""

    def f(key: str, fmt: str) -> str:
        v = r.get(key)
        return "-" if v is None else format(v, fmt)

    occ = "" if r["occlusion_s"] is None else f" occluded {r['occlusion_s']:g} s"
    if r["camera_latency_frames"] or r["latency_s"]:
        occ += f" camera {r['camera_latency_frames']} frames late, compensating "
        occ += f"{r['latency_s']:g} s"
    if "max_lag_mm" in r:
        occ += f" (lag p95 {r['p95_lag_mm']:.1f} / max {r['max_lag_mm']:.1f} mm)"
    return (
        f"  seed {r['seed']} {r['speed_m_s']:.2f} m/s{occ}: tracking p95 "
        f"{f('ibvs_p95_error_px', '.2f')} / max {f('ibvs_max_error_px', '.2f')} px, DFP "
        f"{f('dfp_error_mm', '.3f')} mm / {f('dfp_error_deg', '.3f')} deg, contact "
        f"{f('max_contact_force_n', '.2f')} N, teaching {f('teach_time_s', '.1f')} s, "
        f"{'PASS' if r['within_bounds'] else 'FAIL'}"
        + ("" if r["success"] else f" ({r['reason']})")
    )


def summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    from tendtree.experiments.stats import mean_interval, wilson_interval

    def worst(key: str) -> float:
        vals = [r[key] for r in rows if r.get(key) is not None]
        return max(vals) if vals else float("nan")

    def mean_ci(key: str) -> tuple[float, float, float] | None:
        vals = [r[key] for r in rows if r.get(key) is not None]
        return mean_interval(vals) if vals else None

    times = [r["teach_time_s"] for r in rows if r["success"]]
    passed = sum(bool(r["within_bounds"]) for r in rows)
    return {
        "n": len(rows),
        "taught": sum(bool(r["success"]) for r in rows),
        "within_bounds": passed,
        "pass_rate_wilson95": wilson_interval(passed, len(rows)),
        "max_dfp_error_mm": worst("dfp_error_mm"),
        "max_dfp_error_deg": worst("dfp_error_deg"),
        "mean_dfp_error_mm_ci95": mean_ci("dfp_error_mm"),
        "mean_dfp_error_deg_ci95": mean_ci("dfp_error_deg"),
        "max_contact_force_n": worst("max_contact_force_n"),
        "max_ibvs_error_px": worst("ibvs_max_error_px"),
        "mean_ibvs_p95_error_px_ci95": mean_ci("ibvs_p95_error_px"),
        "teach_time_s": (min(times), sum(times) / len(times), max(times)) if times else None,
        "max_lag_mm": worst("max_lag_mm"),
        "wall_s_per_run": sum(r["wall_s"] for r in rows) / len(rows),
        "reasons": sorted({r["reason"] for r in rows if r["reason"]}),
    }


def summary_line(label: str, s: dict[str, Any], lag: bool) -> str:
    def ci(key: str, fmt: str) -> str:
        c = s[key]
        return "-" if c is None else f"{c[0]:{fmt}} [{c[1]:{fmt}}, {c[2]:{fmt}}]"

    lo, hi = s["pass_rate_wilson95"]
    tt = s["teach_time_s"]
    return (
        f"{label}: pass {s['within_bounds']}/{s['n']} (95 % [{lo:.2f}, {hi:.2f}]), taught "
        f"{s['taught']}/{s['n']}; tracking p95 mean {ci('mean_ibvs_p95_error_px_ci95', '.2f')} "
        f"px, max {s['max_ibvs_error_px']:.1f} px; DFP mean "
        f"{ci('mean_dfp_error_mm_ci95', '.3f')} mm, {ci('mean_dfp_error_deg_ci95', '.3f')} deg, "
        f"max {s['max_dfp_error_mm']:.3f} mm / {s['max_dfp_error_deg']:.3f} deg; contact <= "
        f"{s['max_contact_force_n']:.2f} N; teaching "
        + (f"{tt[0]:.1f}-{tt[2]:.1f} s (mean {tt[1]:.1f})" if tt else "-")
        + (f", lag <= {s['max_lag_mm']:.1f} mm" if lag else "")
        + f", wall {s['wall_s_per_run']:.1f} s/run"
        + (f"; failures: {s['reasons']}" if s["reasons"] else "")
    )


def main() -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--speeds", type=float, nargs="*", default=[0.10, 0.20, 0.30, 0.40])
    p.add_argument("--seeds", type=int, default=5, help="seeds per speed (0, 1, ...)")
    p.add_argument(
        "--seed-list", type=int, nargs="+", help="these seeds instead (every row, no --extra)"
    )
    p.add_argument(
        "--extra", nargs="*", default=[], metavar="SPEED:SEEDS", help="rows with more seeds"
    )
    p.add_argument(
        "--occlusions", type=float, nargs="*", default=[], metavar="D", help="occlusion rows [s]"
    )
    p.add_argument("--occlusion-speed", type=float, default=0.25, help="their speed [m/s]")
    p.add_argument("--occlusion-start", type=float, default=3.0, help="their start [s]")
    p.add_argument("--law", choices=("feedforward", "proportional"), default="feedforward")
    p.add_argument("--camera-rates", type=float, nargs="+", default=[30.0])
    p.add_argument("--width", type=int, default=320, help="camera width [px] (4:3)")
    p.add_argument("--lag", action="store_true", help="measure the camera's lag (ground truth)")
    p.add_argument(
        "--camera-latency", type=int, default=0, metavar="N", help="camera delay [frames]"
    )
    p.add_argument(
        "--latency-s",
        type=float,
        nargs="+",
        default=[0.0],
        help="latencies the follower compensates [s], one set of rows each",
    )
    p.add_argument("--workers", type=int, default=1, choices=(1, 2), help="processes")
    p.add_argument("--json", help="write the rows and the summary here")
    a = p.parse_args()
    plan: list[tuple[float, int, tuple[float, float] | None]] = [
        (s, a.seeds, None) for s in a.speeds
    ]
    plan += [(float(x.split(":")[0]), int(x.split(":")[1]), None) for x in a.extra]
    plan += [(a.occlusion_speed, a.seeds, (a.occlusion_start, d)) for d in a.occlusions]
    groups = []
    for lat in a.latency_s:
        for rate in a.camera_rates:
            for speed, n, occ in plan:
                seeds = list(a.seed_list) if a.seed_list else list(range(n))
                jobs = [
                    (speed, seed, a.law, rate, a.width, a.lag, occ, a.camera_latency, lat)
                    for seed in seeds
                ]
                groups.append((speed, rate, occ, jobs))
    all_jobs = [j for g in groups for j in g[3]]
    if a.workers > 1:
        with ProcessPoolExecutor(a.workers, mp_context=get_context("spawn")) as pool:
            rows = []
            for r in pool.map(_run_job, all_jobs):
                print(row_line(r), flush=True)
                rows.append(r)
    else:
        rows = []
        for j in all_jobs:
            rows.append(_run_job(j))
            print(row_line(rows[-1]), flush=True)
    table = []
    i = 0
    for speed, rate, occ, jobs in groups:
        group_rows, i = rows[i : i + len(jobs)], i + len(jobs)
        s = summary(group_rows)
        table.append(
            {
                "speed_m_s": speed,
                "camera_rate_hz": rate,
                "occlusion": occ,
                "latency_s": jobs[0][-1],
                "rows": group_rows,
            }
            | s
        )
        occ_label = "" if occ is None else f", occluded {occ[1]:g} s from {occ[0]:g} s"
        if a.camera_latency or jobs[0][-1]:
            occ_label += f", camera {a.camera_latency} frames late, compensating {jobs[0][-1]:g} s"
        print(summary_line(f"{speed:.2f} m/s {rate:.0f} Hz {a.law}{occ_label}", s, a.lag))
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"law": a.law, "width": a.width, "table": table}, f, indent=1)


if __name__ == "__main__":
    main()
