"""Speed of the simulated robot: control periods per second of ``SimRobot`` (real-time factor).

Scenarios, each without the camera and with the wrist camera read every period (it renders at
most once per frame period, 30 Hz) at 320×240 and 640×480:

- ``hold``: no command, the servo holds the arm still (the floor of the cost of one period);
- ``joints``: ``servo_joints`` streaming a 0.5 Hz joint-space sine (how the trees move: MoveToPose,
  the ruckig replay and IBVS stream joint targets; no contact);
- ``free``: ``servo_tcp`` streaming a 5 cm circle at 0.5 Hz above the pick place (one IK per
  period, no contact);
- ``contact``: force mode pushing the seated part on the bore floor with 10 N (contacts of the
  part with the bore, the floor and the cup's weld, plus the force-mode controller).

The set-up (grasp, carry, seat) is not timed. The real-time factor is simulated seconds per
wall-clock second. The project's goal is >= 20× real time without the camera on one core: by
default the process is pinned to one CPU (``--no-pin`` to leave it free). The machine may be
shared: the load average is printed with the table, and every row also gives ``x CPU``, simulated
seconds per second of the process's CPU time (``time.process_time``, all its threads: the
renderer's too), which another process's load barely moves. ``--profile`` runs ``cProfile`` over
``SimRobot.sync`` in the free and contact scenarios without the camera and prints where the time
goes. This script prints, it never asserts.

Usage::

    python benchmarks/sim_speed.py [--seconds 2] [--json out.json] [--profile] [--no-pin]
        [--cell F]

``--cell F``: the cell's configuration TOML (default: the default cell; the camera is this
script's), e.g. ``[part] mesh_sides = 24`` to time the opt-in coarser part mesh.

JSON (``--json F``): ``{"rows": [{"scenario", "camera", "rtf", "rtf_cpu", "periods_per_s",
"ms_per_period", "frames"}, ...], "seconds": float, "cpus": [int], "loadavg": [float, float,
float], "goal_rtf": 20.0}``.
"""

from __future__ import annotations

import argparse
import cProfile
import os
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
from speed_report import load_text, pin_to_one_cpu, profile_report, write_rows  # noqa: E402

from tendtree.sim.cell import SimCell  # noqa: E402
from tendtree.sim.config import CameraConfig, CellConfig  # noqa: E402
from tendtree.sim.scenarios import carry_above_holder, grasp_part, press  # noqa: E402
from tendtree.sim.sim_robot import SimRobot  # noqa: E402
from tendtree.skills.robot import ForceModeCommand  # noqa: E402
from tendtree.skills.scripted import hold  # noqa: E402
from tendtree.skills.transforms import make_T  # noqa: E402

GOAL_RTF = 20.0
CAMERAS: tuple[tuple[str, tuple[int, int] | None], ...] = (
    ("none", None),
    ("320x240@30Hz", (320, 240)),
    ("640x480@30Hz", (640, 480)),
)


@dataclass(frozen=True)
class Row:
    """One measurement.

    Attributes:
        scenario: hold, joints (streaming joint targets), free (streaming TCP targets) or
            contact.
        camera: camera setting (none or WxH@30Hz).
        rtf: real-time factor (simulated [s] per wall-clock [s]).
        rtf_cpu: simulated [s] per [s] of the process's CPU time.
        periods_per_s: control periods per wall-clock second.
        ms_per_period: wall-clock time per control period [ms].
        frames: camera frames rendered during the measurement.
    """

    scenario: str
    camera: str
    rtf: float
    rtf_cpu: float
    periods_per_s: float
    ms_per_period: float
    frames: int


def _cell(size: tuple[int, int] | None, base: CellConfig | None = None) -> CellConfig:
    cam = CameraConfig() if size is None else CameraConfig(width=size[0], height=size[1])
    return (base or CellConfig()).replace(camera=cam)


def _hold_step(robot: SimRobot) -> Callable[[int], None]:
    def step(i: int) -> None:
        robot.sync()

    return step


def _free_step(robot: SimRobot) -> Callable[[int], None]:
    T0 = robot.tcp_pose()
    w = 2 * np.pi * 0.5  # [rad/s]

    def step(i: int) -> None:
        t = i * robot.period
        robot.servo_tcp(T0 @ make_T(p=[0.05 * np.sin(w * t), 0.05 * (np.cos(w * t) - 1), 0.0]))
        robot.sync()

    return step


def _joints_step(robot: SimRobot) -> Callable[[int], None]:
    """Streaming joint targets (how the trees move: MoveToPose, the replay, IBVS)."""
    q0 = robot.joint_positions()
    w = 2 * np.pi * 0.5  # [rad/s]
    amp = np.array([0.3, 0.15, 0.15, 0.3, 0.3, 0.3])  # [rad]

    def step(i: int) -> None:
        robot.servo_joints(q0 + amp * np.sin(w * i * robot.period))
        robot.sync()

    return step


