"""``tendtree ursim``: a simulated UR controller on loopback that the real ur_rtde client drives.

The options are the controller's own (:func:`tendtree.sim.ursim.__main__.build_parser`), taken
directly: ``tendtree ursim --cell cell.toml --camera-port 0``.
"""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    from tendtree.sim.ursim.__main__ import build_parser

    p = sub.add_parser(
        "ursim",
        parents=[build_parser()],
        conflict_handler="resolve",
        help="simulated UR controller (RTDE, dashboard, script port) on loopback",
        description="Start a controller that the unmodified ur_rtde client connects to "
        "(RTDE 30004, dashboard 29999, script 30003), backed by the MuJoCo cell; it runs until "
        "interrupted.",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tendtree.sim.ursim.__main__ import main

    return int(main(args.argv) or 0)
