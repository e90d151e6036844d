"""``tendtree tend``: one tending episode (pick, replay, insert, release) in the simulated cell."""

from __future__ import annotations

import argparse
import sys

from tendtree.trees.common import add_cell_args, add_json_arg, load_cell, write_json

#: Robot-clock budget of a tending episode [s].
TIMEOUT_S = 120.0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "tend", help="tend once in the simulated cell with a taught skill",
        description="Pick the part at the taught grasp pose, replay the taught path to above "
                    "the desired final pose, insert it with the chosen leaf, release and "
                    "retreat. Success is judged by the cell's ground truth.")
    p.add_argument("--skill", required=True, metavar="DIR", help="taught-skill directory")
    p.add_argument("--insertion", default="rrrl", choices=("rrrl", "spiral", "none"),
                   help="insertion leaf (default: rrrl)")
    p.add_argument("--offset-mm", nargs=2, type=float, metavar=("DX", "DY"),
                   help="displace the holder from where the robot believes it [mm]")
    add_cell_args(p)
    add_json_arg(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tendtree.sim.config import BaseErrorConfig
    from tendtree.skills.taught_skill import load
    from tendtree.trees.tending import tend_in_sim

    cfg = load_cell(args)
    if args.offset_mm:
        cfg = cfg.replace(base_error=BaseErrorConfig(offset_mm=tuple(args.offset_mm)))
    skill, _, _ = load(args.skill)
    res = tend_in_sim(skill, cfg, args.insertion, timeout_s=TIMEOUT_S)
    rows = [("result", "seated and released" if res.success else f"FAILED: {res.reason}"),
            ("seated depth", f"{res.seated_depth_m * 1e3:.2f} mm"),
            ("max holder force", f"{res.max_holder_force_n:.2f} N"),
            ("insertion time", f"{res.insert_time_s:.2f} s"),
            ("episode time", f"{res.episode_time_s:.2f} s (robot clock)"),
            ("replay / demonstration", f"{res.replay.get('ratio', float('nan')):.3f}")]
    if res.guard_tripped:
        rows.append(("force guard", res.guard_tripped))
    w = max(len(k) for k, _ in rows)
    for k, v in rows:
        print(f"  {k:<{w}}  {v}", file=sys.stdout if res.success or k != "result" else sys.stderr)
    write_json(args.json, res.summary() | {"cell": cfg.to_dict()})
    return 0 if res.success else 1
