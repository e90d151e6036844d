"""The tending tree (contribution C2): pick, replay the taught path, insert, release, retreat.

::

    Tend (Sequence, memory)
    ├── Skill to blackboard (Sequence, memory)   TAUGHT_SKILL, BASE_T_DGP, BASE_T_DFP
    ├── Approach DGP                              MoveToPose, ``standoff_m`` above the DGP
    ├── Pick                                      descend, seal (robot-clock timeout), lift
    ├── Replay trajectory                         writes PRE_INSERT
    ├── Insert and release (Sequence, memory)
    │   ├── Insert or back off (Selector, memory) building_blocks.guarded_insertion
    │   │   ├── Force guard (reactive, 50 N)
    │   │   │   └── <insertion leaf>              ← swappable: "rrrl", "spiral", "none", a leaf
    │   │   └── Back off (Sequence, memory)       after a failed or guarded insertion
    │   │       ├── Back off with the part        Retreat, holding the part
    │   │       └── Insertion failed              Failure: the episode fails
    │   └── Release
    └── Retreat                                   the cup leaves the part

With an insertion chain (``"rrrl+spiral"``, see
:func:`~tendtree.behaviours.insertion_leaves.insertion_chain`) ``Insert or back off`` is
:func:`~tendtree.trees.building_blocks.insertion_attempts` over the chain's leaves: each under the
force guard, a failed search backs off and the next starts again from the pre-insertion pose;
when all fail the tree fails holding the part.

The subtrees are the public building blocks of :mod:`tendtree.trees.building_blocks` (a
multi-step task composes them: :mod:`tendtree.trees.machine_tending`). The insertion leaves
share one blackboard contract (:mod:`tendtree.behaviours.insertion`), so
they swap by name (the registry :mod:`tendtree.behaviours.insertion_leaves`) or as a leaf. A new
tending task is a few lines::

    from tendtree.behaviours.insert_spiral import InsertSpiral
    from tendtree.skills import taught_skill
    from tendtree.skills.spiral import SpiralConfig
    from tendtree.trees.runner import run_tree
    from tendtree.trees.tending import tending_tree

    skill, _, _ = taught_skill.load("skills/peg")
    ns = "/cell1"
    tree = tending_tree(skill, InsertSpiral(spiral=SpiralConfig(pitch=0.4e-3), namespace=ns),
                        namespace=ns, guard_limit_n=30.0)
    result = run_tree(tree, robot, timeout_s=120.0)  # the tree carries its namespace

This module imports no simulator: the same tree drives a real UR5e.
:func:`tendtree.experiments.tend_sim.tend_in_sim` runs one episode in a fresh simulated cell
and judges it by ground truth.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, ClassVar

import py_trees

from tendtree.behaviours import keys
from tendtree.behaviours.base import DEFAULT_NAMESPACE
from tendtree.behaviours.insertion import InsertionConfig
from tendtree.behaviours.insertion_leaves import insertion_chain, make_insertion_leaf
from tendtree.behaviours.move_to_pose import MoveToPose
from tendtree.behaviours.namespace import tag_namespace
from tendtree.behaviours.pick import Pick, PickConfig
from tendtree.behaviours.release import Release
from tendtree.behaviours.replay_trajectory import ReplayConfig, ReplayTrajectory
from tendtree.behaviours.retreat import Retreat
from tendtree.skills.config_io import Config, field
from tendtree.skills.errors import ConfigError
from tendtree.skills.taught_skill import TaughtSkill
from tendtree.trees.building_blocks import insertion_attempts, load_skill
from tendtree.trees.structure import mark_slot


@dataclass(frozen=True)
class TendingConfig(Config):
    """Parameters of the tending tree (pass them to :func:`tending_tree` as keywords)."""

    SECTION: ClassVar[str] = "tending"

    pick: PickConfig = field(
        default_factory=PickConfig,
        doc="pick parameters (pick.standoff_m is the approach height above the DGP)",
    )
    replay: ReplayConfig | None = field(
        None,
        "replay parameters; replay.pre_insert_m is set from the insertion's bore depth plus "
        "approach_gap_m unless given explicitly",
    )
    insert: InsertionConfig = field(
        default_factory=InsertionConfig,
        doc="shared insertion parameters (bore depth, success fraction, budgets)",
    )
    leaf: dict[str, Any] = field(
        default_factory=dict,
        doc="extra keyword arguments for a leaf given by name (e.g. spiral=SpiralConfig(), "
        "press_force_n=10.0, or the RRRL leaf's own options)",
    )
    approach_gap_m: float = field(
        0.005,
        "gap between the part and the holder at the pre-insertion pose [m]",
        unit="m",
        positive=True,
    )
    guard_limit_n: float = field(
        50.0, "force limit of the guard around the insertion [N]", unit="N", positive=True
    )
    retreat_m: float = field(
        0.05,
        "retreat along the tool after the release and when backing off [m]",
        unit="m",
        positive=True,
    )
    approach_speed_scale: float = field(
        0.3,
        "fraction of the joint limits for the approach move",
        positive=True,
        bounds=(0.0, 1.0),
    )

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


def insertion_leaf(
    insertion: str | py_trees.behaviour.Behaviour,
    *,
    namespace: str,
    config: InsertionConfig | None = None,
    **leaf_kwargs: Any,
) -> py_trees.behaviour.Behaviour:
    """The insertion leaf registered as ``insertion`` (:mod:`tendtree.behaviours.insertion_leaves`),
    or ``insertion`` itself when it already is a behaviour.

    Raises:
        ConfigError: an unknown name.
    """
    if isinstance(insertion, py_trees.behaviour.Behaviour):
        return insertion
    return make_insertion_leaf(insertion, config, namespace=namespace, **leaf_kwargs)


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
        insertion: a registered insertion leaf ("rrrl", "spiral", "none": taught pose only,
            no search), a chain of them tried in turn ("rrrl+spiral"), or a leaf that keeps the
            insertion contract (built with the same ``namespace``).
        namespace: the episode's blackboard namespace.
        config: all parameters at once; or give its fields as keywords:
        **cfgs: fields of :class:`TendingConfig` (``pick=``, ``replay=``, ``insert=``,
            ``leaf=``, ``guard_limit_n=``, ...). With a chain, ``leaf=`` maps a leaf name to its
            options (``leaf={"rrrl": {"policy_path": p}}``).

    Raises:
        ConfigError: an unknown option or insertion name, or both ``config`` and fields.
    """
    if config is not None and cfgs:
        raise ConfigError(f"pass either config= or its fields, not both ({', '.join(cfgs)})")
    cfg = config if config is not None else TendingConfig.from_kwargs(**cfgs)
    ns = namespace
    skill_to_bb = load_skill(skill, namespace=ns)
    insert = _insertion(insertion, ns, cfg)
    root = py_trees.composites.Sequence(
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
            insert,
            Retreat(distance_m=cfg.retreat_m, namespace=ns),
        ],
    )
    return tag_namespace(root, ns)


