"""Seeded trials of the extraction and placing subtrees in the simulated cell, judged by ground
truth (the figures of ``benchmarks/extract_place.py`` and the tests).

*Extraction*: the part sits seated in the holder, which is displaced 2-4 mm in a random
direction from where the robot believes it; the robot starts 5 cm above the part and knows its
grasp pose to within a seeded error (1 mm per axis, 1 sigma: an insertion's estimate). The
subtree picks it again, pulls it out in force mode and lifts it. Success: the part is held
and its bottom is above the holder's top. ``jam=True`` clamps the part in the bore (a seized
part): the extraction must fail with its reason and leave the robot still.

*Placing*: the part is picked from the pick place at its taught grasp and set down at a target
on the table beside it; the believed surface is where the table is. Success: released, upright,
standing within 3 mm of the target (ground truth), and ``PART_GRASP`` (the estimate) within 1 mm
of the grasp of the part where it stands, as it was held (the taught grasp relative to the
part).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import py_trees

from tendtree.behaviours import keys
from tendtree.behaviours.namespace import tag_namespace
from tendtree.experiments.ground_truth import ON_SLOT_M, UPRIGHT_DEG
from tendtree.sim.cell import SimCell
from tendtree.sim.config import BaseErrorConfig, CellConfig
from tendtree.sim.sim_robot import SimRobot
from tendtree.skills.kinematics import Kinematics
from tendtree.skills.transforms import make_T
from tendtree.trees import building_blocks as bb
from tendtree.trees.runner import run_tree

NAMESPACE = "/extract_place"


@dataclass
class SubtreeTrial:
    """One trial: the ground truth's verdict, the tree's, the forces and what went wrong."""

    seed: int
    success: bool
    tree_success: bool
    reason: str
    max_wrist_force_n: float
    max_holder_force_n: float
    estimate_error_m: float
    still_after_m: float
    time_s: float

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _offset(seed: int) -> tuple[float, float]:
    rng = np.random.default_rng(20_000 + seed)
    r, a = rng.uniform(2.0, 4.0), rng.uniform(0.0, 2 * math.pi)
    return (float(r * math.cos(a)), float(r * math.sin(a)))


def _start_above(cell: SimCell, grasp: np.ndarray, height_m: float = 0.05) -> SimRobot:
    """Reset the cell with the TCP ``height_m`` above ``grasp`` and give it a robot."""
    kin = Kinematics(cell.geometry.flange_T_tcp)
    q = kin.ik(grasp @ make_T(p=[0.0, 0.0, -height_m]), cell.joint_positions())
    cell.reset(q)
    return SimRobot(cell)


def _still_after(robot: SimRobot, periods: int = 150) -> float:
    """How far the TCP moves in ``periods`` control periods after the run [m]."""
    p0 = robot.tcp_pose()[:3, 3]
    for _ in range(periods):
        robot.sync()
    return float(np.linalg.norm(robot.tcp_pose()[:3, 3] - p0))


def extraction_trial(seed: int, *, jam: bool = False) -> SubtreeTrial:
    """One extraction (see the module docstring)."""
    cfg = CellConfig(seed=seed, base_error=BaseErrorConfig(offset_mm=_offset(seed)))
    cell = SimCell(cfg)
    seated = cell.seated_part_pose()
    cell.put_part(seated @ make_T(p=[0.0, 0.0, 1e-4]))
    for _ in range(50):
        cell.step()
    grasp_true = cell.grasp_pose_true()
    err = np.random.default_rng(30_000 + seed).normal(0.0, 1e-3, 2)
    estimate = grasp_true @ make_T(p=[err[0], err[1], 0.0])
    robot = _start_above(cell, estimate)
    cell.put_part(seated @ make_T(p=[0.0, 0.0, 1e-4]))  # the reset put it at the pick place
    for _ in range(50):
        cell.step()
    if jam:
        cell.clamp_part(True)
    cell.max_holder_force = 0.0
    tree = tag_namespace(
        py_trees.composites.Sequence(
            "Extraction trial",
            memory=True,
            children=[
                bb.set_pose(keys.PART_GRASP, estimate, namespace=NAMESPACE),
                bb.extract_part(namespace=NAMESPACE),
            ],
        ),
        NAMESPACE,
    )
    try:
        run = run_tree(tree, robot, timeout_s=30.0)
        still = _still_after(robot)
        rec = run.blackboard.get(keys.EXTRACTION) or {}
        out = robot.suction_sealed() and cell.seated_depth() < 0.0
        return SubtreeTrial(
            seed=seed,
            success=bool(out),
            tree_success=run.success,
            reason=run.reason,
            max_wrist_force_n=float(rec.get("max_wrench_n", float("nan"))),
            max_holder_force_n=float(cell.max_holder_force),
            estimate_error_m=float(np.hypot(*err)),
            still_after_m=still,
            time_s=run.duration_s,
        )
    finally:
        robot.close()


def placing_trial(seed: int) -> SubtreeTrial:
    """One placing (see the module docstring)."""
    cfg = CellConfig(seed=seed)
    cell = SimCell(cfg)
    robot = SimRobot(cell)
    dgp = cell.grasp_pose_taught()
    rng = np.random.default_rng(40_000 + seed)
    pick = cell.part_pose()
    # a target on the table 8-12 cm from the pick place toward the base, turned up to 30°
    a = rng.uniform(-0.5, 0.5)
    d = rng.uniform(0.08, 0.12)
    target_part = make_T(
        pick[:3, :3], pick[:3, 3] + np.array([-d * math.cos(a), d * math.sin(a), 0.0])
    )
    target = target_part @ np.linalg.inv(pick) @ dgp  # held as picked
    tree = tag_namespace(
        py_trees.composites.Sequence(
            "Placing trial",
            memory=True,
            children=[
                bb.set_pose(keys.BASE_T_DGP, dgp, namespace=NAMESPACE),
                bb.approach_and_pick(namespace=NAMESPACE),
                bb.set_pose(keys.PLACE_TARGET, target, namespace=NAMESPACE),
                bb.place_part(namespace=NAMESPACE),
                bb.release_and_retreat(namespace=NAMESPACE),
            ],
        ),
        NAMESPACE,
    )
    try:
        run = run_tree(tree, robot, timeout_s=30.0)
        still = _still_after(robot)
        P = cell.part_pose()
        dz = float(P[2, 3] - target_part[2, 3])
        lateral = float(np.hypot(*(P[:2, 3] - target_part[:2, 3])))
        tilt = math.degrees(math.acos(min(1.0, float(P[2, 2]))))
        released = not robot.suction_on() and not robot.suction_sealed()
        est = run.blackboard.get(keys.PART_GRASP)
        est_err = (
            float(np.linalg.norm(np.asarray(est)[:3, 3] - (P @ np.linalg.inv(pick) @ dgp)[:3, 3]))
            if est is not None
            else float("nan")
        )
        rec = run.blackboard.get(keys.PLACEMENT) or {}
        ok = released and lateral < ON_SLOT_M and abs(dz) < 1e-3 and tilt < UPRIGHT_DEG
        return SubtreeTrial(
            seed=seed,
            success=bool(ok and est_err < 1e-3),
            tree_success=run.success,
            reason=run.reason,
            max_wrist_force_n=float(rec.get("max_wrench_n", float("nan"))),
            max_holder_force_n=float(cell.max_holder_force),
            estimate_error_m=est_err,
            still_after_m=still,
            time_s=run.duration_s,
        )
    finally:
        robot.close()
