"""The suction cup's lateral compliance measured in the simulated cell, and how well the part's
grasp estimate finds the part after an insertion.

One sample is one tending episode of the oracle skill in a single-station cell whose holder is
turned by ``yaw_deg`` and displaced 2-4 mm (drawn from the seed, unknown to the robot). The
episode's insertion leaf is watched by a post-tick hook:

- on its first tick, with the part hanging straight under the cup at the pre-insertion pose:
  where the part sits in the TCP frame (``tcp_T_part`` as held);
- when it succeeds: the TCP pose, the wrist wrench and the ``PART_GRASP`` the leaf wrote;
- at the end of the episode (part released, settled in the bore): the true re-grasp, the TCP
  pose that picks the part again as it was held. Its offset from the TCP at the success (TCP
  frame) is the cup's deflection the estimate has to undo; with the wrench it is the pair
  :func:`tendtree.skills.part_estimate.fit_lateral_compliance` fits, and its lateral distance
  from ``PART_GRASP`` is the error a re-pick carries to the next station.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import py_trees
from py_trees.common import Status

from tendtree.behaviours import keys
from tendtree.behaviours.insertion import InsertionConfig, InsertionLeaf
from tendtree.experiments.tend_sim import tend_in_sim
from tendtree.sim.cell import SimCell
from tendtree.sim.config import BaseErrorConfig, CellConfig
from tendtree.sim.oracle import oracle_skill
from tendtree.sim.sim_robot import SimRobot
from tendtree.skills.part_estimate import CupCompliance
from tendtree.skills.transforms import inv_T


@dataclass(frozen=True)
class CupSample:
    """One insertion's cup deflection and the grasp estimate's error after it.

    Attributes:
        success: the episode succeeded (by ground truth).
        wrench_tcp: wrist wrench when the insertion succeeded (6,) [N, N·m], TCP frame.
        displacement_tcp: the true re-grasp's offset from the TCP at the success (3,) [m], TCP
            frame (NaN if the insertion never succeeded).
        estimate_error_m: lateral distance between ``PART_GRASP`` and the true re-grasp [m]
            (NaN without a ``PART_GRASP``).
        offset_mm: the holder's displacement (x, y) [mm], base frame; yaw_deg: its yaw [deg].
    """

    success: bool
    wrench_tcp: np.ndarray
    displacement_tcp: np.ndarray
    estimate_error_m: float
    offset_mm: tuple[float, float]
    yaw_deg: float


class _DeflectionProbe:
    """Post-tick hook: the part as held at the insertion's start; TCP, wrench and grasp
    estimate at its success; the part's pose at the last tick."""

    def __init__(self) -> None:
        self.leaf: InsertionLeaf | None = None
        self.held: np.ndarray | None = None
        self.wrench = np.full(6, math.nan)
        self.tcp_at_success: np.ndarray | None = None
        self.grasp: np.ndarray | None = None
        self.part = np.eye(4)

    def __call__(self, tree: py_trees.trees.BehaviourTree, robot: SimRobot) -> None:
        if self.leaf is None:
            self.leaf = next(n for n in tree.root.iterate() if isinstance(n, InsertionLeaf))
        status = self.leaf.status
        self.part = robot.cell.part_pose()
        if self.held is None and status is Status.RUNNING:
            self.held = inv_T(robot.tcp_pose()) @ self.part
        elif self.tcp_at_success is None and status is Status.SUCCESS:
            self.wrench = np.asarray(robot.wrench(), float)
            self.tcp_at_success = robot.tcp_pose()
            self.grasp = np.asarray(self.leaf.bb.get(keys.PART_GRASP), float)


def yawed_cell(
    seed: int, yaw_deg: float, offset_mm: tuple[float, float] = (2.0, 4.0)
) -> CellConfig:
    """The default cell with its holder turned ``yaw_deg`` and displaced by 2-4 mm in a random
    direction (from ``seed``)."""
    rng = np.random.default_rng(20_000 + seed)
    r, a = rng.uniform(*offset_mm), rng.uniform(0.0, 2 * math.pi)
    base = CellConfig(seed=seed)
    return base.replace(
        holder=base.holder.replace(yaw_deg=float(yaw_deg)),
        base_error=BaseErrorConfig(offset_mm=(float(r * math.cos(a)), float(r * math.sin(a)))),
    )


def cup_sample(
    cell_cfg: CellConfig, cup: CupCompliance | None = None, insertion: str = "rrrl"
) -> CupSample:
    """One episode of the module docstring in ``cell_cfg`` (its oracle skill taught with the
    holder where it is believed), the leaf's grasp estimate using ``cup``."""
    believed = cell_cfg.replace(base_error=BaseErrorConfig())
    skill = oracle_skill(SimCell(believed))
    probe = _DeflectionProbe()
    depth = SimCell(believed).geometry.bore_depth
    icfg = InsertionConfig(bore_depth_m=depth, cup=cup or CupCompliance())
    res = tend_in_sim(skill, cell_cfg, insertion, insert=icfg, post_tick=[probe])
    disp = np.full(3, math.nan)
    err = math.nan
    T, grasp = probe.tcp_at_success, probe.grasp
    if probe.held is not None and T is not None and grasp is not None:
        true_grasp = probe.part @ inv_T(probe.held)
        disp = (inv_T(T) @ true_grasp)[:3, 3]
        d = grasp[:3, 3] - true_grasp[:3, 3]
        z = true_grasp[:3, 2]
        err = float(np.linalg.norm(d - (d @ z) * z))
    off = cell_cfg.base_error.offset_mm
    return CupSample(
        success=res.success,
        wrench_tcp=probe.wrench,
        displacement_tcp=disp,
        estimate_error_m=err,
        offset_mm=(float(off[0]), float(off[1])),
        yaw_deg=float(cell_cfg.holder.yaw_deg),
    )
