"""Teaching in the simulated cell, with any registered teaching method, measured against the
cell's ground truth.

The tree comes from the registry (:mod:`tendtree.trees.teaching_methods`); the simulated person
who answers its requests is the method's (:func:`simulated_person`):

- ``ibvs``: :class:`~tendtree.sim.operator.SimOperator` (the demonstrator carries the part, the
  robot follows by IBVS; contact-free);
- ``pendant``: :class:`~tendtree.sim.operators.SimPendantOperator` jogs the robot;
- ``hand-guiding``: :class:`~tendtree.sim.operators.SimHandGuideOperator` pushes it in freedrive.

The figures are :func:`tendtree.experiments.teaching_metrics.teaching_metrics` (the same for
every method), plus the simulated person's own record (``attempts``, ``presses``, ``gave_up``,
``max_hand_force_n``, ``holder_force_curve``) where it keeps one. :func:`teach` is the seeded form
the bench and Table I use: the cell's seed is replaced, and each run gets its own blackboard
namespace, cleared afterwards.
"""

from __future__ import annotations

import uuid
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import py_trees
from py_trees.common import Status

from tendtree.behaviours import keys
from tendtree.behaviours.base import DEFAULT_NAMESPACE
from tendtree.behaviours.namespace import clear_namespace
from tendtree.experiments.teaching_metrics import TeachingTruth, teaching_metrics
from tendtree.sim.cell import SimCell
from tendtree.sim.cell_identity import skill_metadata
from tendtree.sim.config import CellConfig
from tendtree.sim.operator import SimOperator
from tendtree.sim.operators import SimHandGuideOperator, SimPendantOperator
from tendtree.sim.sim_robot import SimRobot
from tendtree.sim.stations import PRIMARY_STATION
from tendtree.skills.errors import ConfigError
from tendtree.skills.operator import Operator
from tendtree.skills.taught_skill import TaughtSkill
from tendtree.trees.runner import RunResult, TickHook, run_tree
from tendtree.trees.structure import SLOT_ATTR
from tendtree.trees.teaching import MarkerSpec
from tendtree.trees.teaching_methods import TEACHING_METHODS, teaching_method

#: The simulated person's seed is derived from the cell's seed (the cell uses the seed itself).
PERSON_SEED_OFFSET = 104729
#: Robot-clock budget of a teaching run [s], by whether the robot carries the part (jogging and
#: hand-guiding take minutes).
TIMEOUT_S = {False: 240.0, True: 900.0}
#: The holder-force curve keeps one sample per this many control periods.
CURVE_EVERY = 10


@dataclass
class TeachResult:
    """A teaching run: the skill (None on failure), the run, and the measured figures."""

    run: RunResult
    skill: TaughtSkill | None
    metrics: dict[str, Any] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.run.success and self.skill is not None


class SimPerson(Operator, Protocol):
    """A simulated person: the Operator protocol plus ``step()``, called after every tick."""

    def step(self) -> None: ...


def cell_summary(cfg: CellConfig) -> dict[str, Any]:
    """The cell parameters a taught skill records (JSON-native)."""
    return skill_metadata(cfg, PRIMARY_STATION)["cell"]


def marker_of_cell(cell_cfg: CellConfig) -> MarkerSpec:
    """The marker a simulated cell puts on its part."""
    return MarkerSpec(cell_cfg.part.marker_id, cell_cfg.part.marker_mm / 1e3)


def simulated_person(
    method: str, cell: SimCell, person: Any = None, station: str | None = None
) -> SimPerson:
    """The simulated person who teaches with ``method`` in ``cell`` (``person``: the operator
    model's configuration, for the pendant and hand-guiding people; ``station``: where the IBVS
    demonstration goes, default the first)."""
    seed = int(cell.cfg.seed) + PERSON_SEED_OFFSET
    if method == "ibvs":
        return SimOperator(cell, station)
    if station is not None and station != PRIMARY_STATION:
        raise ConfigError(f"teaching at station {station!r} is supported for ibvs only")
    if method == "pendant":
        return SimPendantOperator(cell, seed, person)
    if method == "hand-guiding":
        return SimHandGuideOperator(cell, seed, person)
    raise ConfigError(
        f"no simulated person teaches with {method!r}; known: {', '.join(TEACHING_METHODS)}"
    )


