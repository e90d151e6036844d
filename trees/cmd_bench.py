"""``tendtree bench``: the execution-phase comparison of the paper's Table II."""

from __future__ import annotations

import argparse
import sys
import time

from tendtree.trees.common import Progress, add_json_arg, load_cell


def _names(text: str) -> list[str]:
    return [s.strip() for s in text.split(",") if s.strip()]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "bench", help="success rate and contact force of the insertion leaves (Table II)",
        description="Teach once (or load --skill), then tend N seeded trials per insertion leaf "
                    "and group: 'perfect' (holder where taught) and 'uncertainty' (holder "
                    "displaced 2-4 mm in a random direction, unknown to the robot). Writes "
                    "table.md, trials.csv, forces.png and bench.json to --out.")
    p.add_argument("--trials", type=int, default=20, metavar="N", help="trials per row (20)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="bench seed (0)")
    p.add_argument("--cell", metavar="F", help="cell configuration TOML")
    p.add_argument("--insertion", default="none,spiral,rrrl", metavar="LIST",
                   help="comma-separated insertion leaves (none,spiral,rrrl)")
    p.add_argument("--groups", default="perfect,uncertainty", metavar="LIST",
                   help="comma-separated groups (perfect,uncertainty)")
    p.add_argument("--workers", type=int, default=1, metavar="K", help="parallel processes (1)")
    p.add_argument("--out", default="bench_out", metavar="DIR", help="output folder (bench_out)")
    p.add_argument("--skill", metavar="DIR", help="taught skill to use (default: teach once)")
    add_json_arg(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tendtree.skills.errors import TendtreeError
    from tendtree.skills.taught_skill import load
    from tendtree.trees.bench import run_bench, write_outputs

    cfg = load_cell(argparse.Namespace(cell=args.cell, seed=None))
    if args.skill:
        skill, _, _ = load(args.skill)
        source = args.skill
    else:
        from tendtree.trees.teach_sim import teach_in_sim

        taught = teach_in_sim(cfg)
        if not taught.success or taught.skill is None:
            raise TendtreeError(f"teaching failed: {taught.run.reason}")
        skill, source = taught.skill, "taught in simulation"
    bar = Progress("bench", 1.0)
    t0 = time.perf_counter()  # wall clock: reported only
    results = run_bench(skill, cfg, insertions=_names(args.insertion), groups=_names(args.groups),
                        trials=args.trials, seed=args.seed, workers=args.workers,
                        on_result=lambda k, n: bar.update(k / n, f"{k}/{n} trials"))
    wall = time.perf_counter() - t0
    bar.close(f"{len(results)} trials in {wall:.0f} s")
    summary = write_outputs(results, args.out, args.json,
                            extra={"trials": args.trials, "seed": args.seed,
                                   "workers": args.workers, "skill": source,
                                   "wall_time_s": wall})
    from tendtree.trees.bench import markdown_table

    sys.stdout.write(markdown_table(summary["rows"]))
    print(f"outputs in {args.out}/ (table.md, trials.csv, forces.png, bench.json)")
    return 0
