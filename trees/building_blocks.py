"""Public subtrees to compose tending tasks from: each a function that returns a py_trees
behaviour, with the blackboard keys it reads and writes.

=====================  ===============================================  =======================
subtree                reads                                            writes
=====================  ===============================================  =======================
load_skill             (the skill given)                                TAUGHT_SKILL,
                                                                        BASE_T_DGP, BASE_T_DFP
approach_and_pick      BASE_T_DGP or ``grasp_key`` (e.g. PART_GRASP)    --
replay                 TAUGHT_SKILL, BASE_T_DFP                         PRE_INSERT, REPLAY
approach_from_above    the pose under ``key``                           ``write_key`` if given
move_to_pre_insert     BASE_T_DFP                                       PRE_INSERT
guarded_insertion      PRE_INSERT, BASE_T_DFP                           INSERTION, PART_GRASP,
                                                                        GUARD_TRIPPED
insertion_attempts     BASE_T_DFP (PRE_INSERT for the first)            as guarded_insertion,
                                                                        PRE_INSERT
release_and_retreat    --                                               --
extract_part           PART_GRASP                                       EXTRACTION
place_part             PLACE_TARGET                                     PLACEMENT, PART_GRASP
=====================  ===============================================  =======================

Every key is relative to the episode's namespace; every subtree is built with the namespace of
the tree it goes into (the runner refuses a mismatch when the tree is set up). Composites say
``memory=`` explicitly: a step's sequence remembers where it is.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import py_trees

from tendtree.behaviours import keys
from tendtree.behaviours.extract import Extract, ExtractConfig
from tendtree.behaviours.force_guard import ForceGuard
from tendtree.behaviours.move_to_pose import MoveToPose
from tendtree.behaviours.pick import Pick, PickConfig
from tendtree.behaviours.place import Place, PlaceConfig
from tendtree.behaviours.release import Release
from tendtree.behaviours.replay_trajectory import ReplayConfig, ReplayTrajectory
from tendtree.behaviours.retreat import Retreat
from tendtree.skills.errors import ConfigError
from tendtree.skills.taught_skill import TaughtSkill


def _set(ns: str, key: str, value: Any) -> py_trees.behaviour.Behaviour:
    return py_trees.behaviours.SetBlackboardVariable(
        name=f"Set {key}",
        variable_name=f"{ns.rstrip('/')}/{key}",
        variable_value=value,
        overwrite=True,
    )


def load_skill(
    skill: TaughtSkill, *, namespace: str, name: str = "Skill to blackboard"
) -> py_trees.behaviour.Behaviour:
    """Put a taught skill (of one station) on the blackboard: ``TAUGHT_SKILL``, its DGP
    (``BASE_T_DGP``) and its DFP (``BASE_T_DFP``)."""
    return py_trees.composites.Sequence(
        name=name,
        memory=True,
        children=[
            _set(namespace, keys.TAUGHT_SKILL, skill),
            _set(namespace, keys.BASE_T_DGP, skill.base_T_dgp),
            _set(namespace, keys.BASE_T_DFP, skill.base_T_dfp),
        ],
    )


def set_pose(key: str, base_T: Any, *, namespace: str) -> py_trees.behaviour.Behaviour:
    """Write a fixed pose (4, 4) under ``key`` (e.g. ``PLACE_TARGET``)."""
    return _set(namespace, key, base_T)


def approach_and_pick(
    *,
    namespace: str,
    grasp_key: str = keys.BASE_T_DGP,
    pick: PickConfig | None = None,
    lift: bool = True,
    speed_scale: float = 0.3,
    name: str = "Approach and pick",
) -> py_trees.behaviour.Behaviour:
    """Move ``pick.standoff_m`` above the grasp pose under ``grasp_key`` (the taught DGP, or
    ``PART_GRASP`` where an insertion or a placing left the part), descend, seal, and lift
    (``lift=False``: end sealed, still pressing, for an extraction)."""
    cfg = pick or PickConfig()
    return py_trees.composites.Sequence(
        name=name,
        memory=True,
        children=[
            MoveToPose(
                grasp_key,
                tool_offset=(0.0, 0.0, -cfg.standoff_m),
                speed_scale=speed_scale,
                name="Approach the grasp",
                namespace=namespace,
            ),
            Pick(cfg, target_key=grasp_key, lift=lift, namespace=namespace),
        ],
    )


def replay(*, namespace: str, config: ReplayConfig | None = None) -> py_trees.behaviour.Behaviour:
    """Carry the part along the taught path to the pre-insertion pose (writes ``PRE_INSERT``)."""
    return ReplayTrajectory(config or ReplayConfig(), namespace=namespace)


def _moves_from_above(
    key: str,
    namespace: str,
    stop_m: float,
    clearance_m: float,
    write_key: str | None,
    speed_scale: float,
    names: tuple[str, str],
) -> list[py_trees.behaviour.Behaviour]:
    return [
        MoveToPose(
            key,
            tool_offset=(0.0, 0.0, -(stop_m + clearance_m)),
            speed_scale=speed_scale,
            name=names[0],
            namespace=namespace,
        ),
        MoveToPose(
            key,
            tool_offset=(0.0, 0.0, -stop_m),
            write_key=write_key,
            speed_scale=speed_scale,
            name=names[1],
            namespace=namespace,
        ),
    ]


def approach_from_above(
    key: str,
    *,
    namespace: str,
    stop_m: float,
    clearance_m: float = 0.05,
    write_key: str | None = None,
    speed_scale: float = 0.3,
    names: tuple[str, str] = ("Move above", "Move down"),
    name: str = "Approach from above",
) -> py_trees.behaviour.Behaviour:
    """Move ``stop_m + clearance_m`` short of the pose under ``key`` along its tool axis (above
    it), then straight down to ``stop_m`` short of it; ``write_key``: write the pose reached
    there. ``names``: the two moves' node names."""
    moves = _moves_from_above(key, namespace, stop_m, clearance_m, write_key, speed_scale, names)
    return py_trees.composites.Sequence(name=name, memory=True, children=moves)


