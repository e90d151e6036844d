"""MuJoCo's collision and solver settings in contact: the cost of a step, and whether it is exact.

States of an RRRL search (an :class:`~tendtree.sim.insertion_env.InsertionEnv` episode with
random actions, the part in the chamfer and the bore) are snapshot; from each, ``--steps``
``mj_step`` calls run with the cell's settings and with one setting changed at a time. A
setting is *exact* when every snapshot ends with the same qpos, qvel and sensor values, bit for
bit, as with the cell's settings; only an exact setting could be adopted without changing any
result. The table gives µs per step (``perf_counter`` around ``mj_step``), contacts per step
and the sha1 of the end states.

``--part-sides 48,24`` adds the opt-in coarser part meshes (``PartConfig.mesh_sides``, not
exact: another part): for each, mj_step in the snapshots of its own search (same seed and
actions) and the real-time factor of ``benchmarks/sim_speed.py``'s contact scenario (force mode
pressing the seated part with 10 N, ``--seconds`` of it). This script prints, it never asserts.

Usage::

    python benchmarks/contact_options.py [--seed 5] [--decisions 12] [--steps 100]
        [--part-sides 48,24,16 [--only-part-sides]] [--seconds 2]
"""

from __future__ import annotations

import argparse
import copy
import hashlib
import os
import time
from collections.abc import Callable
from dataclasses import dataclass

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from sim_speed import _contact_setup, measure  # noqa: E402
from speed_report import load_text  # noqa: E402

from tendtree.sim.cell import SimCell  # noqa: E402
from tendtree.sim.config import CellConfig, PartConfig  # noqa: E402
from tendtree.sim.insertion_env import InsertionEnv  # noqa: E402
from tendtree.sim.sim_robot import SimRobot  # noqa: E402


@dataclass(frozen=True)
class Snapshot:
    data: mujoco.MjData
    contype: np.ndarray  # (ngeom,) the bore pieces' collision bits at that period
    conaffinity: np.ndarray


def snapshots(
    seed: int, decisions: int, cell: CellConfig | None = None
) -> tuple[mujoco.MjModel, list[Snapshot]]:
    """States after each decision of a search with random actions."""
    env = InsertionEnv(cell)
    env.reset(seed=seed)
    assert env.robot is not None
    m, d = env.robot.cell.model, env.robot.cell.data
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(decisions):
        _, _, terminated, truncated, _ = env.step(int(rng.integers(env.action_space.n)))
        out.append(Snapshot(copy.copy(d), m.geom_contype.copy(), m.geom_conaffinity.copy()))
        if terminated or truncated:
            break
    return m, out


def run(
    m: mujoco.MjModel, snaps: list[Snapshot], steps: int, change: Callable[[], Callable[[], None]]
) -> tuple[float, float, str]:
    """(µs per step, contacts per step, sha1 of the end states) with ``change`` applied
    (it returns the function that undoes it)."""
    h = hashlib.sha1()
    spent, contacts = 0.0, 0
    for s in snaps:
        m.geom_contype[:] = s.contype
        m.geom_conaffinity[:] = s.conaffinity
        d = copy.copy(s.data)
        undo = change()
        try:
            for _ in range(steps):
                t0 = time.perf_counter()
                mujoco.mj_step(m, d)
                spent += time.perf_counter() - t0
                contacts += d.ncon
        finally:
            undo()
        for a in (d.qpos, d.qvel, d.sensordata):
            h.update(a.tobytes())
    n = steps * len(snaps)
    return spent / n * 1e6, contacts / n, h.hexdigest()[:12]


def _set(obj: object, name: str, value: object) -> Callable[[], Callable[[], None]]:
    def change() -> Callable[[], None]:
        old = getattr(obj, name)
        setattr(obj, name, value)
        return lambda: setattr(obj, name, old)

    return change


def _disable(opt: mujoco.MjOption, bit: mujoco.mjtDisableBit) -> Callable[[], Callable[[], None]]:
    def change() -> Callable[[], None]:
        old = opt.disableflags
        opt.disableflags = old | int(bit)
        return lambda: setattr(opt, "disableflags", old)

    return change