def _insertion(
    insertion: str | py_trees.behaviour.Behaviour, ns: str, cfg: TendingConfig
) -> py_trees.behaviour.Behaviour:
    """Insert and release: the leaf, or the chain's leaves in turn
    (:func:`~tendtree.trees.building_blocks.insertion_attempts`: each guarded, backing off
    holding the part after a failure), then Release. With a chain ``cfg.leaf`` maps leaf names
    to their options."""
    if isinstance(insertion, py_trees.behaviour.Behaviour):
        leaves = [insertion]
    else:
        chain = insertion_chain(insertion)
        if len(chain) > 1:
            unknown = sorted(set(cfg.leaf) - set(chain))
            if unknown:
                raise ConfigError(
                    f"with the insertion chain {insertion!r}, leaf= maps leaf names to their "
                    f"options; {', '.join(map(repr, unknown))} is not a leaf of the chain"
                )
        leaves = []
        for i, name in enumerate(chain):
            options = dict(cfg.leaf.get(name) or {}) if len(chain) > 1 else cfg.leaf
            leaf = make_insertion_leaf(name, cfg.insert, namespace=ns, **options)
            if i:
                leaf.name = f"{leaf.name}, attempt {i + 1}"
            leaves.append(leaf)
    mark_slot(leaves[0], "insertion")
    attempts = insertion_attempts(
        leaves,
        namespace=ns,
        pre_insert_m=cfg.replay_config().pre_insert_m,
        guard_limit_n=cfg.guard_limit_n,
        retreat_m=cfg.retreat_m,
    )
    return py_trees.composites.Sequence(
        name="Insert and release", memory=True, children=[attempts, Release(namespace=ns)]
    )
