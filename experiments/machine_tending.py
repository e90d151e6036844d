"""The machine-tending task in the simulated two-station cell, judged by ground truth at every
step, and its bench row.

The cell (:func:`example_cell`): the input tray, station A (the ``[holder]``, no box), station B
turned 30°, the output tray. The skills are the oracle skills of each station
(:func:`tendtree.sim.oracle.oracle_skill`) taught with both holders where the robot believes
them; every episode then displaces each holder by its own 2-4 mm in a random direction
(unknown to the robot), drawn from the episode's seed.

Ground truth (:func:`tendtree.experiments.ground_truth.judge`), checked when each step's node
ends (:class:`StepJudge`, a post-tick hook):

- *insert in X*: the part is in X's bore (axis within 1 mm of the bore's), at least
  ``success_fraction`` of its depth, and released;
- *extract from X*: the part is held (sealed) and its bottom is above X's top face;
- *place*: released, standing in the output tray's first slot (upright within 5°, its bottom
  within 1 mm of the plate, within 3 mm of the slot's centre).

A step counts as correct when its node succeeded and the ground truth agrees; the episode when
all five are. The holder-side force of each station is sampled every tick of its insertion.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import py_trees
from py_trees.common import Status

from tendtree.behaviours.insertion import InsertionConfig
from tendtree.experiments.ground_truth import judge
from tendtree.sim.cell import SimCell
from tendtree.sim.config import BaseErrorConfig, CellConfig, HolderConfig
from tendtree.sim.layout import slot_poses
from tendtree.sim.oracle import oracle_skill
from tendtree.sim.sim_robot import SimRobot
from tendtree.sim.stations import StationConfig, TrayConfig
from tendtree.skills.errors import ConfigError
from tendtree.skills.taught_skill import TaughtSkill
from tendtree.skills.transforms import inv_T
from tendtree.trees.machine_tending import MachineTendingConfig, machine_tending_tree, step_names
from tendtree.trees.runner import TickHook, run_tree

if TYPE_CHECKING:
    from tendtree.experiments.engine import Engine
    from tendtree.experiments.trial_store import TrialStore

#: The holders' displacement of an episode: 2-4 mm in a random direction (the paper's).
OFFSET_MM = (2.0, 4.0)


def example_cell(seed: int = 0) -> CellConfig:
    """The two-station cell of the module docstring, both holders where the robot believes."""
    return CellConfig(
        seed=seed,
        holder=HolderConfig(position_m=(0.45, 0.2, 0.0), box=False),
        station=(StationConfig(name="B", position_m=(0.55, 0.0, 0.0), yaw_deg=30.0),),
        input_tray=TrayConfig(position_m=(0.35, -0.3, 0.0), slots_mm=((-30.0, 0.0), (30.0, 0.0))),
        output_tray=TrayConfig(position_m=(0.58, -0.22, 0.0), slots_mm=((-30.0, 0.0), (30.0, 0.0))),
    )


def displaced(cfg: CellConfig, seed: int) -> tuple[CellConfig, dict[str, tuple[float, float]]]:
    """``cfg`` with each station moved by its own 2-4 mm in a random direction (from ``seed``),
    and the offsets by station [mm]."""
    rng = np.random.default_rng(10_000 + seed)

    def draw() -> tuple[float, float]:
        r = rng.uniform(*OFFSET_MM)
        a = rng.uniform(0.0, 2 * math.pi)
        return (float(r * math.cos(a)), float(r * math.sin(a)))

    off_a = draw()
    stations = []
    offsets = {"A": off_a}
    for s in cfg.station:
        o = draw()
        offsets[s.name] = o
        stations.append(dataclasses.replace(s, offset_mm=o))
    out = cfg.replace(
        seed=seed, base_error=BaseErrorConfig(offset_mm=off_a), station=tuple(stations)
    )
    return out, offsets


def teach_skills(cfg: CellConfig) -> tuple[TaughtSkill, TaughtSkill]:
    """The oracle skills of stations A and B, taught with every holder where it is believed."""
    perfect = cfg.replace(
        base_error=BaseErrorConfig(),
        station=tuple(dataclasses.replace(s, offset_mm=(0.0, 0.0)) for s in cfg.station),
    )
    cell = SimCell(perfect)
    return oracle_skill(cell), oracle_skill(cell, station=cfg.station[0].name)


def place_target(cfg: CellConfig, skill_a: TaughtSkill, slot: int = 0) -> np.ndarray:
    """The TCP pose that stands the part in output slot ``slot`` as it was picked: the taught
    grasp moved from the input tray's first slot to that slot (both where the cell puts them)."""
    src = slot_poses(cfg.input_tray)[0]
    dst = slot_poses(cfg.output_tray)[slot]
    return dst @ inv_T(src) @ skill_a.base_T_dgp


