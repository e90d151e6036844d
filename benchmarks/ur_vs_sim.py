"""SimRobot vs URRobot over the simulated controller: the same teaching and tending episodes.

Teaching: DFP error (ground truth), teach time (robot clock), max holder force, wall time.
Tending (the skill taught with SimRobot, so both backends tend the same skill): success/N per
insertion leaf, max holder force, wall time. URRobot runs through the unmodified ur_rtde client
against ``python -m tendtree.sim.ursim`` in real time (500 Hz wall clock), so it takes at least
as long in wall time as the episodes last. Reports numbers; asserts nothing.

    python benchmarks/ur_vs_sim.py --trials 2 --insertions spiral rrrl --json ur_vs_sim.json
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

from tendtree.experiments.teach_sim import teach_in_sim  # noqa: E402
from tendtree.experiments.tend_sim import tend_in_sim  # noqa: E402
from tendtree.experiments.ur_e2e import teach_via_ursim, tend_via_ursim  # noqa: E402
from tendtree.sim.config import CameraConfig, CellConfig  # noqa: E402

TEACH_KEYS = (
    "success",
    "dfp_error_mm",
    "dfp_error_deg",
    "teach_time_s",
    "run_time_s",
    "ibvs_max_error_px",
    "max_holder_force_n",
    "wall_time_s",
    "cell_time_s",
    "client_overruns",
    "controller_overruns",
    "reason",
)


def _teach(backend: str, cfg: CellConfig) -> dict[str, Any]:
    w0 = time.monotonic()
    res = teach_in_sim(cfg, namespace="/b_sim") if backend == "sim" else teach_via_ursim(cfg)
    m = dict(res.metrics)
    m.setdefault("wall_time_s", time.monotonic() - w0)
    return {"backend": backend, "result": res, **{k: m.get(k) for k in TEACH_KEYS}}


def _tend(backend: str, skill: Any, cfg: CellConfig, insertion: str) -> dict[str, Any]:
    w0 = time.monotonic()
    if backend == "sim":
        t = tend_in_sim(skill, cfg, insertion, namespace="/b_tend")
    else:
        t = tend_via_ursim(skill, cfg, insertion)
    return {
        "backend": backend,
        "insertion": insertion,
        "success": t.success,
        "max_holder_force_n": t.max_holder_force_n,
        "episode_time_s": t.episode_time_s,
        "wall_time_s": time.monotonic() - w0,
        "reason": t.reason,
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--trials", type=int, default=1, help="tending episodes per leaf and backend")
    p.add_argument("--insertions", nargs="+", default=["spiral", "rrrl"])
    p.add_argument("--width", type=int, default=320, help="camera width [px] (height 3/4)")
    p.add_argument("--json", type=Path, help="write the numbers here")
    a = p.parse_args(argv)
    cfg = CellConfig(camera=CameraConfig(width=a.width, height=a.width * 3 // 4))
    teach = [_teach(b, cfg) for b in ("sim", "ur")]
    skill = teach[0]["result"].skill
    print("teaching       " + "  ".join(f"{k:>12.12s}" for k in TEACH_KEYS[:-1]))
    for row in teach:
        vals = [row[k] for k in TEACH_KEYS[:-1]]
        print(
            f"{row['backend']:<14s} "
            + "  ".join(f"{v:12.3f}" if isinstance(v, float) else f"{v!s:>12.12s}" for v in vals)
        )
        if not row["success"]:
            print(f"    reason: {row['reason']}")
    tend: list[dict[str, Any]] = []
    if skill is None:
        print("SimRobot teaching failed: no tending")
    else:
        for ins in a.insertions:
            for b in ("sim", "ur"):
                runs = [_tend(b, skill, cfg.replace(seed=i), ins) for i in range(a.trials)]
                tend += runs
                ok = sum(r["success"] for r in runs)
                print(
                    f"tending {ins:<7s} {b:<4s} success {ok}/{len(runs)}  max force "
                    f"{max(r['max_holder_force_n'] for r in runs):6.2f} N  episode "
                    f"{max(r['episode_time_s'] for r in runs):6.1f} s  wall "
                    f"{sum(r['wall_time_s'] for r in runs) / len(runs):6.1f} s"
                )
                for r in runs:
                    if r["reason"]:
                        print(f"    reason: {r['reason']}")
    if a.json:
        for row in teach:
            row.pop("result")
        a.json.write_text(json.dumps({"teaching": teach, "tending": tend}, indent=2, default=str))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
