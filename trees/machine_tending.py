"""The machine-tending tree: a part from the input tray through two stations to the output tray.

A worked example of composing a task from the public subtrees
(:mod:`tendtree.trees.building_blocks`); copy it and change what your cell needs::

    Machine tending (Sequence, memory)
    ├── Take from the input tray        skill A's DGP: approach, pick, replay A's taught path
    ├── Insert in A                     guarded insertion (a failed search backs off and
    │                                   searches once more), release, retreat (PART_GRASP)
    ├── Extract from A                  pick again at PART_GRASP, pull out in force mode, lift
    ├── Insert in B                     skill B's DFP: move above B, down to the pre-insertion
    │                                   pose, guarded insertion, release, retreat
    ├── Extract from B
    └── Place in the output tray        move above PLACE_TARGET, set down, release, retreat

Each station's skill is taught at that station (its DFP is where the part sits in that bore);
the input-tray pick and the path into A come from skill A, the move to B is a straight joint
move above its bore (no path is taught between stations). Every insertion searches with its own
leaf (``insertion``, from the insertion registry), so each station's own base error is found
by force, not known; a search that fails backs off and the next of ``insert_attempts`` (2)
starts again from the pre-insertion pose (the run lists the failed one in ``recovered``). The
step names (:func:`step_names`) are what a judge watches.

This module imports no simulator: the same tree drives a real cell.
:func:`tendtree.experiments.machine_tending.machine_tending_in_sim` runs it in the simulated
cell and judges every step by ground truth.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import py_trees

from tendtree.behaviours import keys
from tendtree.behaviours.base import DEFAULT_NAMESPACE
from tendtree.behaviours.extract import ExtractConfig
from tendtree.behaviours.insertion import InsertionConfig
from tendtree.behaviours.insertion_leaves import insertion_chain, make_insertion_leaf
from tendtree.behaviours.namespace import tag_namespace
from tendtree.behaviours.pick import PickConfig
from tendtree.behaviours.place import PlaceConfig
from tendtree.behaviours.replay_trajectory import ReplayConfig
from tendtree.skills.config_io import Config, field
from tendtree.skills.taught_skill import TaughtSkill
from tendtree.trees import building_blocks as bb
from tendtree.trees.structure import mark_slot


@dataclass(frozen=True)
class MachineTendingConfig(Config):
    """Parameters of :func:`machine_tending_tree`."""

    SECTION: ClassVar[str] = "machine_tending"

    pick: PickConfig = field(default_factory=PickConfig, doc="the pick from the input tray")
    regrasp: PickConfig = field(
        default_factory=lambda: bb.REGRASP, doc="the pick of a part sitting in a bore"
    )
    insert_a: InsertionConfig = field(
        default_factory=InsertionConfig, doc="insertion at station A (its bore depth)"
    )
    insert_b: InsertionConfig = field(
        default_factory=InsertionConfig, doc="insertion at station B (its bore depth)"
    )
    extract: ExtractConfig = field(default_factory=ExtractConfig, doc="the extractions")
    place: PlaceConfig = field(default_factory=PlaceConfig, doc="the placing in the output tray")
    approach_gap_m: float = field(
        0.005, "gap above the bore at the pre-insertion pose [m]", unit="m", positive=True
    )
    guard_limit_n: float = field(
        50.0, "force limit of the guards around the insertions [N]", unit="N", positive=True
    )
    insert_attempts: int = field(
        2,
        "searches per insertion: a failed one backs off and the next starts again from the "
        "pre-insertion pose [1]",
        bounds=(1, 5),
    )
    retreat_m: float = field(0.05, "retreat after each release [m]", unit="m", positive=True)
    lift_m: float = field(0.05, "lift after each extraction [m]", unit="m", positive=True)


def step_names(stations: tuple[str, str] = ("A", "B")) -> tuple[str, ...]:
    """The five steps' node names, in order."""
    a, b = stations
    return (
        f"Insert in {a}",
        f"Extract from {a}",
        f"Insert in {b}",
        f"Extract from {b}",
        "Place in the output tray",
    )