def move_to_pre_insert(
    *,
    namespace: str,
    pre_insert_m: float,
    clearance_m: float = 0.05,
    speed_scale: float = 0.3,
    name: str = "Move to the pre-insertion pose",
) -> py_trees.behaviour.Behaviour:
    """Without a taught path: move ``clearance_m`` above the pre-insertion pose over
    ``BASE_T_DFP``, then straight down to it (``pre_insert_m`` above the DFP along the tool
    axis); writes the pose reached as ``PRE_INSERT``."""
    return approach_from_above(
        keys.BASE_T_DFP,
        namespace=namespace,
        stop_m=pre_insert_m,
        clearance_m=clearance_m,
        write_key=keys.PRE_INSERT,
        speed_scale=speed_scale,
        names=("Move above the bore", "Move down to the pre-insertion pose"),
        name=name,
    )


def guarded_insertion(
    leaf: py_trees.behaviour.Behaviour,
    *,
    namespace: str,
    guard_limit_n: float = 50.0,
    retreat_m: float = 0.05,
    name: str = "Insert or back off",
) -> py_trees.behaviour.Behaviour:
    """The insertion ``leaf`` under a force guard; when it fails or the guard trips, back off
    ``retreat_m`` holding the part and fail (the tree decides what follows)."""
    back_off = py_trees.composites.Sequence(
        name="Back off",
        memory=True,
        children=[
            Retreat(distance_m=retreat_m, name="Back off with the part", namespace=namespace),
            py_trees.behaviours.Failure(name="Insertion failed"),
        ],
    )
    guarded = ForceGuard(leaf, limit_n=guard_limit_n, namespace=namespace)
    return py_trees.composites.Selector(name=name, memory=True, children=[guarded, back_off])


