"""The execution-phase bench (the paper's Table II): insertion leaves x groups x seeded trials.

For every insertion leaf (``none``, ``spiral``, ``rrrl``) and group, ``trials`` independent
episodes run with :func:`tendtree.experiments.tend_sim.tend_in_sim`, each in its own simulator and
blackboard namespace:

- ``perfect``: the holder is where the robot believes it (the taught DFP as is);
- ``uncertainty``: the holder is displaced by δP ∈ [2, 4] mm in a random horizontal direction,
  unknown to the robot (a per-trial ``base_error.offset_mm``, the paper's execution error).

Trial ``i`` of a seed has the same cell seed and the same displacement for every leaf (paired
trials), drawn from ``numpy.random.default_rng([seed, i])``. Results do not depend on
``workers``: trials are independent and collected in task order.

The skill may come from several teaching methods (``skills={"ibvs": dir, "pendant": dir}``,
see :func:`teach_skills`): every leaf and group then runs with every taught skill, on the same
paired cells. A skill given as a directory is loaded in each worker (nothing is pickled). An
``observe`` factory gives every trial an observer (the CLI's ``--log`` passes one that writes an
episode log per trial, named by the trial's label ``spiral-uncertainty-007``, prefixed by the
teaching method when there are several, which ``tendtree log replay`` re-runs); this module
knows nothing of logs.

Outputs (:func:`tendtree.experiments.bench_report.write_outputs`): ``table.md`` (Table II layout:
successes per group and the maximum holder-side contact force, the paper's figures beside its
rows), ``trials.csv`` (one row per trial), ``forces.png`` (holder-side contact force during the
insertion, like the paper's Figs. 7-8) and ``bench.json`` (``{"rows": [{"teaching",
"insertion", "group", "successes", "trials", "max_force_n", "mean_insert_time_s"}, ...],
...}``; the mean insertion time is over successful trials; ``teaching`` is ``"skill"`` for a
skill given as is).
"""

from __future__ import annotations

import multiprocessing as mp
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, TypeAlias

import numpy as np
import py_trees

from tendtree.behaviours.insertion_leaves import insertion_names
from tendtree.experiments.table2 import GROUPS, LOADED_SKILL
from tendtree.experiments.teach_sim import teach
from tendtree.experiments.tend_sim import TrialResult, tend_in_sim
from tendtree.sim.cell import SimCell
from tendtree.sim.config import BaseErrorConfig, CellConfig
from tendtree.sim.oracle import oracle_skill
from tendtree.skills import taught_skill
from tendtree.skills.errors import ConfigError
from tendtree.skills.taught_skill import TaughtSkill
from tendtree.trees.teaching_methods import TEACHING_METHODS

#: A skill as is, or the directory it was saved to (loaded where it is used).
SkillSource: TypeAlias = TaughtSkill | str | Path

#: Displacement range of the uncertainty group [mm] (the paper's δP).
OFFSET_RANGE_MM = (2.0, 4.0)


@dataclass(frozen=True)
class Task:
    """One trial to run: which leaf, which group, which index, in which cell, with the skill
    of which teaching method; ``label`` names the trial (``spiral-uncertainty-007``).

    A trial of a cell population (:mod:`tendtree.experiments.population_bench`) names the
    drawn cell it belongs to (``cell_index``) and, for the oracle skill, the cell that skill is
    built from (``skill_cell``: the trial then needs no skill of its teaching method).
    ``policy`` is the RRRL leaf's checkpoint ("" for the shipped policy)."""

    insertion: str
    group: str
    index: int
    cell: CellConfig
    timeout_s: float
    teaching: str = LOADED_SKILL
    label: str = ""
    skill_cell: CellConfig | None = None
    cell_index: int = -1
    policy: str = ""

    @property
    def namespace(self) -> str:
        return f"/bench/{self.teaching}/{self.insertion}/{self.group}/{self.index}"


def trial_cell(cell_cfg: CellConfig, group: str, seed: int, index: int) -> CellConfig:
    """The cell of trial ``index``: its own seed and, in the uncertainty group, the holder
    displaced by δP ∈ [2, 4] mm in a random horizontal direction.

    Raises:
        ConfigError: an unknown group.
    """
    if group not in GROUPS:
        raise ConfigError(f"unknown group {group!r}; choose from {', '.join(GROUPS)}")
    rng = np.random.default_rng([seed, index])
    cell_seed = int(rng.integers(0, 2**31 - 1))
    mag = rng.uniform(*OFFSET_RANGE_MM)
    ang = rng.uniform(0.0, 2.0 * np.pi)
    off = (0.0, 0.0) if group == "perfect" else (float(mag * np.cos(ang)), float(mag * np.sin(ang)))
    return cell_cfg.replace(seed=cell_seed, base_error=BaseErrorConfig(offset_mm=off))


