"""``tendtree ursim``: a simulated UR controller on loopback that the real ur_rtde client drives."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "ursim",
        help="simulated UR controller (RTDE, dashboard, script port) on loopback",
        description="Start a controller that the unmodified ur_rtde client connects to "
        "(RTDE 30004, dashboard 29999, script 30003), backed by the MuJoCo "
        "cell. All further arguments go to the controller; see "
        "'tendtree ursim -- --help'.",
        add_help=False,
    )
    p.add_argument(
        "args", nargs=argparse.REMAINDER, help="controller arguments (--cell F, --host ...)"
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tendtree.sim.ursim.__main__ import main

    rest = [a for a in args.args if a != "--"]
    return int(main(rest) or 0)