def teach_in_sim(
    cell_cfg: CellConfig,
    method: str = "ibvs",
    *,
    out_dir: str | Path | None = None,
    config: Any = None,
    namespace: str = DEFAULT_NAMESPACE,
    timeout_s: float | None = None,
    occlude: tuple[float, float] | None = None,
    person: Any = None,
    post_tick: Sequence[TickHook] = (),
    station: str | None = None,
) -> TeachResult:
    """Teach the cell's task in a fresh simulated cell with a registered teaching method.

    Args:
        cell_cfg: the cell (its seed seeds the sensors, the grasp definition's human error, the
            demonstrator and the simulated person).
        method: a name in :data:`tendtree.trees.teaching_methods.TEACHING_METHODS`.
        out_dir: save the taught skill there (atomically).
        config: the method's tree parameters (``TeachingConfig`` for ibvs,
            ``GuidedTeachingConfig`` for the others).
        namespace: the episode's blackboard namespace.
        timeout_s: robot-clock budget [s] (default :data:`TIMEOUT_S`).
        occlude: (start, duration) [s after the demonstration starts] during which a hand hides
            the marker from the camera: sets the cell's ``demonstrator.occlusion_start_s`` and
            ``occlusion_s`` (to exercise the lost-features path).
        person: the simulated person's model (``PendantOperatorConfig``,
            ``HandGuideOperatorConfig``).
        post_tick: further observers (progress, logs), called after the measurements of a tick.
        station: the station the skill is taught at (default the first; the skill records it).
    """
    m = teaching_method(method)
    if occlude is not None:
        demo = cell_cfg.demonstrator.replace(occlusion_start_s=occlude[0], occlusion_s=occlude[1])
        cell_cfg = cell_cfg.replace(demonstrator=demo)
    cell = SimCell(cell_cfg)
    robot = SimRobot(cell)
    operator = simulated_person(method, cell, person, station)
    station_name = cell.station(station).name
    options = {} if config is None else {"config": config}
    root = m.build(
        marker_of_cell(cell_cfg),
        namespace=namespace,
        out_dir=out_dir,
        metadata=skill_metadata(cell_cfg, station_name),
        **options,
    )
    teaching_leaf = next(n for n in root.iterate() if getattr(n, SLOT_ATTR, None) == m.slot)
    part_at_pick = cell.part_pose()
    track = {"wrist": 0.0, "robot_contact": 0.0}
    curve: list[tuple[float, float]] = []

    def measure(_tree: py_trees.trees.BehaviourTree, r: SimRobot) -> None:
        operator.step()
        if teaching_leaf.status is Status.RUNNING:
            # while the person teaches: the pick's own press on the part is no teaching contact
            track["wrist"] = max(track["wrist"], float(np.linalg.norm(r.wrench()[:3])))
            track["robot_contact"] = max(track["robot_contact"], cell.robot_contact_force())
            if int(round(r.time / r.period)) % CURVE_EVERY == 0:
                curve.append((r.time, cell.holder_force(station_name)))

    robot.zero_ft()
    cell.max_holder_force = 0.0
    cell.reset_station_forces()
    try:
        run = run_tree(
            root,
            robot,
            timeout_s=timeout_s if timeout_s is not None else TIMEOUT_S[m.robot_carries_part],
            namespace=namespace,
            setup_kwargs={"operator": operator},
            post_tick=[measure, *post_tick],
        )
        skill = run.blackboard.get(keys.TAUGHT_SKILL) if run.success else None
        truth = TeachingTruth(
            part_at_pick=part_at_pick,
            part_after=cell.part_pose(),
            seated_part=cell.seated_part_pose(station_name),
            max_wrist_reading_n=track["wrist"],
            max_robot_contact_force_n=track["robot_contact"],
            max_holder_force_n=float(cell.max_station_force[station_name]),
        )
        metrics = {"method": method, "seed": int(cell_cfg.seed)}
        metrics |= teaching_metrics(run, skill, truth, robot.kinematics)
        metrics |= _person_record(operator, curve)
    finally:
        robot.close()
    return TeachResult(run, skill, metrics)


def _person_record(person: Any, curve: list[tuple[float, float]]) -> dict[str, Any]:
    """What a simulated person of the guided methods keeps of the run."""
    log = getattr(person, "log", None)
    if log is None:
        return {}
    out: dict[str, Any] = {
        "attempts": log.attempts,
        "presses": log.presses,
        "gave_up": log.gave_up,
        "holder_force_curve": curve,
    }
    if hasattr(person, "max_hand_force_n"):
        out["max_hand_force_n"] = float(person.max_hand_force_n)
    return out


def teach(
    name: str,
    cell_cfg: CellConfig,
    seed: int,
    out_dir: str | Path | None = None,
    *,
    person: Any = None,
    config: Any = None,
    post_tick: Sequence[TickHook] = (),
) -> TeachResult:
    """Teach with the method ``name`` in the cell seeded by ``seed``, in a namespace of its own
    (cleared afterwards); a ConfigError names the valid methods. ``person``, ``config``,
    ``post_tick``: as :func:`teach_in_sim`."""
    teaching_method(name)
    ns = f"/teach_{name.replace('-', '_')}_{uuid.uuid4().hex[:8]}"
    try:
        return teach_in_sim(
            cell_cfg.replace(seed=int(seed)),
            name,
            out_dir=out_dir,
            namespace=ns,
            person=person,
            config=config,
            post_tick=post_tick,
        )
    finally:
        clear_namespace(ns)
