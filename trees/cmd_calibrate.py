"""``tendtree calibrate``: hand–eye calibration of the eye-in-hand camera (Tsai)."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "calibrate",
        help="hand-eye calibration with cv2.calibrateHandEye (Tsai)",
        description="Move the robot through safe viewing poses of a marker, solve the "
        "hand-eye transform and write the calibration file. All further "
        "arguments go to the calibration; see 'tendtree calibrate -- --help'.",
        add_help=False,
    )
    p.add_argument("args", nargs=argparse.REMAINDER)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tendtree.skills.ur.calibration import main

    rest = [a for a in args.args if a != "--"]
    return int(main(rest) or 0)