def _no_hull_graph(m: mujoco.MjModel) -> Callable[[], Callable[[], None]]:
    def change() -> Callable[[], None]:
        old = m.mesh_graphadr.copy()
        m.mesh_graphadr[:] = -1  # support points by scanning every vertex
        return lambda: m.mesh_graphadr.__setitem__(slice(None), old)

    return change


def contact_rtf(cell: CellConfig, seconds: float) -> float:
    """Real-time factor of sim_speed.py's contact scenario in ``cell``."""
    robot = SimRobot(SimCell(cell))
    try:
        wall, _ = measure(robot, _contact_setup(robot), seconds, camera=False)
        return seconds / wall
    finally:
        robot.close()


def part_mesh_rows(args: argparse.Namespace) -> None:
    """mj_step in contact and the contact scenario's real-time factor per part mesh."""
    print(f"\npart mesh sides (PartConfig.mesh_sides), {load_text()}")
    print(f"{'sides':>5} {'us/step':>8} {'contacts':>9} {'contact x real time':>20}")
    for n in (int(x) for x in args.part_sides.split(",")):
        cell = CellConfig(part=PartConfig(mesh_sides=n))
        m, snaps = snapshots(args.seed, args.decisions, cell)
        us, ncon, _ = run(m, snaps, args.steps, lambda: lambda: None)
        print(f"{n:>5} {us:>8.1f} {ncon:>9.1f} {contact_rtf(cell, args.seconds):>20.1f}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seed", type=int, default=5, help="episode seed")
    ap.add_argument("--decisions", type=int, default=12, help="snapshots (one per decision)")
    ap.add_argument("--steps", type=int, default=100, help="mj_step calls from each snapshot")
    ap.add_argument("--part-sides", help="part mesh sides to compare, e.g. 48,24,16")
    ap.add_argument("--seconds", type=float, default=2.0, help="contact scenario length [s]")
    ap.add_argument("--only-part-sides", action="store_true", help="skip the settings table")
    args = ap.parse_args(argv)
    if args.only_part_sides and not args.part_sides:
        ap.error("--only-part-sides needs --part-sides, e.g. --part-sides 48,24")
    if args.part_sides and args.only_part_sides:
        part_mesh_rows(args)
        return 0
    m, snaps = snapshots(args.seed, args.decisions)
    o = m.opt
    settings: list[tuple[str, Callable[[], Callable[[], None]]]] = [
        ("the cell's settings", lambda: lambda: None),
        (f"ccd_iterations {o.ccd_iterations} -> 20", _set(o, "ccd_iterations", 20)),
        (f"ccd_tolerance {o.ccd_tolerance:g} -> 1e-3", _set(o, "ccd_tolerance", 1e-3)),
        ("jacobian dense", _set(o, "jacobian", mujoco.mjtJacobian.mjJAC_DENSE)),
        ("island discovery off", _disable(o, mujoco.mjtDisableBit.mjDSBL_ISLAND)),
        ("warm start off", _disable(o, mujoco.mjtDisableBit.mjDSBL_WARMSTART)),
        ("midphase off", _disable(o, mujoco.mjtDisableBit.mjDSBL_MIDPHASE)),
        ("mesh hull graph off", _no_hull_graph(m)),
        ("multiccd off", _disable(o, mujoco.mjtDisableBit.mjDSBL_MULTICCD)),
        ("nativeccd off", _disable(o, mujoco.mjtDisableBit.mjDSBL_NATIVECCD)),
    ]
    print(
        f"mj_step in contact, MuJoCo {mujoco.__version__}, {len(snaps)} snapshots x "
        f"{args.steps} steps, {load_text()}"
    )
    print(f"{'setting':<28} {'us/step':>8} {'contacts':>9}  {'end states':<12} exact")
    reference = ""
    for label, change in settings:
        us, ncon, digest = run(m, snaps, args.steps, change)
        reference = reference or digest
        exact = "yes" if digest == reference else "no"
        print(f"{label:<28} {us:>8.1f} {ncon:>9.1f}  {digest:<12} {exact}")
    if args.part_sides:
        part_mesh_rows(args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
