"""Speed of whole episodes in the simulated cell: tending per insertion leaf, and teaching.

A tending episode is the tending tree (:func:`tendtree.trees.tending.tending_tree`) ticked by
the runner (:func:`tendtree.trees.runner.run_tree`) against a ``SimRobot`` from the cell's
oracle skill (a ground-truth fixture, so the figure measures tending only): pick, ruckig replay,
the insertion leaf, release, retreat. Each control period is split into the tree's tick
(``tree.tick()``, leaves and post-tick observers) and the robot's ``sync()`` (physics, sensors,
force mode), timed apart with ``perf_counter``; the table gives medians and percentiles of both
and the share of the wall time spent ticking.

``--teaching`` adds a teaching episode (IBVS following with the wrist camera at the cell's
resolution, ``--camera WxH``) timed as a whole: rendering and marker detection happen inside
the ticks there.

The real-time factor ``rtf`` is robot time per wall-clock second; ``rtf_cpu`` is robot time per
second of the process's CPU time (``time.process_time``, all its threads: the renderer's too),
which another process's load barely moves. The process is pinned to one CPU (``--no-pin`` to
leave it free) and the load average is printed: on a shared machine compare ratios measured in
one run. ``--profile`` runs one more tending episode per leaf under
``cProfile`` and prints where the time goes. This script prints, it never asserts.

Usage::

    python benchmarks/episode_speed.py [--insertion none,spiral,rrrl] [--seed 0]
        [--offset-mm 0,0] [--teaching] [--camera 640x480] [--profile] [--json F] [--cell F]

``--cell F``: the tending episodes' cell configuration TOML (its seed and base error are this
script's), e.g. ``[part] mesh_sides = 24``; the teaching episode keeps the default cell.

JSON (``--json F``): ``{"rows": [{"insertion", "rtf", "rtf_cpu", "periods", "robot_s", "wall_s",
"cpu_s",
"tick_median_us", "tick_p95_us", "tick_max_us", "sync_median_us", "sync_p95_us",
"tick_share", "status"}, ...], "teaching": {...} | null, "cpus", "loadavg", "goal_rtf"}``.
"""

from __future__ import annotations

import argparse
import cProfile
import os
import sys
import time
from dataclasses import asdict, dataclass
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
from speed_report import load_text, pin_to_one_cpu, profile_report, write_rows  # noqa: E402

from tendtree.behaviours.insertion import InsertionConfig  # noqa: E402
from tendtree.behaviours.namespace import clear_namespace  # noqa: E402
from tendtree.sim.cell import SimCell  # noqa: E402
from tendtree.sim.config import BaseErrorConfig, CameraConfig, CellConfig  # noqa: E402
from tendtree.sim.oracle import oracle_skill  # noqa: E402
from tendtree.sim.sim_robot import SimRobot  # noqa: E402
from tendtree.trees.runner import run_tree  # noqa: E402
from tendtree.trees.tending import tending_tree  # noqa: E402

GOAL_RTF = 20.0
GOAL_TICK_US = 40.0
TIMEOUT_S = 120.0


class TimedSimRobot(SimRobot):
    """A SimRobot that records when each ``sync()`` starts and ends (``perf_counter`` [s])."""

    def __init__(self, cell: SimCell) -> None:
        super().__init__(cell)
        self.sync_start: list[float] = []
        self.sync_end: list[float] = []

    def sync(self) -> None:
        self.sync_start.append(time.perf_counter())
        super().sync()
        self.sync_end.append(time.perf_counter())


@dataclass(frozen=True)
class Row:
    """One tending episode.

    Attributes:
        insertion: the insertion leaf.
        rtf: robot time per wall-clock second.
        rtf_cpu: robot time per second of the process's CPU time.
        periods: control periods (ticks) of the episode.
        robot_s: robot-clock duration [s].
        wall_s: wall-clock duration of the ticking loop [s].
        cpu_s: the process's CPU time during the ticking loop [s].
        tick_median_us, tick_p95_us, tick_max_us: ``tree.tick()`` per period [µs].
        sync_median_us, sync_p95_us: ``robot.sync()`` per period [µs].
        tick_share: fraction of the wall time spent in ``tree.tick()``.
        status: the tree's final status.
    """

    insertion: str
    rtf: float
    rtf_cpu: float
    periods: int
    robot_s: float
    wall_s: float
    cpu_s: float
    tick_median_us: float
    tick_p95_us: float
    tick_max_us: float
    sync_median_us: float
    sync_p95_us: float
    tick_share: float
    status: str


def _cell_cfg(
    seed: int, offset_mm: tuple[float, float], base: CellConfig | None = None
) -> CellConfig:
    return (base or CellConfig()).replace(
        seed=seed, base_error=BaseErrorConfig(offset_mm=offset_mm)
    )