class TrialObserver(Protocol):
    """What watches one trial (an episode log, for instance): a post-tick hook and a close."""

    def on_tick(self, tree: py_trees.trees.BehaviourTree, robot: Any) -> None: ...

    def close(
        self, result: Any = None, metrics: dict[str, Any] | None = None, error: str | None = None
    ) -> None: ...

    def __enter__(self) -> TrialObserver: ...

    def __exit__(self, exc_type: Any, exc: BaseException | None, tb: Any) -> None: ...


#: ``observe(task, skill_dir) -> TrialObserver``, called in the process that runs the trial: a
#: module-level function or a ``functools.partial`` of one (it goes to the worker processes).
ObserverFactory = Callable[[Task, str], TrialObserver]

#: Per process: the skill of each teaching method (loaded on first use), its directory (named
#: by the observers, e.g. for a log's replay) and the observer factory.
_SKILLS: dict[str, SkillSource] = {}
_SKILL_DIRS: dict[str, str] = {}
_OBSERVE: list[ObserverFactory] = []


def _init_worker(skills: Mapping[str, SkillSource], observe: ObserverFactory | None) -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    _SKILLS.clear()
    _SKILLS.update(skills)
    _SKILL_DIRS.clear()
    _SKILL_DIRS.update(
        {k: str(Path(v).resolve()) for k, v in skills.items() if not isinstance(v, TaughtSkill)}
    )
    _OBSERVE[:] = [] if observe is None else [observe]


def _skill(teaching: str) -> TaughtSkill:
    src = _SKILLS.get(teaching)
    assert src is not None, f"worker not initialised with a {teaching!r} skill"
    if not isinstance(src, TaughtSkill):
        src = taught_skill.load(src)[0]
        _SKILLS[teaching] = src  # loaded once per process
    return src


#: Per process: the oracle skills of the population cells seen so far (by cell).
_ORACLE_SKILLS: dict[CellConfig, TaughtSkill] = {}


def _task_skill(task: Task) -> TaughtSkill:
    if task.skill_cell is None:
        return _skill(task.teaching)
    skill = _ORACLE_SKILLS.get(task.skill_cell)
    if skill is None:
        if len(_ORACLE_SKILLS) > 64:
            _ORACLE_SKILLS.clear()
        skill = _ORACLE_SKILLS[task.skill_cell] = oracle_skill(SimCell(task.skill_cell))
    return skill


def _run(task: Task) -> TrialResult:
    """One trial: a pure function of the task (skill, cell, leaf, group, seed) and the skills
    the process was given."""

    leaf = {"policy_path": task.policy} if task.policy and task.insertion == "rrrl" else {}

    def tend(post_tick: Sequence[Any] = ()) -> TrialResult:
        return tend_in_sim(
            _task_skill(task),
            task.cell,
            task.insertion,
            namespace=task.namespace,
            timeout_s=task.timeout_s,
            post_tick=post_tick,
            **({"leaf": leaf} if leaf else {}),
        )

    if not _OBSERVE:
        return tend()
    with _OBSERVE[0](task, _SKILL_DIRS.get(task.teaching, "")) as obs:
        res = tend([obs.on_tick])
        obs.close(res, res.summary())
    return res


def _skill_sources(skill: SkillSource | Mapping[str, SkillSource]) -> dict[str, SkillSource]:
    if isinstance(skill, Mapping):
        if not skill:
            raise ConfigError("no skill to tend with: the skills mapping is empty")
        return dict(skill)
    return {LOADED_SKILL: skill}


