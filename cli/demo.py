"""``tendtree demo``: teach in the simulated cell, then a small Table II bench, in a few minutes.

The first command for a new user: no arguments, no files needed. It teaches the cell's task by
IBVS following (the paper's method), prints the teaching figures, tends ``--trials`` seeded
episodes per insertion leaf (none, spiral, rrrl with the shipped policy) and group (perfect,
uncertainty), and prints the results table and where the outputs are.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Any

from tendtree.cli.common import Progress, add_json_arg, load_cell, write_json


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo",
        help="teach in the simulated cell, then a small bench (start here)",
        description="Teach the cell's task by demonstration (the robot follows the part by "
        "IBVS), then tend N seeded trials per insertion leaf (none, spiral, rrrl) "
        "and group (perfect, uncertainty) and print the results table. Takes a "
        "few minutes on two cores.",
    )
    p.add_argument(
        "--trials", type=int, default=3, metavar="N", help="trials per leaf and group (3)"
    )
    p.add_argument(
        "--cell", metavar="F", help="cell configuration TOML (default: the default cell)"
    )
    p.add_argument("--out", default="demo_out", metavar="DIR", help="output folder (demo_out)")
    p.add_argument(
        "--workers",
        type=int,
        default=min(2, os.cpu_count() or 1),
        metavar="K",
        help="parallel processes (up to 2)",
    )
    add_json_arg(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tendtree.behaviours.insertion_leaves import default_insertions
    from tendtree.experiments.bench import run_bench, teach_skills
    from tendtree.experiments.bench_report import write_outputs
    from tendtree.experiments.table2 import GROUPS, markdown_table
    from tendtree.skills.errors import ConfigError

    if args.trials < 1:
        raise ConfigError(f"--trials must be >= 1, got {args.trials}")
    cfg = load_cell(argparse.Namespace(cell=args.cell, seed=None))
    out = Path(args.out)
    cam = cfg.camera
    t0 = time.perf_counter()  # wall clock: reported only
    print(
        f"1/2 teaching by demonstration in the simulated cell (IBVS following, camera "
        f"{cam.width}x{cam.height}, seed {cfg.seed}) ...",
        flush=True,
    )
    taught: dict[str, Any] = {}
    skills, runs = teach_skills(
        cfg, ["ibvs"], int(cfg.seed), out / "skills", on_taught=lambda _k, r: taught.update(res=r)
    )
    res = taught["res"]
    m = runs[0]
    if not skills:
        print(f"teaching failed: {res.run.reason}", file=sys.stderr)
        write_json(args.json, {"teach_metrics": m})
        return 1
    skill_dir = skills["ibvs"]
    rows = [
        ("teaching time", f"{m['teach_time_s']:.1f} s (paper: 23-30 s)"),
        ("max contact force", f"{m['max_contact_force_n']:.2f} N (paper: 3-10 N)"),
        ("DFP error", f"{m['dfp_error_mm']:.3f} mm, {m['dfp_error_deg']:.3f} deg (ground truth)"),
        ("IBVS final error", f"{m['ibvs_final_error_px']:.3f} px RMS"),
        ("taught skill", str(skill_dir)),
    ]
    w = max(len(k) for k, _ in rows)
    for k, v in rows:
        print(f"  {k:<{w}}  {v}")
    insertions = default_insertions()
    n = len(insertions) * len(GROUPS) * args.trials
    print(
        f"2/2 tending: {n} trials ({', '.join(insertions)} x {', '.join(GROUPS)} x "
        f"{args.trials}; RRRL with the shipped policy) on {args.workers} worker(s) ...",
        flush=True,
    )
    bar = Progress("bench", 1.0)
    results = run_bench(
        skills,
        cfg,
        insertions=insertions,
        groups=GROUPS,
        trials=args.trials,
        seed=0,
        workers=args.workers,
        on_result=lambda k, total: bar.update(k / total, f"{k}/{total} trials"),
    )
    wall = time.perf_counter() - t0
    bar.close(f"{len(results)} trials")
    summary = write_outputs(
        results,
        out,
        None,
        extra={
            "trials": args.trials,
            "seed": 0,
            "workers": args.workers,
            "teaching": ["ibvs"],
            "skills": {"ibvs": str(skill_dir)},
            "wall_time_s": wall,
        },
    )
    print("\nTable II (uncertainty: the holder displaced 2-4 mm, unknown to the robot)")
    sys.stdout.write(markdown_table(summary["rows"]))
    print(
        f"\ndone in {wall:.0f} s. Outputs in {out}/: table.md, trials.csv, forces.png, "
        f"bench.json; the taught skill in {skill_dir}/"
    )
    print(
        f"next: tendtree tend --skill {skill_dir} --insertion rrrl --offset-mm 3 0 --log logs"
        f"\n      tendtree log summary logs; tendtree bench --teaching ibvs,pendant,hand-guiding"
    )
    write_json(args.json, summary | {"teach_metrics": m})
    return 0
