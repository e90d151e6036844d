"""Wall time of one bench row (one insertion leaf, one group, N trials) on this machine.

Reports, never asserts. The skill is the cell's ground-truth oracle (a fixture), so the figure
measures tending only::

    python benchmarks/bench_row.py --trials 100 --workers 2 --insertion spiral --group uncertainty
"""

from __future__ import annotations

import argparse
import os
import time


def main() -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    from tendtree.experiments.bench import run_bench
    from tendtree.experiments.bench_report import summarize
    from tendtree.sim.cell import SimCell
    from tendtree.sim.config import CellConfig
    from tendtree.sim.oracle import oracle_skill

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--trials", type=int, default=100)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--insertion", default="spiral")
    p.add_argument("--group", default="uncertainty")
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()
    cfg = CellConfig()
    skill = oracle_skill(SimCell(cfg))
    t0 = time.perf_counter()
    res = run_bench(
        skill,
        cfg,
        insertions=[a.insertion],
        groups=[a.group],
        trials=a.trials,
        seed=a.seed,
        workers=a.workers,
    )
    wall = time.perf_counter() - t0
    row = summarize(res)[0]
    robot_s = sum(r.episode_time_s for _, r in res)
    print(
        f"{a.insertion}/{a.group}: {row['successes']}/{row['trials']} successes, max force "
        f"{row['max_force_n']:.1f} N"
    )
    print(
        f"wall time {wall:.1f} s with {a.workers} worker(s), {os.cpu_count()} cores: "
        f"{wall / a.trials:.2f} s per trial, {robot_s / wall:.1f}x real time overall"
    )


if __name__ == "__main__":
    main()