def insertion_attempts(
    leaves: Sequence[py_trees.behaviour.Behaviour],
    *,
    namespace: str,
    pre_insert_m: float,
    guard_limit_n: float = 50.0,
    retreat_m: float = 0.05,
    name: str = "Insert or back off",
) -> py_trees.behaviour.Behaviour:
    """One :func:`guarded_insertion` per leaf, tried in turn until one succeeds: the first from
    where the tree stands (``PRE_INSERT``), every later one after the failed search has backed
    off, from the pre-insertion pose over ``BASE_T_DFP`` again (:func:`move_to_pre_insert`,
    ``pre_insert_m`` above the DFP). A search that fails is listed in the run's ``recovered``
    when a later one succeeds; when all fail, the part is held, backed off, and this fails."""
    if not leaves:
        raise ConfigError("insertion_attempts needs at least one insertion leaf")

    def attempt(leaf: py_trees.behaviour.Behaviour) -> py_trees.behaviour.Behaviour:
        return guarded_insertion(
            leaf, namespace=namespace, guard_limit_n=guard_limit_n, retreat_m=retreat_m
        )

    if len(leaves) == 1:
        return attempt(leaves[0])
    children = [attempt(leaves[0])]
    for i, leaf in enumerate(leaves[1:], start=2):
        again = move_to_pre_insert(
            namespace=namespace,
            pre_insert_m=pre_insert_m,
            name=f"Back to the pre-insertion pose ({i})",
        )
        children.append(
            py_trees.composites.Sequence(
                name=f"Attempt {i}", memory=True, children=[again, attempt(leaf)]
            )
        )
    return py_trees.composites.Selector(name=name, memory=True, children=children)


def release_and_retreat(
    *, namespace: str, retreat_m: float = 0.05, name: str = "Release and retreat"
) -> py_trees.behaviour.Behaviour:
    """Switch the suction off, wait for the seal to drop, back the cup off ``retreat_m``."""
    return py_trees.composites.Sequence(
        name=name,
        memory=True,
        children=[
            Release(namespace=namespace),
            Retreat(distance_m=retreat_m, namespace=namespace),
        ],
    )


#: The re-pick of a part in a bore: closer approach, a deeper press (the estimate's height may
#: be off by the cup's compression), no lift (the extraction pulls).
REGRASP = PickConfig(standoff_m=0.01, press_m=0.004, seal_timeout_s=0.5)


def extract_part(
    *,
    namespace: str,
    pick: PickConfig | None = None,
    extract: ExtractConfig | None = None,
    lift_m: float = 0.05,
    name: str = "Extract",
) -> py_trees.behaviour.Behaviour:
    """Pick the part again where ``PART_GRASP`` says it is, pull it out of its bore in force
    mode (:class:`~tendtree.behaviours.extract.Extract`), lift it ``lift_m`` clear."""
    return py_trees.composites.Sequence(
        name=name,
        memory=True,
        children=[
            approach_and_pick(
                namespace=namespace,
                grasp_key=keys.PART_GRASP,
                pick=pick or REGRASP,
                lift=False,
                name="Pick it again",
            ),
            Extract(extract, name="Pull it out", namespace=namespace),
            Retreat(distance_m=lift_m, name="Lift it clear", namespace=namespace),
        ],
    )


def place_part(
    *,
    namespace: str,
    place: PlaceConfig | None = None,
    clearance_m: float = 0.05,
    standoff_m: float = 0.01,
    speed_scale: float = 0.3,
    name: str = "Place",
) -> py_trees.behaviour.Behaviour:
    """Move ``clearance_m`` above ``PLACE_TARGET``, then ``standoff_m`` above it, and set the
    part down there (:class:`~tendtree.behaviours.place.Place`; writes ``PART_GRASP``)."""
    names = ("Move above the target", "Move down to the target")
    moves = _moves_from_above(
        keys.PLACE_TARGET, namespace, standoff_m, clearance_m, None, speed_scale, names
    )
    return py_trees.composites.Sequence(
        name=name, memory=True, children=[*moves, Place(place, namespace=namespace)]
    )