def machine_tending_tree(
    skill_a: TaughtSkill,
    skill_b: TaughtSkill,
    base_T_place: np.ndarray,
    insertion: str = "rrrl",
    *,
    stations: tuple[str, str] = ("A", "B"),
    namespace: str = DEFAULT_NAMESPACE,
    config: MachineTendingConfig | None = None,
    leaf_options: dict[str, Any] | None = None,
) -> py_trees.behaviour.Behaviour:
    """The tree of the module docstring.

    Args:
        skill_a: the skill taught at the first station (pick from the input tray, path, DFP).
        skill_b: the skill taught at the second station (its DFP).
        base_T_place: TCP pose (4, 4), as the part is held, with the part standing in its
            output-tray slot.
        insertion: the insertion leaf's registry name (``insert_attempts`` searches with it per
            station), or a chain ``"rrrl+spiral"`` (one search per leaf of the chain, in turn).
        stations: the two stations' names (step names only).
        namespace: the episode's blackboard namespace.
        config: the tree's parameters.
        leaf_options: extra keyword arguments for the insertion leaves (with a chain: leaf name
            -> its options).
    """
    cfg = config or MachineTendingConfig()
    ns = namespace
    a, b = stations
    steps = step_names(stations)
    opts = dict(leaf_options or {})

    def insert(station: str, icfg: InsertionConfig) -> py_trees.behaviour.Behaviour:
        leaves = []
        chain = insertion_chain(insertion)
        names = chain if len(chain) > 1 else chain * cfg.insert_attempts
        for i, name in enumerate(names):
            own = dict(opts.get(name) or {}) if len(chain) > 1 else opts
            leaf = make_insertion_leaf(name, icfg, namespace=ns, **own)
            leaf.name = f"{leaf.name} ({station})" + (f", attempt {i + 1}" if i else "")
            leaves.append(mark_slot(leaf, "insertion") if i == 0 else leaf)
        return bb.insertion_attempts(
            leaves,
            namespace=ns,
            pre_insert_m=icfg.bore_depth_m + cfg.approach_gap_m,
            guard_limit_n=cfg.guard_limit_n,
            retreat_m=cfg.retreat_m,
        )

    def seq(
        name: str, children: list[py_trees.behaviour.Behaviour]
    ) -> py_trees.behaviour.Behaviour:
        return py_trees.composites.Sequence(name=name, memory=True, children=children)

    def release() -> py_trees.behaviour.Behaviour:
        return bb.release_and_retreat(namespace=ns, retreat_m=cfg.retreat_m)

    def extract(name: str) -> py_trees.behaviour.Behaviour:
        return bb.extract_part(
            namespace=ns, pick=cfg.regrasp, extract=cfg.extract, lift_m=cfg.lift_m, name=name
        )

    pre_a = cfg.insert_a.bore_depth_m + cfg.approach_gap_m
    pre_b = cfg.insert_b.bore_depth_m + cfg.approach_gap_m
    root = seq(
        "Machine tending",
        [
            seq(
                "Take from the input tray",
                [
                    bb.load_skill(skill_a, namespace=ns, name=f"Skill {a} to blackboard"),
                    bb.approach_and_pick(namespace=ns, pick=cfg.pick),
                    bb.replay(namespace=ns, config=ReplayConfig(pre_insert_m=pre_a)),
                ],
            ),
            seq(
                steps[0],
                [
                    insert(a, cfg.insert_a),
                    release(),
                ],
            ),
            extract(steps[1]),
            seq(
                steps[2],
                [
                    bb.load_skill(skill_b, namespace=ns, name=f"Skill {b} to blackboard"),
                    bb.move_to_pre_insert(namespace=ns, pre_insert_m=pre_b),
                    insert(b, cfg.insert_b),
                    release(),
                ],
            ),
            extract(steps[3]),
            seq(
                steps[4],
                [
                    bb.set_pose(keys.PLACE_TARGET, np.asarray(base_T_place, float), namespace=ns),
                    bb.place_part(namespace=ns, place=cfg.place),
                    release(),
                ],
            ),
        ],
    )
    return tag_namespace(root, ns)
