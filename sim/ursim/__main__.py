"""``python -m tendtree.sim.ursim``: run the simulated UR controller on loopback.

Prints one line ``URSIM READY {json}`` (ports, camera URL, calibration file) once every server
listens, then runs until SIGINT/SIGTERM. See :func:`main` for the options.
"""

from __future__ import annotations

import argparse
import gc
import json
import logging
import os
import signal
import sys
import tempfile
import threading
from collections.abc import Callable
from pathlib import Path

from tendtree.sim.ursim.controller import ControllerOptions, URController

LOOPBACK = ("127.0.0.1", "localhost", "::1")
SWITCH_INTERVAL_S = 0.0005
#: Cycles between two state snapshots offered to the camera process.
OFFER_EVERY = 2


def _port(allow_zero: bool = False) -> Callable[[str], int]:
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a port number") from None
        lo = 0 if allow_zero else 1
        if not lo <= v <= 65535:
            raise argparse.ArgumentTypeError(f"port {v} is outside [{lo}, 65535]")
        return v

    return parse


def _number(lo: float, hi: float) -> Callable[[str], float]:
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if not lo <= v <= hi:  # refuses nan and inf
            raise argparse.ArgumentTypeError(f"{text} is outside [{lo:g}, {hi:g}]")
        return v

    return parse


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="tendtree ursim", description=__doc__.split("\n")[0])
    p.add_argument("--cell", type=Path, help="cell configuration TOML (default: the default cell)")
    p.add_argument("--host", default="127.0.0.1", help="loopback address to bind")
    p.add_argument("--rtde-port", type=_port(), default=30004)
    p.add_argument("--dashboard-port", type=_port(), default=29999)
    p.add_argument("--script-port", type=_port(), default=30003)
    p.add_argument(
        "--camera-port",
        type=_port(allow_zero=True),
        default=8765,
        help="MJPEG camera port (0: no camera)",
    )
    p.add_argument(
        "--calibration-out",
        type=Path,
        help="write the camera's true calibration (intrinsics, tcp_T_cam) here",
    )
    p.add_argument(
        "--kinematic",
        action="store_true",
        help="drive a contact-free kinematic arm instead of the MuJoCo cell",
    )
    p.add_argument(
        "--unlock-delay",
        type=_number(0.0, 3600.0),
        default=5.0,
        help="seconds before a protective stop may be unlocked [s]",
    )
    p.add_argument(
        "--force-limit",
        type=_number(0.0, 10000.0),
        default=150.0,
        help="TCP force that triggers a protective stop [N] (0: off)",
    )
    p.add_argument("--no-realtime", action="store_true", help="run the loop as fast as possible")
    p.add_argument(
        "--rt-priority",
        type=int,
        choices=range(0, 100),
        default=0,
        metavar="N",
        help="run the 500 Hz loop at real-time (SCHED_FIFO) priority N, 1-99 (0: time-shared)",
    )
    p.add_argument(
        "--exit-with-parent",
        action="store_true",
        help="exit when the process that started this one dies (used by tests)",
    )
    p.add_argument("--log-level", default="WARNING")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=args.log_level.upper(), format="ursim %(levelname)s %(message)s")
    if args.host not in LOOPBACK:
        print(
            f"ursim: refusing to bind {args.host}: the simulated controller serves loopback only",
            file=sys.stderr,
        )
        return 2
    os.environ.setdefault("MUJOCO_GL", "egl")
    # the 500 Hz loop shares the interpreter with the servers' threads: a thread that wants the
    # GIL waits at most one switch interval (default 5 ms, as long as two periods)
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    stream = None
    if args.kinematic:
        from tendtree.sim.ursim.kinematic_arm import KinematicArm

        robot = KinematicArm()
    else:
        from tendtree.sim.cell import SimCell
        from tendtree.sim.config import CellConfig
        from tendtree.sim.sim_robot import SimRobot

        cfg = CellConfig.load(args.cell) if args.cell else CellConfig()
        robot = SimRobot(SimCell(cfg))
        if args.camera_port:
            from tendtree.sim.ursim.camera_stream import CameraProcess

            m = robot.cell.model
            stream = CameraProcess(cfg.to_dict(), m.nq, m.nmocap, args.host, args.camera_port)
    calibration = args.calibration_out
    temporary = calibration is None and stream is not None
    if temporary:
        calibration = Path(tempfile.gettempdir()) / f"ursim_calibration_{os.getpid()}.toml"
    if calibration is not None:
        from tendtree.skills.ur.calibration import CameraCalibration

        source = stream.url() if stream is not None else ""
        CameraCalibration(
            robot.camera_intrinsics(),
            robot.tcp_T_cam(),
            source=source,
            method="ground truth of the simulated cell",
        ).save(calibration)

    on_cycle = None
    if stream is not None:
        data = robot.cell.data
        # a fresh snapshot every OFFER_EVERY cycles, whatever the frame rate: the renderer takes
        # the newest one when it starts a frame, so a frame shows a state at most that old
        # (offering once per frame period made frames up to a period staler; each frame's age
        # is known to the client from its stamp either way)
        every = OFFER_EVERY
        counter = [0]

        def on_cycle(_: URController) -> None:
            counter[0] += 1
            if counter[0] % every == 0:
                stream.offer(data.qpos, data.mocap_pos, data.mocap_quat, robot.time)

    opt = ControllerOptions(
        host=args.host,
        rtde_port=args.rtde_port,
        dashboard_port=args.dashboard_port,
        script_port=args.script_port,
        realtime=not args.no_realtime,
        rt_priority=args.rt_priority,
        unlock_delay_s=args.unlock_delay,
        force_limit_n=args.force_limit,
    )
    ctrl = URController(robot, opt, on_cycle=on_cycle)
    done = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: done.set())
    signal.signal(signal.SIGINT, lambda *_: done.set())
    try:
        if stream is not None:
            stream.start()
        ctrl.start()
        # everything built so far lives for the whole run: keep it out of the cyclic collector,
        # whose full passes over it (several ms, holding the GIL) were the loop's worst lateness
        gc.freeze()
    except OSError as e:
        print(f"ursim: cannot listen: {e}", file=sys.stderr)
        if stream is not None:
            stream.stop()
        return 3
    info = {
        "host": args.host,
        "rtde_port": args.rtde_port,
        "dashboard_port": args.dashboard_port,
        "script_port": args.script_port,
        "camera_url": stream.url() if stream else "",
        "calibration": str(calibration) if calibration else "",
        "pid": os.getpid(),
    }
    print("URSIM READY " + json.dumps(info), flush=True)
    parent = os.getppid()
    try:
        while not done.wait(0.2):
            if args.exit_with_parent and os.getppid() != parent:
                break
    finally:
        if stream is not None:
            stream.stop()
        ctrl.stop()
        if temporary and calibration is not None:
            calibration.unlink(missing_ok=True)
        print("ursim: " + ctrl.stats.summary(), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
