"""The learning-by-exploration tree: RRRL learns on the robot, resetting the cell itself.

::

    Learn by exploration (Sequence, memory)
    ├── Seat the part                      the tending tree (pick, replay, insert at the taught
    │                                      pose, release); skipped with ``seat=False`` (the
    │                                      part is already in the bore)
    └── Episodes (Repeat ``episodes``)
        └── Force guard (reactive)         a force above ``guard_limit_n`` stops the run
            └── Episode (Sequence, memory)
                ├── Grasp the seated part  a Pick at the DFP (or keep holding it); the first
                │                          seal measures BASE_T_SEATED
                ├── Extract part           pull it out in force mode (Extract), clear of the
                │                          holder's top
                ├── Move to a random offset  |δP| in ``offset_mm`` (inside D), above the bore
                └── RRRL learn             one search with learning on; checkpoint written

It stops when the episodes are done, or on the force guard, a lost seal, a robot fault, or an
operator stop (a post-tick hook raising :class:`tendtree.trees.runner.StopRequested`, or the
runner's time budget): the running leaf stops the motion it started, and the checkpoint holds
every finished episode; a new run on the same checkpoint resumes. The reward uses only what
the robot measures (:mod:`tendtree.behaviours.rrrl_learn`). This module imports no simulator:
the same tree learns on a SimRobot and on a UR5e.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import py_trees

from tendtree.behaviours import keys
from tendtree.behaviours.extract import Extract, ExtractConfig
from tendtree.behaviours.force_guard import ForceGuard
from tendtree.behaviours.insertion import InsertionConfig
from tendtree.behaviours.move_to_offset import MoveToOffset
from tendtree.behaviours.pick import Pick, PickConfig
from tendtree.behaviours.rrrl_learn import RRRLLearn
from tendtree.skills.config_io import Config, field
from tendtree.skills.rrrl.session import LearningSession
from tendtree.skills.taught_skill import TaughtSkill
from tendtree.trees.tending import tending_tree


@dataclass(frozen=True)
class ExplorationConfig(Config):
    """Parameters of the learning-by-exploration tree."""

    SECTION: ClassVar[str] = "exploration"

    episodes: int = field(20, "training episodes of this run [1]", bounds=(1, 100_000))
    offset_mm: tuple[float, float] = field(
        (0.0, 4.0),
        "range of the random start offset |δP| from the bore axis [mm] (inside D)",
        unit="mm",
        bounds=(0.0, 20.0),
    )
    gap_m: float = field(
        0.003,
        "the search starts with the part this far above the holder's top [m]",
        unit="m",
        bounds=(0.0005, 0.02),
    )
    guard_limit_n: float = field(
        40.0, "force guard around every episode [N]", unit="N", positive=True
    )
    seed: int = field(0, "seed of the start offsets", bounds=(0, 2**31 - 1))

    def check(self) -> None:
        lo, hi = self.offset_mm
        if hi < lo:
            raise self.error("offset_mm", f"= {list(self.offset_mm)!r}: the high end is below")


def exploration_training_tree(
    skill: TaughtSkill,
    session: LearningSession,
    config: ExplorationConfig | None = None,
    *,
    seat: bool = True,
    seat_insertion: str = "none",
    namespace: str = "/explore",
) -> py_trees.behaviour.Behaviour:
    """The tree of the module docstring.

    Args:
        skill: the taught skill (its DFP is where the seated part is grasped).
        session: the learner and its checkpoint (:class:`LearningSession`).
        config: the run's parameters.
        seat: first seat the part with the tending tree (False: it is already in the bore,
            released or held, with the skill's DFP on the blackboard).
        seat_insertion: the insertion leaf that seats it ("none": at the taught pose; the
            spiral leaf streams servo targets in force mode, which the UR backend refuses).
        namespace: the run's blackboard namespace.
    """
    cfg = config if config is not None else ExplorationConfig()
    rrrl = session.rrrl
    depth = rrrl.bore_depth_m
    if cfg.offset_mm[1] * 1e-3 >= rrrl.radius_d_m:
        raise cfg.error(
            "offset_mm",
            f"= {list(cfg.offset_mm)!r} reaches the α region's radius D = "
            f"{rrrl.radius_d_m * 1e3:g} mm: a start outside it is π_H's, not the policy's",
        )
    out = ExtractConfig(distance_m=depth + cfg.gap_m + 0.005)
    episode = py_trees.composites.Sequence(
        name="Episode",
        memory=True,
        children=[
            Pick(
                PickConfig(),
                target_key=keys.BASE_T_DFP,
                lift=False,
                seal_key=keys.BASE_T_SEATED,
                name="Grasp the seated part",
                namespace=namespace,
            ),
            Extract(out, name="Extract part", namespace=namespace),
            MoveToOffset(cfg.offset_mm, depth + cfg.gap_m, seed=cfg.seed, namespace=namespace),
            RRRLLearn(session, namespace=namespace),
        ],
    )
    guarded = ForceGuard(episode, limit_n=cfg.guard_limit_n, namespace=namespace)
    remaining = max(1, cfg.episodes - session.episodes)
    loop = py_trees.decorators.Repeat(name="Episodes", child=guarded, num_success=remaining)
    children: list[py_trees.behaviour.Behaviour] = []
    if seat:
        insert = InsertionConfig(bore_depth_m=depth, success_fraction=rrrl.success_fraction)
        children.append(tending_tree(skill, seat_insertion, namespace=namespace, insert=insert))
    else:
        children.append(_skill_to_bb(skill, namespace))
    children.append(loop)
    return py_trees.composites.Sequence(name="Learn by exploration", memory=True, children=children)


def _skill_to_bb(skill: TaughtSkill, namespace: str) -> py_trees.behaviour.Behaviour:
    return py_trees.behaviours.SetBlackboardVariable(
        name=f"Set {keys.BASE_T_DFP}",
        variable_name=f"{namespace.rstrip('/')}/{keys.BASE_T_DFP}",
        variable_value=skill.base_T_dfp.copy(),
        overwrite=True,
    )
