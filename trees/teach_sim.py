"""Teaching in the simulated cell: run the teaching tree with the simulated demonstrator and
measure it against the cell's ground truth."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import py_trees

from tendtree.behaviours import keys
from tendtree.behaviours.base import DEFAULT_NAMESPACE
from tendtree.sim.cell import SimCell
from tendtree.sim.config import CellConfig
from tendtree.sim.operator import SimOperator
from tendtree.sim.sim_robot import SimRobot
from tendtree.skills.taught_skill import TaughtSkill
from tendtree.skills.transforms import inv_T, pose_error
from tendtree.trees.runner import RunResult, run_tree
from tendtree.trees.teaching import TeachingConfig, marker_of_cell, teaching_tree


@dataclass
class TeachResult:
    """A teaching run: the skill (None on failure), the run, and the measured figures."""

    run: RunResult
    skill: TaughtSkill | None
    metrics: dict[str, Any] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.run.success and self.skill is not None


def cell_summary(cfg: CellConfig) -> dict[str, Any]:
    """The cell parameters a taught skill records (JSON-native)."""
    return cfg.to_dict()


def teach_in_sim(
    cell_cfg: CellConfig,
    *,
    out_dir: str | Path | None = None,
    config: TeachingConfig | None = None,
    namespace: str = DEFAULT_NAMESPACE,
    timeout_s: float = 240.0,
    occlude: tuple[float, float] | None = None,
    on_tick: Callable[[py_trees.trees.BehaviourTree, SimRobot], None] | None = None,
    robot: SimRobot | None = None,
    tree: py_trees.behaviour.Behaviour | None = None,
) -> TeachResult:
    """Teach the cell's task in simulation.

    Args:
        cell_cfg: the cell.
        out_dir: save the taught skill there (atomically).
        config: teaching parameters.
        occlude: (start, duration) [s after the demonstration starts] during which the marker is
            hidden from the camera (to exercise the lost-features path).
        on_tick: extra per-tick callback (progress, logs).
        robot: an existing simulated robot to teach with (default: a new cell).
        tree: a teaching tree to run instead of the default one (teaching baselines).
    """
    robot = robot or SimRobot(SimCell(cell_cfg))
    cell = robot.cell
    operator = SimOperator(cell)
    root = tree or teaching_tree(
        marker_of_cell(cell_cfg),
        config=config,
        out_dir=out_dir,
        metadata={"cell": cell_summary(cell_cfg)},
        namespace=namespace,
    )
    part_at_pick = cell.part_pose()
    track = {"wrist_max": 0.0, "robot_contact_max": 0.0, "demo_t0": None}

    def tick(tree: py_trees.trees.BehaviourTree, r: SimRobot) -> None:
        f = float(np.linalg.norm(r.wrench()[:3]))
        if cell.demonstrator is not None and track["demo_t0"] is None:
            track["demo_t0"] = cell.time
        track["wrist_max"] = max(track["wrist_max"], f)
        track["robot_contact_max"] = max(track["robot_contact_max"], cell.robot_contact_force())
        if occlude is not None and track["demo_t0"] is not None:
            t = cell.time - track["demo_t0"]
            cell.set_marker_visible(not (occlude[0] <= t < occlude[0] + occlude[1]))
        if on_tick is not None:
            on_tick(tree, r)

    robot.zero_ft()
    cell.max_holder_force = 0.0
    run = run_tree(
        root,
        robot,
        timeout_s=timeout_s,
        namespace=namespace,
        setup_kwargs={"operator": operator},
        on_tick=tick,
    )
    cell.set_marker_visible(True)
    skill = run.blackboard.get(keys.TAUGHT_SKILL) if run.success else None
    metrics: dict[str, Any] = {
        "success": run.success,
        "reason": run.reason,
        "run_time_s": run.duration_s,
        "max_wrist_reading_n": track["wrist_max"],
        "max_robot_contact_force_n": track["robot_contact_max"],
        "max_holder_force_n": cell.max_holder_force,
    }
    # contact force: what the robot's links/tool touch (ground truth) and what the holder feels;
    # the wrist reading also holds the tool's inertial forces while it accelerates
    metrics["max_contact_force_n"] = max(track["robot_contact_max"], cell.max_holder_force)
    hist = run.blackboard.get(keys.IBVS_HISTORY)
    if hist:
        metrics["ibvs_final_error_px"] = float(hist[-1][1])
    if skill is not None:
        # ground truth: the TCP pose that holds the part (grasped at the DGP) where it lies now
        part_T_dgp = inv_T(part_at_pick) @ skill.base_T_dgp
        true_dfp = cell.part_pose() @ part_T_dgp
        dp, da = pose_error(skill.base_T_dfp, true_dfp)
        traj = skill.trajectory
        kin = robot.kinematics
        metrics |= {
            "teach_time_s": float(skill.timestamps["rf2"] - skill.timestamps["rf1"]),
            "demonstration_s": float(traj.t[-1] - traj.t[0]),
            "dfp_error_mm": dp * 1e3,
            "dfp_error_deg": float(np.degrees(da)),
            "dfp_error_xyz_mm": ((skill.base_T_dfp[:3, 3] - true_dfp[:3, 3]) * 1e3).tolist(),
            "ibvs_final_error_px": float(
                np.sqrt(np.mean(np.sum((skill.rf2_corners - skill.rf1_corners) ** 2, axis=1)))
            ),
            "samples": int(len(traj.t)),
            "collision_free": bool(all(not kin.in_collision(q) for q in traj.q[::10])),
            "within_limits": bool(all(kin.within_limits(q) for q in traj.q)),
            "min_obstacle_distance_m": float(min(kin.min_distance(q)[0] for q in traj.q[::25])),
        }
        if run.blackboard.get(keys.SKILL_DIR):
            metrics["skill_dir"] = run.blackboard[keys.SKILL_DIR]
    return TeachResult(run, skill, metrics)
