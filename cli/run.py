"""``tendtree run``: run any tree factory ``package.module:function`` on the simulated cell (and
report the cell's ground truth), or on a UR5e with ``--ur``."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from tendtree.cli import options
from tendtree.cli.common import add_cell_args, add_json_arg, load_cell, write_json
from tendtree.view.live import LiveView, add_view_args

#: Blackboard namespace of a tree that declares none.
NAMESPACE = "/run"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "run",
        help="run a tree factory 'package.module:function' on the simulated cell (or --ur)",
        description="Build the tree with FACTORY(**--arg) and tick it on the simulated cell "
        "(--cell F) until it ends or --timeout passes; print its result and the cell's "
        "ground truth (where the part is). A factory with a parameter 'cell_config' "
        "receives the cell's configuration. With --ur F the tree drives the UR5e "
        "configured in F instead (no ground truth). The factory must be a function "
        "annotated to return a py_trees behaviour; anything else is refused without "
        "being called.",
    )
    p.add_argument("factory", metavar="FACTORY", help="the tree factory 'package.module:function'")
    options.add_arg_option(p)
    p.add_argument(
        "--timeout",
        type=options.number(0.0, 3600.0, open_low=True),
        default=240.0,
        metavar="S",
        help="robot-clock budget of the run [s] (240)",
    )
    p.add_argument("--ur", metavar="F", help="run on the UR5e of this backend TOML instead")
    p.add_argument("--log", metavar="DIR", help="write an episode log into DIR")
    add_cell_args(p)
    add_json_arg(p)
    add_view_args(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import py_trees

    from tendtree.behaviours.namespace import tree_namespace
    from tendtree.episodes.writer import EpisodeLogger, new_episode_dir
    from tendtree.skills.errors import ConfigError
    from tendtree.trees.catalogue import factory_from_spec
    from tendtree.trees.runner import run_tree

    cell_cfg = None if args.ur else load_cell(args)
    context = {} if cell_cfg is None else {"cell_config": cell_cfg}
    root = factory_from_spec(args.factory, options.factory_args(args.arg), context)()
    if isinstance(root, py_trees.trees.BehaviourTree):
        root = root.root
    if not isinstance(root, py_trees.behaviour.Behaviour):
        raise ConfigError(f"{args.factory} returned {type(root).__name__}, not a behaviour")
    label = args.factory.rpartition(":")[2]
    ns = tree_namespace(root) or NAMESPACE
    spec = {"command": "run", "factory": args.factory, "args": dict(args.arg)}
    view = LiveView.from_args(args, label)
    log = (
        EpisodeLogger(new_episode_dir(args.log, label), {"run": spec}, namespace=ns)
        if args.log
        else None
    )
    hooks = [log.on_tick] if log else []
    hooks += view.hooks
    truth: dict[str, Any] = {}
    try:
        if args.ur:
            from tendtree.skills.ur.config import URConfig
            from tendtree.skills.ur.robot import URRobot

            with URRobot(URConfig.load(args.ur)) as robot:
                res = run_tree(root, robot, timeout_s=args.timeout, namespace=ns, post_tick=hooks)
        else:
            from tendtree.experiments.ground_truth import judge
            from tendtree.sim.cell import SimCell
            from tendtree.sim.sim_robot import SimRobot

            sim = SimRobot(SimCell(cell_cfg))
            try:
                res = run_tree(root, sim, timeout_s=args.timeout, namespace=ns, post_tick=hooks)
                truth = judge(sim).to_dict()
            finally:
                sim.close()
    except BaseException as e:
        if log is not None:
            log.close(None, error=f"{type(e).__name__}: {e}")
        view.close(None, error=f"{type(e).__name__}: {e}")
        raise
    view.close(res)
    if log is not None:
        log.close(res, {"ground_truth": truth})
        print(f"episode log: {log.path}", file=sys.stderr)
    print(f"  result      {'SUCCESS' if res.success else 'FAILURE: ' + res.reason}")
    print(f"  duration    {res.duration_s:.2f} s (robot clock), {res.ticks} ticks")
    for path, why in res.recovered:
        print(f"  recovered   {path}: {why}")
    if truth:
        held = "held by the cup" if truth["held"] else "released"
        where = [n for n, s in truth["stations"].items() if s["in_bore"]]
        slot = truth["slot"]
        place = (
            f"in station {where[0]}'s bore"
            if where
            else (f"in {slot[0]} slot {slot[1]}" if slot else "in no bore and no slot")
        )
        print(f"  part        {place}, {held} (ground truth)")
    write_json(
        args.json,
        {
            "factory": args.factory,
            "args": dict(args.arg),
            "status": res.status.value,
            "success": res.success,
            "reason": res.reason,
            "recovered": [list(r) for r in res.recovered],
            "duration_s": res.duration_s,
            "ticks": res.ticks,
            "ground_truth": truth,
        }
        | ({"episode_log": str(log.path)} if log else {}),
    )
    return 0 if res.success else 1
