"""One tending episode in a fresh simulated cell, judged by the cell's ground truth.

The tree is :func:`tendtree.trees.tending.tending_tree`, unchanged; only the robot (a
:class:`~tendtree.sim.sim_robot.SimRobot`) and the judge are simulated. Success is what a person
at the cell would check: the part is in the bore (its axis within :data:`IN_BORE_M` of the
bore's), seated at least ``success_fraction`` of the bore depth, and released.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import py_trees

from tendtree.behaviours import keys
from tendtree.behaviours.insertion import InsertionConfig
from tendtree.behaviours.namespace import clear_namespace
from tendtree.sim.cell import SimCell
from tendtree.sim.config import CellConfig
from tendtree.sim.sim_robot import SimRobot
from tendtree.skills.taught_skill import TaughtSkill
from tendtree.trees.runner import RunResult, TickHook, run_tree
from tendtree.trees.structure import SLOT_ATTR
from tendtree.trees.tending import TendingConfig, tending_tree

#: Ground truth: a part whose bottom centre is this close to the bore axis is in the bore [m]
#: (the bore's radial clearance is 0.25 mm; a part beside the holder is centimetres away).
IN_BORE_M = 1e-3


def judge(
    seated_depth_m: float, offset_from_bore_m: float, released: bool, min_depth_m: float
) -> bool:
    """The ground-truth verdict of a tending episode (see the module docstring)."""
    return bool(seated_depth_m >= min_depth_m and offset_from_bore_m < IN_BORE_M and released)


def trial_fields(
    run: RunResult, cell_cfg: CellConfig, insertion: str | py_trees.behaviour.Behaviour
) -> dict[str, Any]:
    """The fields of a :class:`TrialResult` that the run and the cell's configuration give
    (the same for every backend): the tree's verdict, the insertion's record, the displacement."""
    bb = run.blackboard
    ins = bb.get(keys.INSERTION) or {}
    return {
        "tree_success": run.success,
        "reason": run.reason,
        "insertion": insertion_name(insertion),
        "max_wrist_force_n": float(ins.get("max_wrench_n", float("nan"))),
        "insert_time_s": float(ins.get("time_s", float("nan"))),
        "episode_time_s": run.duration_s,
        "guard_tripped": str(bb.get(keys.GUARD_TRIPPED, "") or ""),
        "offset_mm": (
            float(cell_cfg.base_error.offset_mm[0]),
            float(cell_cfg.base_error.offset_mm[1]),
        ),
        "seed": int(cell_cfg.seed),
        "replay": dict(bb.get(keys.REPLAY) or {}),
    }


def insertion_name(insertion: str | py_trees.behaviour.Behaviour) -> str:
    """The registry name of an insertion given by name or as a leaf (its class for a leaf that
    is not registered)."""
    if isinstance(insertion, str):
        return insertion
    return getattr(insertion, "leaf_name", "") or type(insertion).__name__


@dataclass
class TrialResult:
    """One tending episode in the simulated cell, judged by ground truth.

    Attributes:
        success: the part is in the bore (its axis within 1 mm of the bore's), seated at
            least ``success_fraction`` of the bore depth (ground truth), and released.
        seated_depth_m: true depth of the part's bottom below the holder's top [m].
        released: the suction is off and the cup holds nothing.
        tree_success: the tree itself reported success.
        reason: the tree's failure reason ("" on success).
        insertion: the insertion leaf's name.
        max_holder_force_n: largest filtered holder-side contact force [N] (the paper's metric).
        max_wrist_force_n: largest wrist force reading during the insertion [N].
        insert_time_s: duration of the insertion leaf [s] (robot clock), NaN if not reached.
        episode_time_s: robot-clock duration of the episode [s].
        guard_tripped: the force guard's reason, "" when it did not trip.
        offset_mm: the holder's displacement from its believed position (x, y) [mm].
        seed: the cell's seed.
        replay: the replay statistics (see :mod:`tendtree.behaviours.replay_trajectory`).
        force_t: time since the insertion started of the force samples (K,) [s].
        force_n: holder-side force samples (K,) [N] from the insertion's start to the end.
        ticks: ticks the tree ran (-1: not counted).

    A TrialResult also reads as a run result (``status``, ``ticks``, ``duration_s``,
    ``reason``), so an episode log can be closed with it.
    """

    success: bool
    seated_depth_m: float
    released: bool
    tree_success: bool
    reason: str
    insertion: str
    max_holder_force_n: float
    max_wrist_force_n: float
    insert_time_s: float
    episode_time_s: float
    guard_tripped: str
    offset_mm: tuple[float, float]
    seed: int
    replay: dict[str, float] = field(default_factory=dict)
    force_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    force_n: np.ndarray = field(default_factory=lambda: np.zeros(0))
    ticks: int = -1

    @property
    def status(self) -> py_trees.common.Status:
        """The tree's verdict (a timeout counts as FAILURE)."""
        return (
            py_trees.common.Status.SUCCESS if self.tree_success else py_trees.common.Status.FAILURE
        )

    @property
    def duration_s(self) -> float:
        """Robot-clock duration of the episode [s]."""
        return self.episode_time_s

    def summary(self) -> dict[str, Any]:
        """JSON-native fields (no force curve)."""
        d = dataclasses.asdict(self)
        d.pop("force_t")
        d.pop("force_n")
        return d


def tend_in_sim(
    skill: TaughtSkill,
    cell_cfg: CellConfig,
    insertion: str | py_trees.behaviour.Behaviour = "rrrl",
    *,
    namespace: str = "/tend",
    timeout_s: float = 120.0,
    force_every: int = 5,
    post_tick: Sequence[TickHook] = (),
    **cfgs: Any,
) -> TrialResult:
    """Tend once in a fresh simulated cell built from ``cell_cfg``.

    The bore depth of the insertion leaf comes from the cell unless ``config`` or ``insert``
    is given. Each call uses its own cell and blackboard namespace (unset afterwards).

    Args:
        skill: the taught skill.
        cell_cfg: the cell (``base_error.offset_mm`` displaces the holder, unknown to the robot).
        insertion: insertion leaf name or leaf (built with ``namespace``).
        namespace: blackboard namespace of this episode.
        timeout_s: robot-clock budget of the episode [s].
        force_every: keep one holder-force sample per this many control periods.
        post_tick: observers (episode log, video, viewer), called after every tick, after the
            force sampling of the same tick.
        **cfgs: options of :func:`tending_tree`.
    """
    cell = SimCell(cell_cfg)
    robot = SimRobot(cell)
    depth = cell.geometry.bore_depth
    if "config" not in cfgs and "insert" not in cfgs:
        cfgs["insert"] = InsertionConfig(bore_depth_m=depth)
    cfg = cfgs.pop("config", None) or TendingConfig.from_kwargs(**cfgs)
    root = tending_tree(skill, insertion, namespace=namespace, config=cfg)
    first_leaf = next(
        n for n in root.iterate() if getattr(n, SLOT_ATTR, None) == "insertion"
    )  # a chain's first search: its start is the insertion's start
    samples: list[tuple[float, float]] = []
    ticks = [0]
    first_start: list[float] = []

    def sample_force(_tree: py_trees.trees.BehaviourTree, r: SimRobot) -> None:
        ticks[0] += 1
        if ticks[0] % force_every == 0:
            samples.append((r.time, cell.holder_force()))
        if not first_start and first_leaf.status is not py_trees.common.Status.INVALID:
            first_start.append(getattr(first_leaf, "t_start", r.time))

    try:
        run = run_tree(
            root,
            robot,
            timeout_s=timeout_s,
            namespace=namespace,
            post_tick=[sample_force, *post_tick],
        )
    finally:
        clear_namespace(namespace)
        robot.close()
    ins = run.blackboard.get(keys.INSERTION) or {}
    seated = cell.seated_depth()
    min_depth = cfg.insert.success_fraction * depth
    released = not robot.suction_on() and not robot.suction_sealed()
    t_ins0 = first_start[0] if first_start else ins.get("t_start")
    arr = np.array(samples) if samples else np.zeros((0, 2))
    if t_ins0 is not None and len(arr):
        sel = arr[:, 0] >= t_ins0
        force_t, force_n = arr[sel, 0] - t_ins0, arr[sel, 1]
    else:
        force_t, force_n = np.zeros(0), np.zeros(0)
    fields = trial_fields(run, cell_cfg, insertion)
    if first_start and "t_end" in ins:  # from the first search's start (a chain: to the last's end)
        fields["insert_time_s"] = float(ins["t_end"]) - first_start[0]
    return TrialResult(
        **fields,
        success=judge(seated, cell.part_offset_from_bore(), released, min_depth),
        seated_depth_m=seated,
        released=released,
        max_holder_force_n=float(cell.max_holder_force),
        force_t=force_t,
        force_n=force_n,
        ticks=run.ticks,
    )
