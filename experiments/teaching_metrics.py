"""The figures of merit of one teaching run, the same for every teaching method and backend.

:func:`teaching_metrics` is the one definition behind ``tendtree teach``, Table I
(:mod:`tendtree.experiments.table1`), the bench's teaching step and the runs through ur_rtde
(:mod:`tendtree.experiments.ur_e2e`). Keys:

=============================  ===================================================================
``success``, ``reason``        the tree's verdict and failure reason
``run_time_s``                 robot-clock duration of the whole teaching tree [s]
``teach_time_s``               the time the person spends moving the part from the DGP to the DFP:
                               the span of the recorded trajectory, which is recorded exactly
                               while the teaching leaf (IBVS following, pendant jogging,
                               hand-guiding) runs [s] (the paper's Table I time)
``samples``                    recorded trajectory samples
``within_limits``              every recorded configuration within the joint limits
``collision_free``             every :data:`COLLISION_STRIDE`-th recorded configuration free of
                               collisions with the cell's obstacles
``min_obstacle_distance_m``    smallest robot-obstacle distance over the same samples [m]
``dfp_error_mm``, ``_deg``     the taught DFP against the TCP pose that seats the part as grasped
                               at the DGP (``seated_part · inv(part_at_pick) · DGP``) [mm, deg]
``dfp_error_xyz_mm``           its components in the base frame (z < 0: the taught pose is too
                               deep, the cup was pressed) [mm]
``dfp_error_vs_part_mm``,      the DFP against the pose that holds the part where it lies after
``dfp_error_vs_part_deg``      teaching (what the teaching measured, before any seating) [mm, deg]
``ibvs_final_error_px``        RMS distance of RF2's marker corners from RF1's [px] (IBVS only)
``ibvs_max_error_px``          largest IBVS feature error while following [px] (IBVS only)
``ibvs_p95_error_px``          95th percentile of the IBVS feature error over the frames while
                               following [px] (IBVS only)
``feedback``                   ``[t, message]`` of what the follower told the person (slow
                               down, lost the part, resumed, yielding) (IBVS only)
``max_wrist_reading_n``        largest wrist F/T force while the teaching leaf runs [N] (includes
                               the tool's inertia)
``max_robot_contact_force_n``  largest contact force on the robot's links and tool while the
                               teaching leaf runs [N] (ground truth; NaN where not measured)
``max_holder_force_n``         largest holder-side contact force over the whole run [N]
``max_contact_force_n``        the larger of the two contact forces: Table I's force [N]
``skill_dir``                  where the skill was saved (when it was)
=============================  ===================================================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from tendtree.behaviours import keys
from tendtree.skills.kinematics import Kinematics
from tendtree.skills.taught_skill import TaughtSkill
from tendtree.skills.transforms import inv_T, pose_error
from tendtree.trees.runner import RunResult

#: Every this many recorded samples are checked for collisions and obstacle distance.
COLLISION_STRIDE = 10


@dataclass(frozen=True)
class TeachingTruth:
    """What the cell knows about a teaching run (ground truth).

    Attributes:
        part_at_pick: the part's pose before teaching (4, 4), base frame.
        part_after: the part's pose after teaching (4, 4).
        seated_part: the part's pose when seated in the holder (4, 4).
        max_wrist_reading_n: largest wrist force while the teaching leaf ran [N].
        max_robot_contact_force_n: largest robot contact force while it ran [N] (NaN: unknown).
        max_holder_force_n: largest holder-side contact force over the run [N].
    """

    part_at_pick: np.ndarray
    part_after: np.ndarray
    seated_part: np.ndarray
    max_wrist_reading_n: float
    max_robot_contact_force_n: float
    max_holder_force_n: float


def _dfp_error(
    skill: TaughtSkill, part_T_tcp: np.ndarray, part: np.ndarray
) -> tuple[float, float, np.ndarray]:
    true_dfp = part @ part_T_tcp
    dp, da = pose_error(skill.base_T_dfp, true_dfp)
    return dp * 1e3, float(np.degrees(da)), true_dfp


def teaching_metrics(
    run: RunResult, skill: TaughtSkill | None, truth: TeachingTruth, kinematics: Kinematics
) -> dict[str, Any]:
    """The figures of the module docstring for one run (``skill`` None: the run failed)."""
    contact = truth.max_robot_contact_force_n
    m: dict[str, Any] = {
        "success": run.success and skill is not None,
        "reason": run.reason,
        "run_time_s": run.duration_s,
        "max_wrist_reading_n": truth.max_wrist_reading_n,
        "max_robot_contact_force_n": contact,
        "max_holder_force_n": truth.max_holder_force_n,
        "max_contact_force_n": (
            truth.max_holder_force_n
            if math.isnan(contact)
            else max(contact, truth.max_holder_force_n)
        ),
    }
    hist = run.blackboard.get(keys.IBVS_HISTORY)
    if hist:
        m["ibvs_final_error_px"] = float(hist[-1][1])
        m["ibvs_max_error_px"] = float(max(h[1] for h in hist))
        m["ibvs_p95_error_px"] = float(np.percentile([h[1] for h in hist], 95.0))
        m["feedback"] = [
            [float(t), str(msg)] for t, msg in run.blackboard.get(keys.IBVS_EVENTS) or []
        ]
    if skill is None:
        return m
    part_T_tcp = inv_T(truth.part_at_pick) @ skill.base_T_dgp  # the grasp, carried by the part
    seated_mm, seated_deg, seated_dfp = _dfp_error(skill, part_T_tcp, truth.seated_part)
    part_mm, part_deg, _ = _dfp_error(skill, part_T_tcp, truth.part_after)
    traj = skill.trajectory
    checked = traj.q[::COLLISION_STRIDE]
    m |= {
        "teach_time_s": float(traj.t[-1] - traj.t[0]),
        "samples": int(len(traj.t)),
        "within_limits": bool(all(kinematics.within_limits(q) for q in traj.q)),
        "collision_free": bool(all(not kinematics.in_collision(q) for q in checked)),
        "min_obstacle_distance_m": float(min(kinematics.min_distance(q)[0] for q in checked)),
        "dfp_error_mm": seated_mm,
        "dfp_error_deg": seated_deg,
        "dfp_error_xyz_mm": ((skill.base_T_dfp[:3, 3] - seated_dfp[:3, 3]) * 1e3).tolist(),
        "dfp_error_vs_part_mm": part_mm,
        "dfp_error_vs_part_deg": part_deg,
    }
    if hist:
        m["ibvs_final_error_px"] = float(
            np.sqrt(np.mean(np.sum((skill.rf2_corners - skill.rf1_corners) ** 2, axis=1)))
        )
    if run.blackboard.get(keys.SKILL_DIR):
        m["skill_dir"] = str(run.blackboard[keys.SKILL_DIR])
    return m
