"""``tendtree tend``: one tending episode (pick, replay, insert, release) in the simulated cell."""

from __future__ import annotations

import argparse
import sys

from tendtree.behaviours.insertion_leaves import insertion_chain, insertion_names, policy_options
from tendtree.cli import options
from tendtree.cli.common import (
    Progress,
    add_cell_args,
    add_json_arg,
    add_policy_arg,
    checked_policy,
    load_cell_for_skill,
    write_json,
)
from tendtree.episodes.observe import add_observe_args, observe
from tendtree.view.live import LiveView, add_view_args

#: Robot-clock budget of a tending episode [s].
TIMEOUT_S = 120.0
#: Blackboard namespace of the episode (recorded in the log, used again by its replay).
NAMESPACE = "/tend"


#: What ``tendtree tend`` inserts with unless told: RRRL, then the force-bounded spiral if it
#: fails (on population 9797: 497/500 against RRRL's 490/500, both at most 12.3 N).
DEFAULT_INSERTION = "rrrl+gentle-spiral"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "tend",
        help="tend once in the simulated cell with a taught skill",
        description="Pick the part at the taught grasp pose, replay the taught path to above "
        "the desired final pose, insert it with the chosen leaf, release and "
        "retreat. Success is judged by the cell's ground truth. The cell is the one the "
        "skill was taught in (recorded in it); a --cell that is another cell is refused.",
    )
    p.add_argument("--skill", required=True, metavar="DIR", help="taught-skill directory")
    p.add_argument(
        "--insertion",
        default=DEFAULT_INSERTION,
        type=options.checked(insertion_chain),
        metavar="LEAF[+LEAF]",
        help=f"insertion leaf ({', '.join(insertion_names())}), or a chain tried in turn "
        f"(default: {DEFAULT_INSERTION}: RRRL and, if it fails, back off and search with the "
        "force-bounded spiral; 'rrrl' alone is the paper's leaf, 'rrrl+spiral' falls back to "
        "the paper's spiral)",
    )
    p.add_argument(
        "--offset-mm",
        nargs=2,
        type=options.number(-10.0, 10.0),
        metavar=("DX", "DY"),
        help="displace the holder from where the robot believes it (x, y in the robot base "
        "frame, whatever the holder's yaw) [mm]",
    )
    add_policy_arg(p)
    add_cell_args(p)
    add_json_arg(p)
    add_observe_args(p)
    add_view_args(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tendtree.episodes.replay import policy_run_options, tend_run_spec
    from tendtree.experiments.tend_sim import tend_in_sim
    from tendtree.sim.config import BaseErrorConfig
    from tendtree.skills.taught_skill import load

    skill, _, _ = load(args.skill)
    cfg = load_cell_for_skill(args, skill.metadata, args.skill)
    if args.offset_mm:
        cfg = cfg.replace(base_error=BaseErrorConfig(offset_mm=tuple(args.offset_mm)))
    policy = checked_policy(args.policy, [args.insertion])
    spec = tend_run_spec(
        cfg,
        args.skill,
        insertion=args.insertion,
        timeout_s=TIMEOUT_S,
        namespace=NAMESPACE,
        **policy_run_options(policy),
    )
    bar = Progress("tend", 1.0)
    tick = bar.tick_hook()

    label = f"tend-{args.insertion}"
    with (
        observe(args, spec, label, namespace=NAMESPACE) as obs,
        LiveView.from_args(args, label) as view,
    ):
        res = tend_in_sim(
            skill,
            cfg,
            args.insertion,
            namespace=NAMESPACE,
            timeout_s=TIMEOUT_S,
            post_tick=[tick, *obs.hooks, *view.hooks],
            **policy_options(args.insertion, policy),
        )
        bar.close("ok" if res.success else "FAILED")
        obs.close(res, res.summary())
        view.close(res)
    rows = [
        ("result", "seated and released" if res.success else f"FAILED: {res.reason}"),
        ("seated depth", f"{res.seated_depth_m * 1e3:.2f} mm"),
        ("max holder force", f"{res.max_holder_force_n:.2f} N"),
        ("insertion time", f"{res.insert_time_s:.2f} s"),
        ("episode time", f"{res.episode_time_s:.2f} s (robot clock)"),
        ("replay / demonstration", f"{res.replay.get('ratio', float('nan')):.3f}"),
    ]
    if res.guard_tripped:
        rows.append(("force guard", res.guard_tripped))
    w = max(len(k) for k, _ in rows)
    for k, v in rows:
        print(f"  {k:<{w}}  {v}", file=sys.stdout if res.success or k != "result" else sys.stderr)
    write_json(
        args.json,
        res.summary()
        | {"cell": cfg.to_dict()}
        | ({"episode_log": str(obs.episode_dir)} if obs.episode_dir else {}),
    )
    return 0 if res.success else 1