def example_tree(
    cell_config: CellConfig | None = None, insertion: str = "rrrl"
) -> py_trees.behaviour.Behaviour:
    """The machine-tending tree for ``cell_config`` (default: :func:`example_cell`), with the
    oracle skills of its first two stations: ``tendtree run
    tendtree.experiments.machine_tending:example_tree --cell examples/machine-tending.toml``."""
    cfg = cell_config or example_cell()
    if not cfg.station:
        raise ConfigError(
            "the machine-tending tree needs a cell with a second station ([[station]]) and "
            "input and output trays, e.g. --cell examples/machine-tending.toml"
        )
    skills = teach_skills(cfg)
    stations = ("A", cfg.station[0].name)
    cell = SimCell(cfg)
    depths = [cell.station(st).bore_depth for st in stations]
    tcfg = MachineTendingConfig(
        insert_a=InsertionConfig(bore_depth_m=depths[0]),
        insert_b=InsertionConfig(bore_depth_m=depths[1]),
    )
    return machine_tending_tree(
        skills[0],
        skills[1],
        place_target(cfg, skills[0]),
        insertion,
        stations=stations,
        namespace="/machine_tending",
        config=tcfg,
    )


@dataclass
class MachineTendingResult:
    """One machine-tending episode, judged by ground truth at every step.

    Attributes:
        success: all five steps correct.
        steps: step name -> correct (its node succeeded and the ground truth agrees).
        truth: step name -> what the ground truth found ("" when it agrees, else why not).
        tree_success: the tree's own verdict; reason: its failure reason ("" on success).
        max_force_n: station -> largest holder-side force during its insertion [N].
        offsets_mm: station -> its holder's displacement (x, y) [mm].
        episode_time_s: robot-clock duration [s]; seed: the episode's seed.
        recovered: failures the tree recovered from.
    """

    success: bool
    steps: dict[str, bool]
    truth: dict[str, str]
    tree_success: bool
    reason: str
    max_force_n: dict[str, float]
    offsets_mm: dict[str, tuple[float, float]]
    episode_time_s: float
    seed: int
    recovered: list[tuple[str, str]] = field(default_factory=list)

    def summary(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


class StepJudge:
    """A post-tick hook that judges each step by the cell's ground truth when its node ends."""

    def __init__(
        self,
        cell: SimCell,
        names: Sequence[str],
        stations: tuple[str, str],
        fraction: float,
    ) -> None:
        self.cell, self.names, self.stations, self.fraction = cell, tuple(names), stations, fraction
        self.truth: dict[str, str] = {}
        self.ended: dict[str, bool] = {}
        self.max_force = dict.fromkeys(stations, 0.0)
        self._nodes: dict[str, py_trees.behaviour.Behaviour] = {}

    def __call__(self, tree: py_trees.trees.BehaviourTree, robot: SimRobot) -> None:
        if not self._nodes:
            self._nodes = {n.name: n for n in tree.root.iterate() if n.name in self.names}
        for i, name in enumerate(self.names):
            node = self._nodes.get(name)
            if node is None or name in self.ended:
                continue
            if node.status is Status.RUNNING and i in (0, 2):
                st = self.stations[0 if i == 0 else 1]
                self.max_force[st] = max(self.max_force[st], self.cell.holder_force(st))
            if node.status in (Status.SUCCESS, Status.FAILURE):
                self.ended[name] = node.status is Status.SUCCESS
                self.truth[name] = self._check(i, robot)

    def _check(self, i: int, robot: SimRobot) -> str:
        t = judge(robot, self.fraction)
        if i in (0, 2):
            st = self.stations[0 if i == 0 else 1]
            s = t.stations[st]
            if not s.in_bore:
                return (
                    f"the part is not in {st}'s bore ({s.offset_from_bore_m * 1e3:.1f} mm from "
                    f"its axis, {s.seated_depth_m * 1e3:.1f} mm deep)"
                )
            return "" if t.released else "the part was not released"
        if i in (1, 3):
            st = self.stations[0 if i == 1 else 1]
            if not t.held:
                return "the part is not held"
            depth = t.stations[st].seated_depth_m
            return f"the part is still {depth * 1e3:.1f} mm deep in {st}" if depth > 0.0 else ""
        if not t.released:
            return "the part was not released"
        if t.slot != ("output_tray", 0):
            return f"the part does not stand in output slot 0 (it is at {t.slot})"
        return ""

    def verdicts(self) -> dict[str, bool]:
        return {n: bool(self.ended.get(n, False)) and self.truth.get(n) == "" for n in self.names}


def machine_tending_in_sim(
    cell_cfg: CellConfig,
    skills: tuple[TaughtSkill, TaughtSkill],
    insertion: str = "rrrl",
    *,
    offsets_mm: dict[str, tuple[float, float]] | None = None,
    namespace: str = "/machine_tending",
    timeout_s: float = 240.0,
    post_tick: Sequence[TickHook] = (),
) -> MachineTendingResult:
    """One episode of the machine-tending tree in a fresh cell built from ``cell_cfg``."""
    stations = ("A", cell_cfg.station[0].name)
    cell = SimCell(cell_cfg)
    robot = SimRobot(cell)
    depths = {st: cell.station(st).bore_depth for st in stations}
    icfg = {st: InsertionConfig(bore_depth_m=depths[st]) for st in stations}
    cfg = MachineTendingConfig(insert_a=icfg[stations[0]], insert_b=icfg[stations[1]])
    frac = cfg.insert_a.success_fraction
    tree = machine_tending_tree(
        skills[0],
        skills[1],
        place_target(cell_cfg, skills[0]),
        insertion,
        stations=stations,
        namespace=namespace,
        config=cfg,
    )
    names = step_names(stations)
    steps_judge = StepJudge(cell, names, stations, frac)
    try:
        run = run_tree(tree, robot, timeout_s=timeout_s, post_tick=[steps_judge, *post_tick])
    finally:
        robot.close()
    steps = steps_judge.verdicts()
    truth = {n: steps_judge.truth.get(n, "not reached") for n in names}
    return MachineTendingResult(
        success=all(steps.values()),
        steps=steps,
        truth=truth,
        tree_success=run.success,
        reason=run.reason,
        max_force_n=steps_judge.max_force,
        offsets_mm=offsets_mm or {},
        episode_time_s=run.duration_s,
        seed=int(cell_cfg.seed),
        recovered=run.recovered,
    )


_SKILLS: dict[int, tuple[TaughtSkill, TaughtSkill]] = {}


def trial(args: tuple[CellConfig, int, str]) -> MachineTendingResult:
    """Episode ``seed`` of the bench on ``cfg``: each holder displaced by its own 2-4 mm."""
    cfg, seed, insertion = args
    key = hash(cfg.to_toml(docs=False))
    if key not in _SKILLS:
        _SKILLS[key] = teach_skills(cfg)
    cell_cfg, offsets = displaced(cfg, seed)
    return machine_tending_in_sim(cell_cfg, _SKILLS[key], insertion, offsets_mm=offsets)


def run_machine_tending_bench(
    trials: int,
    *,
    cell_cfg: CellConfig | None = None,
    seed: int = 0,
    insertion: str = "rrrl",
    workers: int = 1,
    on_result: Callable[[int, int], None] | None = None,
    on_episode: Callable[[MachineTendingResult], None] | None = None,
    engine: Engine | None = None,
    store: TrialStore | None = None,
) -> list[MachineTendingResult]:
    """``trials`` episodes (seeds ``seed`` ... ``seed + trials - 1``) through ``engine``
    (default: ``workers`` local processes), streamed to ``store`` if given, in seed order;
    ``on_episode`` sees each result as it arrives (to keep a partial record). An episode that
    kept failing is a failed result whose reason is the error."""
    from tendtree.experiments import machine_tending_trials as mtt
    from tendtree.experiments.engine import Row, make_engine, run_job

    cfg = cell_cfg or example_cell()
    specs = [mtt.episode_spec(cfg, seed + i, insertion) for i in range(trials)]

    def arrived(i: int, row: Row) -> None:
        if on_episode:
            on_episode(mtt.result_of(row, specs[i]))

    rows = run_job(
        mtt.MachineTendingTrials(),
        {},
        specs,
        engine or make_engine("local", workers=workers),
        store=store,
        on_result=on_result,
        on_row=arrived,
    )
    return [mtt.result_of(r, s) for r, s in zip(rows, specs, strict=True)]


def bench_row(results: Sequence[MachineTendingResult], insertion: str) -> dict[str, Any]:
    """The bench.json row: ``successes`` (episodes with every step correct), ``trials``,
    ``max_force_n`` over all insertions, per-step counts, mean episode time."""
    names = list(dict.fromkeys(n for r in results for n in r.steps))  # an error row has none
    forces = [f for r in results for f in r.max_force_n.values() if math.isfinite(f)]
    return {
        "task": "machine-tending",
        "insertion": insertion,
        "trials": len(results),
        "successes": sum(r.success for r in results),
        "max_force_n": max(forces, default=float("nan")),
        "steps": {n: sum(r.steps.get(n, False) for r in results) for n in names},
        "mean_episode_time_s": float(np.mean([r.episode_time_s for r in results]))
        if results
        else float("nan"),
    }
