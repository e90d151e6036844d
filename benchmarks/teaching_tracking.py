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

``--lag`` also measures the camera's lag behind the part (ground truth): at every control
period while IBVS follows, the distance between the camera and where it would be if it kept
the pose relative to the part it had when following started (RF1) [mm].
"""

from __future__ import annotations

import argparse
import json
import os
import time
from typing import Any

#: The issue's acceptance bounds.
DFP_MM, DFP_DEG, CONTACT_N = 0.5, 0.3, 1.0


class LagProbe:
    """Post-tick hook: the camera's distance from its place relative to the part [m]."""

    def __init__(self) -> None:
        self.part_T_cam: Any = None
        self.lags: list[float] = []

    def __call__(self, tree: Any, robot: Any) -> None:
        import numpy as np
        from py_trees.common import Status

        from tendtree.behaviours.ibvs_follow import IbvsFollow
        from tendtree.skills.transforms import inv_T

        leaf = next(n for n in tree.root.iterate() if isinstance(n, IbvsFollow))
        if leaf.status is not Status.RUNNING:
            return
        cam = robot.tcp_pose() @ robot.tcp_T_cam()
        part = robot.cell.part_pose()
        if self.part_T_cam is None:
            self.part_T_cam = inv_T(part) @ cam
        want = part @ self.part_T_cam
        self.lags.append(float(np.linalg.norm(want[:3, 3] - cam[:3, 3])))


def run_one(
    speed: float, seed: int, law: str, rate_hz: float, width: int, lag: bool = False
) -> dict[str, Any]:
    from tendtree.behaviours.ibvs_follow import IbvsFollowConfig
    from tendtree.experiments.teach_sim import teach
    from tendtree.sim.config import CameraConfig, CellConfig, DemonstratorConfig
    from tendtree.trees.teaching import TeachingConfig

    cell = CellConfig(
        camera=CameraConfig(width=width, height=width * 3 // 4, rate_hz=rate_hz),
        demonstrator=DemonstratorConfig(speed_m_s=speed, slow_down_factor=1.0),
    )
    config = TeachingConfig(follow=IbvsFollowConfig(law=law, camera_rate_hz=rate_hz))
    probe = LagProbe()
    t0 = time.perf_counter()
    res = teach("ibvs", cell, seed, config=config, post_tick=[probe] if lag else [])
    m = res.metrics
    ok = bool(
        res.success
        and m["dfp_error_mm"] <= DFP_MM
        and m["dfp_error_deg"] <= DFP_DEG
        and m["max_contact_force_n"] < CONTACT_N
        and m["collision_free"]
        and m["within_limits"]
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
        "ibvs_final_error_px",
    )
    row = {k: m.get(k) for k in keys}
    if lag and probe.lags:
        row["max_lag_mm"] = 1e3 * max(probe.lags)
        row["mean_lag_mm"] = 1e3 * sum(probe.lags) / len(probe.lags)
    return row | {
        "speed_m_s": speed,
        "seed": seed,
        "law": law,
        "camera_rate_hz": rate_hz,
        "within_bounds": ok,
        "wall_s": time.perf_counter() - t0,
    }


def summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    def worst(key: str) -> float:
        vals = [r[key] for r in rows if r.get(key) is not None]
        return max(vals) if vals else float("nan")

    times = [r["teach_time_s"] for r in rows if r["success"]]
    return {
        "n": len(rows),
        "taught": sum(bool(r["success"]) for r in rows),
        "within_bounds": sum(bool(r["within_bounds"]) for r in rows),
        "max_dfp_error_mm": worst("dfp_error_mm"),
        "max_dfp_error_deg": worst("dfp_error_deg"),
        "max_contact_force_n": worst("max_contact_force_n"),
        "max_ibvs_error_px": worst("ibvs_max_error_px"),
        "teach_time_s": (min(times), sum(times) / len(times), max(times)) if times else None,
        "max_lag_mm": worst("max_lag_mm"),
        "wall_s_per_run": sum(r["wall_s"] for r in rows) / len(rows),
        "reasons": sorted({r["reason"] for r in rows if r["reason"]}),
    }


def main() -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--speeds", type=float, nargs="+", default=[0.10, 0.20, 0.30, 0.40])
    p.add_argument("--seeds", type=int, default=5, help="seeds per speed (0, 1, ...)")
    p.add_argument(
        "--seed-list", type=int, nargs="+", help="these seeds instead (every row, no --extra)"
    )
    p.add_argument(
        "--extra", nargs="*", default=[], metavar="SPEED:SEEDS", help="rows with more seeds"
    )
    p.add_argument("--law", choices=("feedforward", "proportional"), default="feedforward")
    p.add_argument("--camera-rates", type=float, nargs="+", default=[30.0])
    p.add_argument("--width", type=int, default=320, help="camera width [px] (4:3)")
    p.add_argument("--lag", action="store_true", help="measure the camera's lag (ground truth)")
    p.add_argument("--json", help="write the rows and the summary here")
    a = p.parse_args()
    plan = [(s, a.seeds) for s in a.speeds] + [
        (float(x.split(":")[0]), int(x.split(":")[1])) for x in a.extra
    ]
    table = []
    for rate in a.camera_rates:
        for speed, n in plan:
            seeds = a.seed_list if a.seed_list else range(n)
            rows = [run_one(speed, seed, a.law, rate, a.width, a.lag) for seed in seeds]
            s = summary(rows)
            table.append({"speed_m_s": speed, "camera_rate_hz": rate, "rows": rows} | s)
            tt = s["teach_time_s"]
            print(
                f"{speed:.2f} m/s {rate:.0f} Hz {a.law}: taught {s['taught']}/{s['n']}, "
                f"within bounds {s['within_bounds']}/{s['n']}, DFP <= "
                f"{s['max_dfp_error_mm']:.3f} mm / {s['max_dfp_error_deg']:.3f} deg, contact "
                f"<= {s['max_contact_force_n']:.2f} N, IBVS error <= "
                f"{s['max_ibvs_error_px']:.1f} px, teaching "
                + (f"{tt[0]:.1f}-{tt[2]:.1f} s (mean {tt[1]:.1f})" if tt else "-")
                + (f", lag <= {s['max_lag_mm']:.1f} mm" if a.lag else "")
                + f", wall {s['wall_s_per_run']:.1f} s/run"
                + (f"; failures: {s['reasons']}" if s["reasons"] else ""),
                flush=True,
            )
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"law": a.law, "width": a.width, "table": table}, f, indent=1)


if __name__ == "__main__":
    main()