def tending_episode(
    insertion: str,
    cell_cfg: CellConfig,
    profile: cProfile.Profile | None = None,
) -> Row:
    """Run one tending episode with ``insertion`` and time its periods."""
    skill = oracle_skill(SimCell(cell_cfg))
    robot = TimedSimRobot(SimCell(cell_cfg))
    ns = f"/episode_speed/{insertion}"
    root = tending_tree(
        skill,
        insertion,
        namespace=ns,
        insert=InsertionConfig(bore_depth_m=robot.cell.geometry.bore_depth),
    )
    ticked: list[float] = []

    def stamp(_tree: Any, _robot: Any) -> None:
        ticked.append(time.perf_counter())

    if profile is not None:
        profile.enable()
    c0, t0 = time.process_time(), time.perf_counter()
    try:
        run = run_tree(root, robot, timeout_s=TIMEOUT_S, namespace=ns, post_tick=[stamp])
    finally:
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        if profile is not None:
            profile.disable()
        clear_namespace(ns)
        robot.close()
    # tick k runs from the end of sync k-1 to its post-tick stamp (the first tick has no start)
    n = min(len(ticked) - 1, len(robot.sync_end))
    tick = (np.array(ticked[1 : n + 1]) - np.array(robot.sync_end[:n])) * 1e6
    sync = (np.array(robot.sync_end) - np.array(robot.sync_start)) * 1e6
    return Row(
        insertion=insertion,
        rtf=run.duration_s / wall,
        rtf_cpu=run.duration_s / cpu,
        periods=run.ticks,
        robot_s=run.duration_s,
        wall_s=wall,
        cpu_s=cpu,
        tick_median_us=float(np.median(tick)),
        tick_p95_us=float(np.percentile(tick, 95)),
        tick_max_us=float(np.max(tick)),
        sync_median_us=float(np.median(sync)),
        sync_p95_us=float(np.percentile(sync, 95)),
        tick_share=float(np.sum(tick) * 1e-6 / wall),
        status=run.status.name,
    )


def teaching_episode(seed: int, size: tuple[int, int]) -> dict[str, Any]:
    """Teach once by IBVS following with the camera at ``size``; robot time per wall second."""
    from tendtree.experiments.teach_sim import teach_in_sim

    cfg = CellConfig(seed=seed, camera=CameraConfig(width=size[0], height=size[1]))
    c0, t0 = time.process_time(), time.perf_counter()
    res = teach_in_sim(cfg, "ibvs", namespace="/episode_speed/teach")
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    clear_namespace("/episode_speed/teach")
    return {
        "camera": f"{size[0]}x{size[1]}",
        "rtf": res.run.duration_s / wall,
        "rtf_cpu": res.run.duration_s / cpu,
        "robot_s": res.run.duration_s,
        "wall_s": wall,
        "cpu_s": cpu,
        "status": res.run.status.name,
    }


def table(rows: list[Row]) -> str:
    lines = [
        f"{'insertion':<10} {'x real time':>11} {'x CPU':>6} {'periods':>8} {'tick med':>9} "
        f"{'tick p95':>9} {'tick max':>9} {'sync med':>9} {'sync p95':>9} "
        f"{'tick share':>10}  status"
    ]
    for r in rows:
        lines.append(
            f"{r.insertion:<10} {r.rtf:>11.1f} {r.rtf_cpu:>6.1f} {r.periods:>8d} "
            f"{r.tick_median_us:>7.0f}µs {r.tick_p95_us:>7.0f}µs {r.tick_max_us:>7.0f}µs "
            f"{r.sync_median_us:>7.0f}µs "
            f"{r.sync_p95_us:>7.0f}µs {r.tick_share:>10.0%}  {r.status}"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument(
        "--insertion", default="none,spiral,rrrl", help="comma-separated leaves ('' for none)"
    )
    ap.add_argument("--seed", type=int, default=0, help="cell seed")
    ap.add_argument("--offset-mm", default="0,0", help="holder displacement x,y [mm]")
    ap.add_argument("--teaching", action="store_true", help="add a teaching episode")
    ap.add_argument("--camera", default="640x480", help="teaching camera WxH")
    ap.add_argument("--profile", action="store_true", help="cProfile one more episode per leaf")
    ap.add_argument("--json", metavar="F", help="write the rows as JSON")
    ap.add_argument("--no-pin", action="store_true", help="do not pin the process to one CPU")
    ap.add_argument("--cell", metavar="F", help="tending cell configuration TOML (default cell)")
    args = ap.parse_args(argv)
    cpus = pin_to_one_cpu(not args.no_pin)
    ox, oy = (float(v) for v in args.offset_mm.split(","))
    cell_cfg = _cell_cfg(args.seed, (ox, oy), CellConfig.load(args.cell) if args.cell else None)
    rows: list[Row] = []
    report = ""
    for name in [n for n in args.insertion.split(",") if n]:
        rows.append(tending_episode(name, cell_cfg))
        print(f"  {name:<8} {rows[-1].rtf:6.1f}x ({rows[-1].rtf_cpu:.1f}x CPU)", file=sys.stderr)
        if args.profile:
            prof = cProfile.Profile()
            r = tending_episode(name, cell_cfg, prof)
            report += profile_report(prof, f"tending with {name}, {r.periods} periods")
    teach = None
    if args.teaching:
        w, h = (int(v) for v in args.camera.lower().split("x"))
        teach = teaching_episode(args.seed, (w, h))
    print(
        f"Episode speed, seed {args.seed}, holder offset ({ox:g}, {oy:g}) mm, CPUs {cpus}, "
        f"{load_text()}; goals {GOAL_RTF:g}x, median tick <= {GOAL_TICK_US:g} µs"
    )
    print(table(rows))
    if teach is not None:
        print(
            f"teaching (ibvs, {teach['camera']}): {teach['rtf']:.2f}x real time "
            f"({teach['rtf_cpu']:.2f}x CPU), {teach['robot_s']:.1f} s robot time in "
            f"{teach['wall_s']:.1f} s ({teach['cpu_s']:.1f} s CPU), {teach['status']}"
        )
    if report:
        print(report)
    write_rows(args.json, [asdict(r) for r in rows], cpus, teaching=teach, goal_rtf=GOAL_RTF)
    return 0


if __name__ == "__main__":
    sys.exit(main())