def _contact_setup(robot: SimRobot) -> Callable[[int], None]:
    part_T_tcp = grasp_part(robot)
    carry_above_holder(robot, part_T_tcp)
    press(robot, 10.0, 1.5)  # seat the part, then keep pushing below
    hold(robot, 0.1)
    robot.zero_ft()
    robot.force_mode(
        ForceModeCommand(
            task_frame=robot.tcp_pose(),
            selection=np.array([0, 0, 1, 0, 0, 0.0]),
            wrench=np.array([0, 0, 10.0, 0, 0, 0]),
            limits=np.array([0.01, 0.01, 0.02, 0.05, 0.05, 0.05]),
        )
    )
    for _ in range(100):
        robot.sync()
    return _hold_step(robot)


def measure(
    robot: SimRobot,
    step: Callable[[int], None],
    seconds: float,
    camera: bool,
    profile: cProfile.Profile | None = None,
    start: int = 0,
) -> tuple[float, float, int]:
    """Run ``step`` for ``seconds`` of simulated time from period ``start``; returns (wall time
    [s], the process's CPU time [s], frames rendered). With ``profile``, the run is profiled
    (and its timing inflated)."""
    n = int(round(seconds / robot.period))
    frames, last = 0, None
    if profile is not None:
        profile.enable()
    c0, t0 = time.process_time(), time.perf_counter()
    for i in range(start, start + n):
        step(i)
        if camera:
            img = robot.camera_image()
            if last is None or robot._frame_index != last:  # a new frame was rendered
                frames += 1
                last = robot._frame_index
            del img
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    if profile is not None:
        profile.disable()
    return wall, cpu, frames


def run(seconds: float, do_profile: bool, base: CellConfig | None = None) -> tuple[list[Row], str]:
    rows: list[Row] = []
    report = ""
    for cam_name, size in CAMERAS:
        camera = size is not None
        robot = SimRobot(SimCell(_cell(size, base)))
        if camera:
            robot.camera_image()  # create the renderer outside the timing
        for scenario in ("hold", "joints", "free", "contact"):
            if scenario == "hold":
                step = _hold_step(robot)
            elif scenario == "joints":
                step = _joints_step(robot)
            elif scenario == "free":
                step = _free_step(robot)
            else:
                robot.close()
                robot = SimRobot(SimCell(_cell(size, base)))
                step = _contact_setup(robot)
                if camera:
                    robot.camera_image()
            wall, cpu, frames = measure(robot, step, seconds, camera)
            n = int(round(seconds / robot.period))
            sim_s = n * robot.period
            rows.append(
                Row(scenario, cam_name, sim_s / wall, sim_s / cpu, n / wall, wall / n * 1e3, frames)
            )
            r = rows[-1]
            print(
                f"  {scenario:<8} {cam_name:<13} {r.rtf:6.1f}x ({r.rtf_cpu:.1f}x CPU)",
                file=sys.stderr,
            )
            if do_profile and not camera and scenario != "hold":
                # a separate pass: the profiler's overhead must not reach the table
                prof = cProfile.Profile()
                wall, _, _ = measure(robot, step, seconds, camera, prof, start=n)
                title = f"{scenario}, no camera, {n} periods, {wall:.2f} s profiled"
                report += profile_report(prof, title, 20)
        robot.close()
    return rows, report


def table(rows: list[Row]) -> str:
    lines = [
        f"{'scenario':<9} {'camera':<13} {'x real time':>11} {'x CPU':>7} {'periods/s':>10} "
        f"{'ms/period':>10} {'frames':>7}"
    ]
    for r in rows:
        lines.append(
            f"{r.scenario:<9} {r.camera:<13} {r.rtf:>11.1f} {r.rtf_cpu:>7.1f} "
            f"{r.periods_per_s:>10.0f} {r.ms_per_period:>10.3f} {r.frames:>7d}"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=2.0, help="simulated time per row [s]")
    ap.add_argument("--json", metavar="F", help="write the rows as JSON")
    ap.add_argument("--profile", action="store_true", help="cProfile the no-camera rows")
    ap.add_argument("--no-pin", action="store_true", help="do not pin the process to one CPU")
    ap.add_argument("--cell", metavar="F", help="cell configuration TOML (default cell)")
    args = ap.parse_args(argv)
    base = CellConfig.load(args.cell) if args.cell else None
    cpus = pin_to_one_cpu(not args.no_pin)
    rows, report = run(args.seconds, args.profile, base)
    print(
        f"SimRobot speed, {args.seconds:g} s simulated per row, CPUs {cpus}, {load_text()}; "
        f"goal {GOAL_RTF:g}x without camera"
    )
    print(table(rows))
    if report:
        print(report)
    rows_out = [asdict(r) for r in rows]
    write_rows(args.json, rows_out, cpus, seconds=args.seconds, goal_rtf=GOAL_RTF)
    return 0


if __name__ == "__main__":
    sys.exit(main())
