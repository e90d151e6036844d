"""The execution-phase bench (the paper's Table II): insertion leaves x groups x seeded trials.

For every insertion leaf (``none``, ``spiral``, ``rrrl``) and group, ``trials`` independent
episodes run with :func:`tendtree.trees.tending.tend_in_sim`, each in its own simulator and
blackboard namespace:

- ``perfect``: the holder is where the robot believes it (the taught DFP as is);
- ``uncertainty``: the holder is displaced by δP ∈ [2, 4] mm in a random horizontal direction,
  unknown to the robot (a per-trial ``base_error.offset_mm``, the paper's execution error).

Trial ``i`` of a seed has the same cell seed and the same displacement for every leaf (paired
trials), drawn from ``numpy.random.default_rng([seed, i])``. Results do not depend on
``workers``: trials are independent and collected in task order.

Outputs (:func:`write_outputs`): ``table.md`` (Table II layout: successes per group and the
maximum holder-side contact force), ``trials.csv`` (one row per trial), ``forces.png``
(holder-side contact force during the insertion, like the paper's Figs. 7-8) and ``bench.json``
(``{"rows": [{"insertion", "group", "successes", "trials", "max_force_n",
"mean_insert_time_s"}, ...], ...}``; the mean insertion time is over successful trials).
"""

from __future__ import annotations

import csv
import multiprocessing as mp
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tendtree.sim.config import BaseErrorConfig, CellConfig
from tendtree.skills.errors import ConfigError
from tendtree.skills.taught_skill import TaughtSkill
from tendtree.trees.baselines import ROW_LABELS
from tendtree.trees.common import write_json
from tendtree.trees.tending import INSERTIONS, TrialResult, tend_in_sim

GROUPS = ("perfect", "uncertainty")
#: Displacement range of the uncertainty group [mm] (the paper's δP).
OFFSET_RANGE_MM = (2.0, 4.0)


@dataclass(frozen=True)
class Task:
    """One trial to run: which leaf, which group, which index, in which cell."""

    insertion: str
    group: str
    index: int
    cell: CellConfig
    timeout_s: float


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


_SKILL: TaughtSkill | None = None


def _init_worker(skill: TaughtSkill) -> None:
    global _SKILL
    os.environ.setdefault("MUJOCO_GL", "egl")
    _SKILL = skill


def _run(task: Task) -> TrialResult:
    assert _SKILL is not None, "worker not initialised"
    ns = f"/bench/{task.insertion}/{task.group}/{task.index}"
    return tend_in_sim(_SKILL, task.cell, task.insertion, namespace=ns, timeout_s=task.timeout_s)


def run_bench(
    skill: TaughtSkill,
    cell_cfg: CellConfig,
    *,
    insertions: Sequence[str] = INSERTIONS,
    groups: Sequence[str] = GROUPS,
    trials: int = 20,
    seed: int = 0,
    workers: int = 1,
    timeout_s: float = 120.0,
    on_result: Callable[[int, int], None] | None = None,
) -> list[tuple[Task, TrialResult]]:
    """Run every (insertion, group, trial) and return the results in task order.

    Args:
        skill: the taught skill (taught once, in the cell as configured).
        cell_cfg: the base cell; each trial gets its own seed and displacement.
        insertions: insertion leaf names.
        groups: groups to run ("perfect", "uncertainty").
        trials: trials per (insertion, group).
        seed: bench seed.
        workers: parallel processes (1: in this process). Uses the "spawn" context.
        timeout_s: robot-clock budget of one episode [s].
        on_result: called with (done, total) after each trial (progress display).

    Raises:
        ConfigError: bad counts, unknown group or insertion name.
    """
    if trials < 1 or workers < 1:
        raise ConfigError(f"trials and workers must be >= 1, got {trials}, {workers}")
    for name in insertions:
        if name not in INSERTIONS:
            raise ConfigError(f"unknown insertion {name!r}; choose from {', '.join(INSERTIONS)}")
    tasks = [Task(ins, grp, i, trial_cell(cell_cfg, grp, seed, i), timeout_s)
             for ins in insertions for grp in groups for i in range(trials)]
    out: list[TrialResult] = []
    if workers == 1:
        _init_worker(skill)
        for k, task in enumerate(tasks):
            out.append(_run(task))
            if on_result:
                on_result(k + 1, len(tasks))
    else:
        os.environ.setdefault("MUJOCO_GL", "egl")
        ctx = mp.get_context("spawn")
        with ctx.Pool(workers, initializer=_init_worker, initargs=(skill,)) as pool:
            for k, res in enumerate(pool.imap(_run, tasks, chunksize=1)):
                out.append(res)
                if on_result:
                    on_result(k + 1, len(tasks))
    return list(zip(tasks, out, strict=True))


