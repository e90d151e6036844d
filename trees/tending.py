"""The tending tree (contribution C2): pick, replay the taught path, insert, release, retreat.

::

    Tend (Sequence, memory)
    ├── Skill to blackboard (Sequence, memory)   TAUGHT_SKILL, BASE_T_DGP, BASE_T_DFP
    ├── Approach DGP                              MoveToPose, ``standoff_m`` above the DGP
    ├── Pick                                      descend, seal (robot-clock timeout), lift
    ├── Replay trajectory                         writes PRE_INSERT
    ├── Insert or back off (Selector, memory)
    │   ├── Insert and release (Sequence, memory)
    │   │   ├── Force guard (reactive, 50 N)
    │   │   │   └── <insertion leaf>              ← swappable: "rrrl", "spiral", "none", a leaf
    │   │   └── Release
    │   └── Back off (Sequence, memory)           after a failed or guarded insertion
    │       ├── Back off with the part            Retreat, holding the part
    │       └── Insertion failed                  Failure: the episode fails
    └── Retreat                                   the cup leaves the part

The insertion leaves share one blackboard contract (:mod:`tendtree.behaviours.insertion`), so
they swap by name. A new tending task is a few lines::

    from tendtree.behaviours.insert_spiral import InsertSpiral
    from tendtree.skills import taught_skill
    from tendtree.skills.spiral import SpiralConfig
    from tendtree.trees.runner import run_tree
    from tendtree.trees.tending import tending_tree

    skill, _, _ = taught_skill.load("skills/peg")
    ns = "/cell1"
    tree = tending_tree(skill, InsertSpiral(spiral=SpiralConfig(pitch=0.4e-3), namespace=ns),
                        namespace=ns, guard_limit_n=30.0)
    result = run_tree(tree, robot, timeout_s=120.0, namespace=ns)

:func:`tend_in_sim` runs one episode in a fresh simulated cell and judges it by ground truth.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import py_trees

from tendtree.behaviours import keys
from tendtree.behaviours.base import DEFAULT_NAMESPACE
from tendtree.behaviours.force_guard import ForceGuard
from tendtree.behaviours.insert_spiral import InsertSpiral
from tendtree.behaviours.insert_taught_pose import InsertTaughtPose
from tendtree.behaviours.insertion import InsertionConfig
from tendtree.behaviours.move_to_pose import MoveToPose
from tendtree.behaviours.pick import Pick, PickConfig
from tendtree.behaviours.release import Release
from tendtree.behaviours.replay_trajectory import ReplayConfig, ReplayTrajectory
from tendtree.behaviours.retreat import Retreat
from tendtree.sim.cell import SimCell
from tendtree.sim.config import CellConfig
from tendtree.sim.sim_robot import SimRobot
from tendtree.skills.errors import ConfigError
from tendtree.skills.taught_skill import TaughtSkill
from tendtree.trees.runner import run_tree

#: Insertion leaves by name. ``rrrl`` is imported only when asked for.
INSERTIONS = ("rrrl", "spiral", "none")
#: Where the RRRL leaf lives (another module of the project, same blackboard contract).
RRRL_MODULE = "tendtree.behaviours.rrrl_insert"
#: Ground truth: a part whose bottom centre is this close to the bore axis is in the bore [m]
#: (the bore's radial clearance is 0.25 mm; a part beside the holder is centimetres away).
_IN_BORE_M = 1e-3


@dataclass(frozen=True)
class TendingConfig:
    """Parameters of the tending tree (pass them to :func:`tending_tree` as keywords).

    Attributes:
        pick: pick parameters (``pick.standoff_m`` is the approach height above the DGP).
        replay: replay parameters; ``replay.pre_insert_m`` is set from the insertion's bore
            depth plus ``approach_gap_m`` unless given explicitly.
        insert: shared insertion parameters (bore depth, success fraction, budgets).
        leaf: extra keyword arguments for a leaf given by name (e.g. ``spiral=SpiralConfig()``,
            ``press_force_n=10.0``, or the RRRL leaf's own options).
        approach_gap_m: gap between the part and the holder at the pre-insertion pose [m].
        guard_limit_n: force limit of the guard around the insertion [N].
        retreat_m: retreat along the tool after the release and when backing off [m].
        approach_speed_scale: fraction of the joint limits for the approach move.
    """

    pick: PickConfig = field(default_factory=PickConfig)
    replay: ReplayConfig | None = None
    insert: InsertionConfig = field(default_factory=InsertionConfig)
    leaf: dict[str, Any] = field(default_factory=dict)
    approach_gap_m: float = 0.005
    guard_limit_n: float = 50.0
    retreat_m: float = 0.05
    approach_speed_scale: float = 0.3

    def __post_init__(self) -> None:
        if not self.approach_gap_m > 0.0:
            raise ConfigError(f"approach_gap_m must be > 0 [m], got {self.approach_gap_m!r}")
        if not self.retreat_m > 0.0:
            raise ConfigError(f"retreat_m must be > 0 [m], got {self.retreat_m!r}")

    def replay_config(self) -> ReplayConfig:
        """The replay parameters, pre-insertion height from the bore depth unless given."""
        if self.replay is not None:
            return self.replay
        return ReplayConfig(pre_insert_m=self.insert.bore_depth_m + self.approach_gap_m)

    @classmethod
    def from_kwargs(cls, **cfgs: Any) -> TendingConfig:
        """Build from keywords; unknown names raise a ConfigError naming the valid ones."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(cfgs) - names)
        if unknown:
            raise ConfigError(
                f"unknown tending option(s) {', '.join(unknown)}; valid: {', '.join(sorted(names))}"
            )
        return cls(**cfgs)


def _rrrl_class() -> type:
    try:
        mod = importlib.import_module(RRRL_MODULE)
    except ModuleNotFoundError as e:
        if e.name != RRRL_MODULE:
            raise
        raise ConfigError(
            f"insertion 'rrrl' needs the RRRL leaf ({RRRL_MODULE}), which is not installed; "
            "use insertion='spiral' or 'none', or pass a leaf"
        ) from e
    found = [
        obj
        for obj in vars(mod).values()
        if inspect.isclass(obj)
        and issubclass(obj, py_trees.behaviour.Behaviour)
        and obj.__module__ == mod.__name__
        and "rrrl" in obj.__name__.lower()
    ]
    if len(found) != 1:
        raise ConfigError(
            f"{RRRL_MODULE} must define exactly one RRRL behaviour class, found "
            f"{[c.__name__ for c in found]}"
        )
    return found[0]


def insertion_leaf(
    insertion: str | py_trees.behaviour.Behaviour,
    *,
    namespace: str,
    config: InsertionConfig | None = None,
    **leaf_kwargs: Any,
) -> py_trees.behaviour.Behaviour:
    """The insertion leaf named ``insertion`` ("rrrl", "spiral", "none"), or ``insertion``
    itself when it already is a behaviour.

    Raises:
        ConfigError: an unknown name, or the RRRL leaf is not available.
    """
    if isinstance(insertion, py_trees.behaviour.Behaviour):
        return insertion
    if insertion == "none":
        return InsertTaughtPose(config, namespace=namespace, **leaf_kwargs)
    if insertion == "spiral":
        return InsertSpiral(config, namespace=namespace, **leaf_kwargs)
    if insertion == "rrrl":
        cls = _rrrl_class()
        params = inspect.signature(cls).parameters
        kwargs = dict(leaf_kwargs)
        if "config" in params and config is not None:
            kwargs["config"] = config
        return cls(namespace=namespace, **kwargs)
    raise ConfigError(
        f"unknown insertion {insertion!r}; choose one of {', '.join(INSERTIONS)} "
        "or pass a behaviour"
    )


def _set(ns: str, key: str, value: Any) -> py_trees.behaviour.Behaviour:
    return py_trees.behaviours.SetBlackboardVariable(
        name=f"Set {key}",
        variable_name=f"{ns.rstrip('/')}/{key}",
        variable_value=value,
        overwrite=True,
    )


def tending_tree(
    skill: TaughtSkill,
    insertion: str | py_trees.behaviour.Behaviour = "rrrl",
    *,
    namespace: str = DEFAULT_NAMESPACE,
    config: TendingConfig | None = None,
    **cfgs: Any,
) -> py_trees.behaviour.Behaviour:
    """The tending tree of the module docstring.

    Args:
        skill: the taught skill (DGP, trajectory, DFP).
        insertion: "rrrl", "spiral", "none" (taught pose only, no search), or a leaf that keeps
            the insertion contract (built with the same ``namespace``).
        namespace: the episode's blackboard namespace.
        config: all parameters at once; or give its fields as keywords:
        **cfgs: fields of :class:`TendingConfig` (``pick=``, ``replay=``, ``insert=``,
            ``leaf=``, ``guard_limit_n=``, ...).

    Raises:
        ConfigError: an unknown option or insertion name, or both ``config`` and fields.
    """
    if config is not None and cfgs:
        raise ConfigError(f"pass either config= or its fields, not both ({', '.join(cfgs)})")
    cfg = config if config is not None else TendingConfig.from_kwargs(**cfgs)
    ns = namespace
    leaf = insertion_leaf(insertion, namespace=ns, config=cfg.insert, **cfg.leaf)
    skill_to_bb = py_trees.composites.Sequence(
        name="Skill to blackboard",
        memory=True,
        children=[
            _set(ns, keys.TAUGHT_SKILL, skill),
            _set(ns, keys.BASE_T_DGP, skill.base_T_dgp),
            _set(ns, keys.BASE_T_DFP, skill.base_T_dfp),
        ],
    )
    insert_and_release = py_trees.composites.Sequence(
        name="Insert and release",
        memory=True,
        children=[ForceGuard(leaf, limit_n=cfg.guard_limit_n, namespace=ns), Release(namespace=ns)],
    )
    back_off = py_trees.composites.Sequence(
        name="Back off",
        memory=True,
        children=[
            Retreat(distance_m=cfg.retreat_m, name="Back off with the part", namespace=ns),
            py_trees.behaviours.Failure(name="Insertion failed"),
        ],
    )
    return py_trees.composites.Sequence(
        name="Tend",
        memory=True,
        children=[
            skill_to_bb,
            MoveToPose(
                keys.BASE_T_DGP,
                tool_offset=(0.0, 0.0, -cfg.pick.standoff_m),
                speed_scale=cfg.approach_speed_scale,
                name="Approach DGP",
                namespace=ns,
            ),
            Pick(cfg.pick, namespace=ns),
            ReplayTrajectory(cfg.replay_config(), namespace=ns),
            py_trees.composites.Selector(
                name="Insert or back off", memory=True, children=[insert_and_release, back_off]
            ),
            Retreat(distance_m=cfg.retreat_m, namespace=ns),
        ],
    )


# --- one episode in simulation -------------------------------------------------------------------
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
    on_tick: Callable[[py_trees.trees.BehaviourTree, SimRobot], None] | None = None,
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
        on_tick: extra per-tick hook (episode log, video, viewer), called after the force
            sampling of the same tick.
        **cfgs: options of :func:`tending_tree`.
    """
    cell = SimCell(cell_cfg)
    robot = SimRobot(cell)
    depth = cell.geometry.bore_depth
    if "config" not in cfgs and "insert" not in cfgs:
        cfgs["insert"] = InsertionConfig(bore_depth_m=depth)
    cfg = cfgs.pop("config", None) or TendingConfig.from_kwargs(**cfgs)
    root = tending_tree(skill, insertion, namespace=namespace, config=cfg)
    samples: list[tuple[float, float]] = []
    ticks = [0]

    def tick(tree: py_trees.trees.BehaviourTree, r: SimRobot) -> None:
        ticks[0] += 1
        if ticks[0] % force_every == 0:
            samples.append((r.time, cell.holder_force()))
        if on_tick is not None:
            on_tick(tree, r)

    try:
        run = run_tree(root, robot, timeout_s=timeout_s, namespace=namespace, on_tick=tick)
    finally:
        _unset_namespace(namespace)
        robot.close()
    bb = run.blackboard
    ins = bb.get(keys.INSERTION) or {}
    seated = cell.seated_depth()
    min_depth = cfg.insert.success_fraction * depth
    released = not robot.suction_on() and not robot.suction_sealed()
    t_ins0 = ins.get("t_start")
    arr = np.array(samples) if samples else np.zeros((0, 2))
    if t_ins0 is not None and len(arr):
        sel = arr[:, 0] >= t_ins0
        force_t, force_n = arr[sel, 0] - t_ins0, arr[sel, 1]
    else:
        force_t, force_n = np.zeros(0), np.zeros(0)
    name = insertion if isinstance(insertion, str) else type(insertion).__name__
    return TrialResult(
        success=bool(
            seated >= min_depth and cell.part_offset_from_bore() < _IN_BORE_M and released
        ),
        seated_depth_m=seated,
        released=released,
        tree_success=run.success,
        reason=run.reason,
        insertion=name,
        max_holder_force_n=float(cell.max_holder_force),
        max_wrist_force_n=float(ins.get("max_wrench_n", float("nan"))),
        insert_time_s=float(ins.get("time_s", float("nan"))),
        episode_time_s=run.duration_s,
        guard_tripped=str(bb.get(keys.GUARD_TRIPPED, "") or ""),
        offset_mm=(
            float(cell_cfg.base_error.offset_mm[0]),
            float(cell_cfg.base_error.offset_mm[1]),
        ),
        seed=int(cell_cfg.seed),
        replay=dict(bb.get(keys.REPLAY) or {}),
        force_t=force_t,
        force_n=force_n,
        ticks=run.ticks,
    )


def _unset_namespace(namespace: str) -> None:
    """Drop an episode's keys from py_trees' process-wide blackboard."""
    storage = py_trees.blackboard.Blackboard.storage
    prefix = namespace.rstrip("/") + "/"
    for k in [k for k in storage if k.startswith(prefix)]:
        del storage[k]
