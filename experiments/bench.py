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

Outputs (:func:`write_outputs`): ``table.md`` (Table II layout: successes per group and the
maximum holder-side contact force, the paper's figures beside its rows), ``trials.csv`` (one row
per trial), ``forces.png`` (holder-side contact force during the insertion, like the paper's
Figs. 7-8) and ``bench.json`` (``{"rows": [{"teaching", "insertion", "group", "successes",
"trials", "max_force_n", "mean_insert_time_s"}, ...], ...}``; the mean insertion time is over
successful trials; ``teaching`` is ``"skill"`` for a skill given as is).
"""

from __future__ import annotations

import csv
import multiprocessing as mp
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, TypeAlias

import numpy as np
import py_trees

from tendtree.behaviours.insertion_leaves import insertion_names
from tendtree.experiments.table2 import GROUPS, LOADED_SKILL, markdown_table, row_label
from tendtree.experiments.teach_sim import teach
from tendtree.experiments.tend_sim import TrialResult, tend_in_sim
from tendtree.sim.config import BaseErrorConfig, CellConfig
from tendtree.skills import taught_skill
from tendtree.skills.errors import ConfigError
from tendtree.skills.jsonio import write_json
from tendtree.skills.taught_skill import TaughtSkill
from tendtree.trees.teaching_methods import TEACHING_METHODS

#: A skill as is, or the directory it was saved to (loaded where it is used).
SkillSource: TypeAlias = TaughtSkill | str | Path

#: Displacement range of the uncertainty group [mm] (the paper's δP).
OFFSET_RANGE_MM = (2.0, 4.0)


@dataclass(frozen=True)
class Task:
    """One trial to run: which leaf, which group, which index, in which cell, with the skill
    of which teaching method; ``label`` names the trial (``spiral-uncertainty-007``)."""

    insertion: str
    group: str
    index: int
    cell: CellConfig
    timeout_s: float
    teaching: str = LOADED_SKILL
    label: str = ""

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


def _run(task: Task) -> TrialResult:
    def tend(post_tick: Sequence[Any] = ()) -> TrialResult:
        return tend_in_sim(
            _skill(task.teaching),
            task.cell,
            task.insertion,
            namespace=task.namespace,
            timeout_s=task.timeout_s,
            post_tick=post_tick,
        )

    if not _OBSERVE:
        return tend()
    with _OBSERVE[0](task, _SKILL_DIRS[task.teaching]) as obs:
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
        )
        for teaching in skills
        for ins in insertions
        for grp in groups
        for i in range(trials)
    ]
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


def summarize(results: Sequence[tuple[Task, TrialResult]]) -> list[dict[str, Any]]:
    """One row per (teaching, insertion, group) in first-seen order: successes, trials, the
    maximum holder-side contact force [N] and the mean insertion time of successful trials [s]."""
    rows: dict[tuple[str, str, str], list[TrialResult]] = {}
    for task, res in results:
        rows.setdefault((task.teaching, task.insertion, task.group), []).append(res)
    table = []
    for (teaching, ins, grp), rs in rows.items():
        times = [r.insert_time_s for r in rs if r.success]
        table.append(
            {
                "teaching": teaching,
                "insertion": ins,
                "group": grp,
                "successes": int(sum(r.success for r in rs)),
                "trials": len(rs),
                "max_force_n": float(max(r.max_holder_force_n for r in rs)),
                "mean_insert_time_s": float(np.mean(times)) if times else None,
            }
        )
    return table


_CSV_FIELDS = (
    "teaching",
    "insertion",
    "group",
    "index",
    "seed",
    "offset_x_mm",
    "offset_y_mm",
    "success",
    "seated_depth_mm",
    "released",
    "tree_success",
    "max_holder_force_n",
    "max_wrist_force_n",
    "insert_time_s",
    "episode_time_s",
    "replay_ratio",
    "guard_tripped",
    "reason",
)


def _csv_row(task: Task, r: TrialResult) -> dict[str, Any]:
    return {
        "teaching": task.teaching,
        "insertion": task.insertion,
        "group": task.group,
        "index": task.index,
        "seed": r.seed,
        "offset_x_mm": f"{r.offset_mm[0]:.3f}",
        "offset_y_mm": f"{r.offset_mm[1]:.3f}",
        "success": int(r.success),
        "seated_depth_mm": f"{r.seated_depth_m * 1e3:.3f}",
        "released": int(r.released),
        "tree_success": int(r.tree_success),
        "max_holder_force_n": f"{r.max_holder_force_n:.3f}",
        "max_wrist_force_n": f"{r.max_wrist_force_n:.3f}",
        "insert_time_s": f"{r.insert_time_s:.3f}",
        "episode_time_s": f"{r.episode_time_s:.3f}",
        "replay_ratio": f"{r.replay.get('ratio', float('nan')):.4f}",
        "guard_tripped": r.guard_tripped,
        "reason": r.reason,
    }


def plot_forces(
    results: Sequence[tuple[Task, TrialResult]], path: Path, max_curves: int = 10
) -> None:
    """Holder-side contact force during the insertion, one panel per (teaching, leaf) and
    group."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = list(dict.fromkeys(((t.teaching, t.insertion), t.group) for t, _ in results))
    leaves = list(dict.fromkeys(k[0] for k in keys))
    groups = [g for g in GROUPS if any(k[1] == g for k in keys)]
    fig, axes = plt.subplots(
        len(groups),
        len(leaves),
        squeeze=False,
        sharey=True,
        figsize=(4.0 * len(leaves), 2.8 * len(groups)),
    )
    for i, g in enumerate(groups):
        for j, leaf in enumerate(leaves):
            ax = axes[i][j]
            curves = [r for t, r in results if (t.teaching, t.insertion) == leaf and t.group == g][
                :max_curves
            ]
            for r in curves:
                ax.plot(
                    r.force_t * 1e3,
                    r.force_n,
                    lw=0.8,
                    color="tab:green" if r.success else "tab:red",
                    alpha=0.8,
                )
            ax.set_title(f"{row_label(*leaf)}\n{g}", fontsize=9)
            ax.set_xlabel("time since insertion start [ms]")
            if j == 0:
                ax.set_ylabel("holder contact force [N]")
            ax.grid(alpha=0.3)
    fig.suptitle("Contact force during execution (green: success, red: failure)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_outputs(
    results: Sequence[tuple[Task, TrialResult]],
    out_dir: str | Path,
    json_path: str | None = None,
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Write table.md, trials.csv, forces.png and bench.json into ``out_dir`` (and the JSON
    summary also to ``json_path``); returns the summary."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows = summarize(results)
    (out / "table.md").write_text(markdown_table(rows))
    with open(out / "trials.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=_CSV_FIELDS)
        w.writeheader()
        for task, r in results:
            w.writerow(_csv_row(task, r))
    plot_forces(results, out / "forces.png")
    ratios = [r.replay["ratio"] for _, r in results if "ratio" in r.replay]
    summary: dict[str, Any] = {
        "rows": rows,
        "replay_ratio_mean": float(np.mean(ratios)) if ratios else None,
        **(extra or {}),
    }
    write_json(str(out / "bench.json"), summary)
    write_json(json_path, summary)
    return summary
