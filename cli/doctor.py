"""``tendtree doctor``: check the installation and the cell, one measured line per check.

Exits 0 when every check passes, 1 when one fails. The checks, their limits and the JSON keys
(``--json F``) are documented in :mod:`tendtree.experiments.doctor`.
"""

from __future__ import annotations

import argparse
import time

from tendtree.cli.common import add_cell_args, add_json_arg, load_cell, write_json


def register(sub: argparse._SubParsersAction) -> None:
    from tendtree.experiments.doctor import CHECKS

    p = sub.add_parser(
        "doctor",
        help="check rendering, markers, kinematics, F/T, force mode, suction, speed",
        description="Measure what the installation and the cell can do (offscreen rendering, "
        "marker detection, pinocchio vs MuJoCo kinematics, F/T at rest, a 10 N "
        "force-mode push, the suction grasp in a fast move, MuJoCo warnings, "
        "simulation speed), print one line per check and exit non-zero on a failure.",
    )
    add_cell_args(p)
    add_json_arg(p)
    p.add_argument(
        "--only",
        nargs="+",
        choices=list(CHECKS),
        metavar="CHECK",
        help=f"run only these checks ({', '.join(CHECKS)})",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tendtree.experiments.doctor import run_checks, summary

    cfg = load_cell(args)
    t0 = time.perf_counter()
    print(f"{'check':<11} {'measured':<66} {'limit':<26} result", flush=True)
    results = run_checks(cfg, args.only, on_result=lambda r: print(r.line(), flush=True))
    failed = [r.name for r in results if not r.passed]
    wall = time.perf_counter() - t0
    if failed:
        print(
            f"doctor: {len(failed)} of {len(results)} checks FAILED ({', '.join(failed)}) "
            f"in {wall:.1f} s"
        )
    else:
        print(f"doctor: all {len(results)} checks passed in {wall:.1f} s")
    write_json(args.json, {**summary(cfg, results), "seconds": wall})
    return 1 if failed else 0