def run_bench(
    skill: SkillSource | Mapping[str, SkillSource],
    cell_cfg: CellConfig,
    *,
    insertions: Sequence[str] | None = None,
    groups: Sequence[str] = GROUPS,
    trials: int = 20,
    seed: int = 0,
    workers: int = 1,
    timeout_s: float = 120.0,
    on_result: Callable[[int, int], None] | None = None,
    observe: ObserverFactory | None = None,
    policy: str = "",
) -> list[tuple[Task, TrialResult]]:
    """Run every (teaching, insertion, group, trial) and return the results in task order.

    Args:
        skill: the taught skill (taught once, in the cell as configured) or its directory;
            or teaching method → skill or directory, to compare teaching methods.
        cell_cfg: the base cell; each trial gets its own seed and displacement.
        insertions: insertion leaf names.
        groups: groups to run ("perfect", "uncertainty").
        trials: trials per (insertion, group).
        seed: bench seed.
        workers: parallel processes (1: in this process). Uses the "spawn" context.
        timeout_s: robot-clock budget of one episode [s].
        on_result: called with (done, total) after each trial (progress display).
        observe: gives every trial an observer (:data:`ObserverFactory`); the skills must then
            be given as directories (the observer is told the trial's skill directory).
        policy: the RRRL leaf's policy checkpoint ("" for the shipped one).

    Raises:
        ConfigError: bad counts, unknown group or insertion name, a skill given as is with
            ``observe``.
    """
    if trials < 1 or workers < 1:
        raise ConfigError(f"trials and workers must be >= 1, got {trials}, {workers}")
    known = insertion_names()
    insertions = known if insertions is None else tuple(insertions)
    for name in insertions:
        if name not in known:
            raise ConfigError(f"unknown insertion {name!r}; choose from {', '.join(known)}")
    skills = _skill_sources(skill)
    if observe is not None:
        in_memory = [k for k, v in skills.items() if isinstance(v, TaughtSkill)]
        if in_memory:
            raise ConfigError(
                f"observing the trials needs the skill(s) {', '.join(in_memory)} as saved "
                "directories (an episode log names its skill for the replay); save them "
                "with tendtree.skills.taught_skill.save and pass the paths"
            )
    several = len(skills) > 1

    def label(teaching: str, ins: str, grp: str, i: int) -> str:
        return (f"{teaching}-" if several else "") + f"{ins}-{grp}-{i:03d}"

    tasks = [
        Task(
            ins,
            grp,
            i,
            trial_cell(cell_cfg, grp, seed, i),
            timeout_s,
            teaching,
            label(teaching, ins, grp, i),
            policy=str(policy) if policy else "",
        )
        for teaching in skills
        for ins in insertions
        for grp in groups
        for i in range(trials)
    ]
    return run_tasks(tasks, skills, workers=workers, on_result=on_result, observe=observe)


def run_tasks(
    tasks: Sequence[Task],
    skills: Mapping[str, SkillSource],
    *,
    workers: int = 1,
    on_result: Callable[[int, int], None] | None = None,
    observe: ObserverFactory | None = None,
) -> list[tuple[Task, TrialResult]]:
    """Run ``tasks`` (in this process or ``workers`` spawned ones) and return them with their
    results, in task order; ``skills`` gives each teaching method's skill (not needed by
    tasks that carry a ``skill_cell``)."""
    out: list[TrialResult] = []
    if workers == 1:
        _init_worker(skills, observe)
        for k, task in enumerate(tasks):
            out.append(_run(task))
            if on_result:
                on_result(k + 1, len(tasks))
    else:
        os.environ.setdefault("MUJOCO_GL", "egl")
        ctx = mp.get_context("spawn")
        with ctx.Pool(workers, initializer=_init_worker, initargs=(skills, observe)) as pool:
            for k, res in enumerate(pool.imap(_run, tasks, chunksize=1)):
                out.append(res)
                if on_result:
                    on_result(k + 1, len(tasks))
    return list(zip(tasks, out, strict=True))


def teach_skills(
    cell_cfg: CellConfig,
    methods: Sequence[str],
    seed: int,
    out_dir: str | Path,
    on_taught: Callable[[str, Any], None] | None = None,
) -> tuple[dict[str, Path], list[dict[str, Any]]]:
    """Teach once with each method (seeded) and save each skill to ``out_dir/<method>``.

    Args:
        cell_cfg: the cell to teach in (its seed is replaced by ``seed``).
        methods: names in :data:`tendtree.trees.teaching_methods.TEACHING_METHODS`.
        seed: the teaching seed of every method.
        out_dir: parent folder of the skill directories.
        on_taught: called with (method, TeachResult) after each teaching.

    Returns:
        (method → skill directory, for the methods that succeeded; every method's metrics,
        in the shape :func:`tendtree.experiments.table1.row` reads).

    Raises:
        ConfigError: an unknown method name.
    """
    unknown = [m for m in methods if m not in TEACHING_METHODS]
    if unknown:
        raise ConfigError(
            f"unknown teaching method(s) {', '.join(unknown)}; valid: {', '.join(TEACHING_METHODS)}"
        )
    dirs: dict[str, Path] = {}
    runs: list[dict[str, Any]] = []
    for method in dict.fromkeys(methods):
        target = Path(out_dir) / method
        res = teach(method, cell_cfg, int(seed), target)
        m = {k: v for k, v in res.metrics.items() if k != "holder_force_curve"}
        m |= {"method": method, "seed": int(seed), "success": bool(res.success)}
        runs.append(m)
        if res.success:
            dirs[method] = Path(m.get("skill_dir", target))
        if on_taught is not None:
            on_taught(method, res)
    return dirs, runs
