"""Seeded trials of the extraction and placing subtrees, judged by ground truth: success rate
and forces (:mod:`tendtree.experiments.extract_place` describes the trials).

Usage::

    python benchmarks/extract_place.py [--trials 50] [--seed 0] [--jam 5] [--json F]

Prints one row per kind (``extract``, ``jam``, ``place``): successes / trials, the largest and
median wrist force, the largest holder force, the largest TCP motion in the 0.3 s after the run
(a robot left still moves a few micrometres), and the first failures' reasons. ``--jam N`` runs
N trials with the part clamped in the bore, whose success is a failure *as jammed* with the
robot left still. This script prints, it never asserts.
"""

from __future__ import annotations

import argparse
import os
import time
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from tendtree.experiments.extract_place import (  # noqa: E402
    SubtreeTrial,
    extraction_trial,
    placing_trial,
)
from tendtree.skills.jsonio import write_json  # noqa: E402


def row(kind: str, trials: list[SubtreeTrial], ok: list[bool], wall_s: float) -> dict[str, Any]:
    f = np.array([t.max_wrist_force_n for t in trials])
    return {
        "kind": kind,
        "trials": len(trials),
        "successes": int(sum(ok)),
        "max_wrist_force_n": float(np.nanmax(f)),
        "median_wrist_force_n": float(np.nanmedian(f)),
        "max_holder_force_n": float(max(t.max_holder_force_n for t in trials)),
        "max_motion_after_m": float(max(t.still_after_m for t in trials)),
        "max_estimate_error_m": float(np.nanmax([t.estimate_error_m for t in trials])),
        "wall_s": wall_s,
        "failures": [(t.seed, t.reason) for t, good in zip(trials, ok, strict=True) if not good],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--trials", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--jam", type=int, default=5, help="trials with the part clamped")
    ap.add_argument("--json", default="")
    a = ap.parse_args()
    seeds = range(a.seed, a.seed + a.trials)
    rows = []
    for kind, run, n in (
        ("extract", lambda s: extraction_trial(s), a.trials),
        ("jam", lambda s: extraction_trial(s, jam=True), a.jam),
        ("place", lambda s: placing_trial(s), a.trials),
    ):
        if n <= 0:
            continue
        t0 = time.perf_counter()
        trials = [run(s) for s in list(seeds)[:n]]
        wall = time.perf_counter() - t0
        if kind == "jam":
            ok = [
                (not t.tree_success) and "jammed" in t.reason and t.still_after_m < 5e-4
                for t in trials
            ]
        else:
            ok = [t.success for t in trials]
        r = row(kind, trials, ok, wall)
        rows.append(r)
        print(
            f"{kind:8s} {r['successes']}/{r['trials']}  wrist max {r['max_wrist_force_n']:.1f} N "
            f"(median {r['median_wrist_force_n']:.1f}), holder max {r['max_holder_force_n']:.1f} "
            f"N, motion after {r['max_motion_after_m'] * 1e3:.3f} mm, estimate error max "
            f"{r['max_estimate_error_m'] * 1e3:.2f} mm, {wall:.0f} s wall",
            flush=True,
        )
        for seed, reason in r["failures"][:5]:
            print(f"    seed {seed}: {reason}")
    write_json(a.json, {"rows": rows, "seed": a.seed, "loadavg": os.getloadavg()})


if __name__ == "__main__":
    main()