def summarize(results: Sequence[tuple[Task, TrialResult]]) -> list[dict[str, Any]]:
    """One row per (insertion, group) in first-seen order: successes, trials, the maximum
    holder-side contact force [N] and the mean insertion time of successful trials [s]."""
    rows: dict[tuple[str, str], list[TrialResult]] = {}
    for task, res in results:
        rows.setdefault((task.insertion, task.group), []).append(res)
    table = []
    for (ins, grp), rs in rows.items():
        times = [r.insert_time_s for r in rs if r.success]
        table.append({
            "insertion": ins,
            "group": grp,
            "successes": int(sum(r.success for r in rs)),
            "trials": len(rs),
            "max_force_n": float(max(r.max_holder_force_n for r in rs)),
            "mean_insert_time_s": float(np.mean(times)) if times else None,
        })
    return table


def markdown_table(rows: Sequence[dict[str, Any]]) -> str:
    """Table II: success per group and the maximum contact force, one line per leaf."""
    groups = [g for g in GROUPS if any(r["group"] == g for r in rows)]
    leaves = list(dict.fromkeys(r["insertion"] for r in rows))
    head = "| Execution phase | " + " | ".join(f"Success {g}" for g in groups) + \
        " | Max contact force | Mean insertion time |"
    lines = [head, "|" + "---|" * (len(groups) + 3)]
    for leaf in leaves:
        mine = {r["group"]: r for r in rows if r["insertion"] == leaf}
        cells = [f"{mine[g]['successes']}/{mine[g]['trials']}" if g in mine else "–"
                 for g in groups]
        force = max(r["max_force_n"] for r in mine.values())
        times = [r["mean_insert_time_s"] for r in mine.values() if r["mean_insert_time_s"]]
        t = f"{np.mean(times):.1f} s" if times else "–"
        lines.append(f"| {ROW_LABELS.get(leaf, leaf)} | " + " | ".join(cells) +
                     f" | {force:.1f} N | {t} |")
    return "\n".join(lines) + "\n"


_CSV_FIELDS = ("insertion", "group", "index", "seed", "offset_x_mm", "offset_y_mm", "success",
               "seated_depth_mm", "released", "tree_success", "max_holder_force_n",
               "max_wrist_force_n", "insert_time_s", "episode_time_s", "replay_ratio",
               "guard_tripped", "reason")


def _csv_row(task: Task, r: TrialResult) -> dict[str, Any]:
    return {
        "insertion": task.insertion, "group": task.group, "index": task.index, "seed": r.seed,
        "offset_x_mm": f"{r.offset_mm[0]:.3f}", "offset_y_mm": f"{r.offset_mm[1]:.3f}",
        "success": int(r.success), "seated_depth_mm": f"{r.seated_depth_m * 1e3:.3f}",
        "released": int(r.released), "tree_success": int(r.tree_success),
        "max_holder_force_n": f"{r.max_holder_force_n:.3f}",
        "max_wrist_force_n": f"{r.max_wrist_force_n:.3f}",
        "insert_time_s": f"{r.insert_time_s:.3f}", "episode_time_s": f"{r.episode_time_s:.3f}",
        "replay_ratio": f"{r.replay.get('ratio', float('nan')):.4f}",
        "guard_tripped": r.guard_tripped, "reason": r.reason,
    }


def plot_forces(results: Sequence[tuple[Task, TrialResult]], path: Path,
                max_curves: int = 10) -> None:
    """Holder-side contact force during the insertion, one panel per (leaf, group)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = list(dict.fromkeys((t.insertion, t.group) for t, _ in results))
    leaves = list(dict.fromkeys(k[0] for k in keys))
    groups = [g for g in GROUPS if any(k[1] == g for k in keys)]
    fig, axes = plt.subplots(len(groups), len(leaves), squeeze=False, sharey=True,
                             figsize=(4.0 * len(leaves), 2.8 * len(groups)))
    for i, g in enumerate(groups):
        for j, leaf in enumerate(leaves):
            ax = axes[i][j]
            curves = [r for t, r in results if t.insertion == leaf and t.group == g][:max_curves]
            for r in curves:
                ax.plot(r.force_t * 1e3, r.force_n, lw=0.8,
                        color="tab:green" if r.success else "tab:red", alpha=0.8)
            ax.set_title(f"{ROW_LABELS.get(leaf, leaf)}\n{g}", fontsize=9)
            ax.set_xlabel("time since insertion start [ms]")
            if j == 0:
                ax.set_ylabel("holder contact force [N]")
            ax.grid(alpha=0.3)
    fig.suptitle("Contact force during execution (green: success, red: failure)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_outputs(results: Sequence[tuple[Task, TrialResult]], out_dir: str | Path,
                  json_path: str | None = None,
                  extra: dict[str, Any] | None = None) -> dict[str, Any]:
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
    summary: dict[str, Any] = {"rows": rows,
                               "replay_ratio_mean": float(np.mean(ratios)) if ratios else None,
                               **(extra or {})}
    write_json(str(out / "bench.json"), summary)
    write_json(json_path, summary)
    return summary
