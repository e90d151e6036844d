"""``tendtree calibrate``: hand–eye calibration of the eye-in-hand camera (Tsai) on a UR robot.

The robot must hold the TCP at a pose from which the marker is seen (move it there on the
pendant first); the poses visited stay within ``--tilt`` degrees and ``--shift`` metres of it.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "calibrate",
        help="hand-eye calibration with cv2.calibrateHandEye (Tsai)",
        description="Move the robot through safe viewing poses of a marker around its current "
        "pose, solve the hand-eye transform (Tsai) and write the calibration file.",
    )
    p.add_argument(
        "--config", type=Path, required=True, metavar="F", help="UR backend configuration (ur.toml)"
    )
    p.add_argument("--out", type=Path, required=True, metavar="F", help="calibration file to write")
    p.add_argument(
        "--intrinsics",
        type=Path,
        metavar="F",
        help="calibration file whose intrinsics to use (default: the configured one)",
    )
    p.add_argument("--marker-id", type=int, default=7, help="ArUco marker id (7)")
    p.add_argument("--marker-size", type=float, default=0.013, help="marker side [m] (0.013)")
    p.add_argument("--poses", type=int, default=16, help="viewing poses to visit (16)")
    p.add_argument("--tilt", type=float, default=12.0, help="largest tilt [deg] (12)")
    p.add_argument("--shift", type=float, default=0.02, help="largest shift [m] (0.02)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tendtree.skills.ur.calibration import CameraCalibration, calibrate_camera
    from tendtree.skills.ur.config import URConfig

    cfg = URConfig.load(args.config)
    calib = CameraCalibration.load(args.intrinsics or cfg.resolve(cfg.camera.calibration))
    out, res = calibrate_camera(
        cfg,
        calib,
        marker_id=args.marker_id,
        marker_size_m=args.marker_size,
        poses=args.poses,
        tilt_deg=args.tilt,
        shift_m=args.shift,
    )
    out.save(args.out)
    print(
        f"wrote {args.out}: {res.poses_used} poses, residual {res.residual_mm:.2f} mm, "
        f"{res.residual_deg:.3f} deg"
    )
    return 0
