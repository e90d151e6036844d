"""Fit the suction cup's lateral compliance from seeded insertions in the simulated cell, and
report how far the part's grasp estimate is from the true re-grasp after each insertion.

Usage::

    python benchmarks/cup_compliance.py [--trials 40] [--seed 0] [--yaws 0,30,-30,60]
        [--lateral M_PER_N] [--json F]

Trial ``i`` runs the oracle skill with RRRL in the default cell, its holder turned by the
``i``-th yaw of ``--yaws`` (cycled) and displaced 2-4 mm (:mod:`tendtree.experiments.
cup_compliance` describes what is measured). Prints the fitted ``c_lat`` with its rms
residual, and the grasp estimate's error (median, max) with the compliance the leaves used
(``--lateral``; default: ``CupCompliance``'s). This script prints, it never asserts.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from tendtree.experiments.cup_compliance import cup_sample, yawed_cell  # noqa: E402
from tendtree.skills.jsonio import write_json  # noqa: E402
from tendtree.skills.part_estimate import CupCompliance, fit_lateral_compliance  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--trials", type=int, default=40)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--yaws", default="0,30,-30,60", help="holder yaws to cycle through [deg]")
    ap.add_argument("--lateral", type=float, default=CupCompliance().lateral_m_per_n)
    ap.add_argument("--json", default="")
    a = ap.parse_args()
    yaws = [float(y) for y in a.yaws.split(",")]
    cup = CupCompliance(lateral_m_per_n=a.lateral)
    t0 = time.perf_counter()
    samples = []
    for i in range(a.trials):
        s = cup_sample(yawed_cell(a.seed + i, yaws[i % len(yaws)]), cup)
        samples.append(s)
        print(
            f"seed {a.seed + i:3d} yaw {s.yaw_deg:5.1f}  success {s.success!s:5}  lateral force "
            f"{np.linalg.norm(s.wrench_tcp[:2]):5.2f} N  estimate error "
            f"{s.estimate_error_m * 1e3:5.2f} mm",
            flush=True,
        )
    wall = time.perf_counter() - t0
    good = [s for s in samples if np.isfinite(s.displacement_tcp).all()]
    c, rms = fit_lateral_compliance(
        np.array([s.wrench_tcp for s in good]), np.array([s.displacement_tcp for s in good])
    )
    err = np.array([s.estimate_error_m for s in good])
    out = {
        "trials": a.trials,
        "successes": int(sum(s.success for s in samples)),
        "samples": len(good),
        "fitted_lateral_m_per_n": c,
        "fit_rms_m": rms,
        "lateral_used_m_per_n": a.lateral,
        "median_estimate_error_m": float(np.median(err)),
        "max_estimate_error_m": float(np.max(err)),
        "wall_s": wall,
    }
    print(
        f"fitted c_lat {c:.3e} m/N (rms {rms * 1e3:.2f} mm over {len(good)} insertions); with "
        f"{a.lateral:.3e} m/N the estimate was off by {np.median(err) * 1e3:.2f} mm (median), "
        f"{np.max(err) * 1e3:.2f} mm (max); {out['successes']}/{a.trials} episodes succeeded; "
        f"{wall:.0f} s"
    )
    if a.json:
        write_json(a.json, out)


if __name__ == "__main__":
    main()
