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
"insertion", "group", "successes", "trials", "wilson_low", "wilson_high", "max_force_n",
"p95_force_n", "mean_insert_time_s"}, ...], ...}``; the interval is the 95 % Wilson interval of
the success rate, the force figures are over the trials' maxima, the mean insertion time is
over successful trials; ``teaching`` is ``"skill"`` for a skill given as is).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, TypeAlias

import numpy as np
import py_trees

from tendtree.behaviours.insertion_leaves import check_insertions, default_insertions
from tendtree.experiments.bench_trials import (
    BenchTrials,
    Task,
    bench_context,
    result_of,
    task_spec,
)
from tendtree.experiments.engine import Engine, Row, make_engine, run_job
from tendtree.experiments.table2 import GROUPS, LOADED_SKILL
from tendtree.experiments.teach_sim import teach
from tendtree.experiments.tend_sim import TrialResult
from tendtree.sim.config import BaseErrorConfig, CellConfig
from tendtree.skills import taught_skill
from tendtree.skills.errors import ConfigError
from tendtree.skills.taught_skill import TaughtSkill
from tendtree.trees.teaching_methods import TEACHING_METHODS

if TYPE_CHECKING:
    from tendtree.experiments.trial_store import TrialStore

#: A skill as is, or the directory it was saved to (loaded where it is used).
SkillSource: TypeAlias = TaughtSkill | str | Path

#: Displacement range of the uncertainty group [mm] (the paper's δP).
OFFSET_RANGE_MM = (2.0, 4.0)
#: Largest displacement a bench draws [mm] (the holder's cup must still catch the part).
MAX_OFFSET_MM = 10.0


def check_offset_range(offset_range_mm: Sequence[float]) -> tuple[float, float]:
    """The uncertainty group's displacement range (lo, hi) [mm], checked.

    Raises:
        ConfigError: not two finite numbers with 0 <= lo <= hi <= MAX_OFFSET_MM.
    """
    rng = tuple(float(v) for v in offset_range_mm)
    if len(rng) != 2 or not all(np.isfinite(rng)) or not 0.0 <= rng[0] <= rng[1] <= MAX_OFFSET_MM:
        raise ConfigError(
            f"offset range must be two numbers 0 <= lo <= hi <= {MAX_OFFSET_MM:g} mm, "
            f"got {list(offset_range_mm)}"
        )
    return rng[0], rng[1]


def trial_cell(
    cell_cfg: CellConfig,
    group: str,
    seed: int,
    index: int,
    offset_range_mm: Sequence[float] = OFFSET_RANGE_MM,
) -> CellConfig:
    """The cell of trial ``index``: its own seed and, in the uncertainty group, the holder
    displaced by δP ∈ ``offset_range_mm`` (default [2, 4] mm) in a random horizontal direction.

    Raises:
        ConfigError: an unknown group, a bad offset range.
    """
    if group not in GROUPS:
        raise ConfigError(f"unknown group {group!r}; choose from {', '.join(GROUPS)}")
    lo, hi = check_offset_range(offset_range_mm)
    rng = np.random.default_rng([seed, index])
    cell_seed = int(rng.integers(0, 2**31 - 1))
    mag = rng.uniform(lo, hi)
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
    engine: Engine | None = None,
    store: TrialStore | None = None,
    policy: str = "",
    offset_range_mm: Sequence[float] = OFFSET_RANGE_MM,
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
        workers: parallel processes of the default engine (1: in this process).
        timeout_s: robot-clock budget of one episode [s].
        on_result: called with (done, total) after each trial (progress display).
        observe: gives every trial an observer (:data:`ObserverFactory`); the skills must then
            be given as directories (the observer is told the trial's skill directory).
        engine: where the trials run (default: ``make_engine("local", workers=workers)``).
        store: streams the rows to an output folder and resumes from it
            (:class:`~tendtree.experiments.trial_store.TrialStore`); finished trials found
            there are not run again.
        policy: the RRRL leaf's policy checkpoint ("" for the shipped one).
        offset_range_mm: the uncertainty group's displacement range [mm].

    Raises:
        ConfigError: bad counts, unknown group or insertion name, a skill given as is with
            ``observe``, a bad offset range.
    """
    if trials < 1 or workers < 1:
        raise ConfigError(f"trials and workers must be >= 1, got {trials}, {workers}")
    insertions = default_insertions() if insertions is None else tuple(insertions)
    check_insertions(insertions)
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
            trial_cell(cell_cfg, grp, seed, i, offset_range_mm),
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
    return run_tasks(
        tasks,
        skills,
        workers=workers,
        on_result=on_result,
        observe=observe,
        engine=engine,
        store=store,
    )


def run_tasks(
    tasks: Sequence[Task],
    skills: Mapping[str, SkillSource],
    *,
    workers: int = 1,
    on_result: Callable[[int, int], None] | None = None,
    observe: ObserverFactory | None = None,
    engine: Engine | None = None,
    store: TrialStore | None = None,
) -> list[tuple[Task, TrialResult]]:
    """Run bench tasks on ``engine`` (default: ``workers`` local processes; streamed to
    ``store``, if given) and return them with their results, in task order; ``skills`` gives
    each teaching method's skill (not needed by tasks that carry a ``skill_cell``). A trial
    that kept failing is a failed result whose reason is the error.

    Raises:
        ConfigError: a task of a teaching method with no skill, duplicate labels.
        ArtefactError: a skill directory that does not load.
    """
    loaded = {
        k: v if isinstance(v, TaughtSkill) else taught_skill.load(v)[0] for k, v in skills.items()
    }
    dirs = {k: str(Path(v).resolve()) for k, v in skills.items() if not isinstance(v, TaughtSkill)}
    missing = sorted({t.teaching for t in tasks if t.skill_cell is None} - set(loaded))
    if missing:
        raise ConfigError(f"tasks of teaching method(s) {', '.join(missing)} with no skill")
    context = bench_context(loaded, dirs)
    specs = [task_spec(t) for t in tasks]
    if store is not None:
        from tendtree.experiments.bench_report import CSV_FIELDS, csv_row

        by_key = {s["key"]: t for s, t in zip(specs, tasks, strict=True)}

        def stream_row(row: Row) -> dict[str, Any]:
            task = by_key[row["key"]]
            return csv_row(task, result_of(row, task))

        store.stream_csv(CSV_FIELDS, stream_row)
    engine = engine or make_engine("local", workers=workers)
    rows = run_job(BenchTrials(observe), context, specs, engine, store=store, on_result=on_result)
    return [(t, result_of(row, t)) for t, row in zip(tasks, rows, strict=True)]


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
