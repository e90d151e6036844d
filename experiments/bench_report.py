"""The outputs of a bench run (:mod:`tendtree.experiments.bench`): the rows of Table II, one CSV
row per trial, the holder-force curves, and bench.json."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tendtree.experiments.bench_trials import ERROR_REASON, Task
from tendtree.experiments.stats import wilson_interval
from tendtree.experiments.table2 import GROUPS, markdown_table, row_label
from tendtree.experiments.tend_sim import TrialResult
from tendtree.skills.jsonio import write_json


def _totals(rs: Sequence[TrialResult]) -> dict[str, Any]:
    """Successes, trials, the 95 % Wilson interval, the maximum and 95th percentile of the
    per-trial maximum holder-side force [N] and the mean insertion time of successes [s]."""
    k = int(sum(r.success for r in rs))
    lo, hi = wilson_interval(k, len(rs))
    forces = np.array([r.max_holder_force_n for r in rs])
    forces = forces[np.isfinite(forces)]  # a trial that ended in an error measured nothing
    times = [r.insert_time_s for r in rs if r.success]
    return {
        "successes": k,
        "trials": len(rs),
        "wilson_low": lo,
        "wilson_high": hi,
        "max_force_n": float(forces.max()) if forces.size else float("nan"),
        "p95_force_n": float(np.percentile(forces, 95)) if forces.size else float("nan"),
        "mean_insert_time_s": float(np.mean(times)) if times else None,
    }


def summarize(results: Sequence[tuple[Task, TrialResult]]) -> list[dict[str, Any]]:
    """One row per (teaching, insertion, group) in first-seen order with its totals (see
    :func:`_totals`); trials of a cell population add a ``cells`` list, each cell's totals."""
    rows: dict[tuple[str, str, str], list[tuple[Task, TrialResult]]] = {}
    for task, res in results:
        rows.setdefault((task.teaching, task.insertion, task.group), []).append((task, res))
    table = []
    for (teaching, ins, grp), trs in rows.items():
        row: dict[str, Any] = {"teaching": teaching, "insertion": ins, "group": grp}
        row |= _totals([r for _, r in trs])
        if any(t.cell_index >= 0 for t, _ in trs):
            cells: dict[int, list[TrialResult]] = {}
            for t, r in trs:
                cells.setdefault(t.cell_index, []).append(r)
            row["cells"] = [{"cell": c} | _totals(rs) for c, rs in sorted(cells.items())]
        table.append(row)
    return table


CSV_FIELDS = (
    "teaching",
    "insertion",
    "group",
    "cell",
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


def csv_row(task: Task, r: TrialResult) -> dict[str, Any]:
    """The trials.csv row of one trial."""
    return {
        "teaching": task.teaching,
        "insertion": task.insertion,
        "group": task.group,
        "cell": task.cell_index,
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
        w = csv.DictWriter(f, fieldnames=CSV_FIELDS)
        w.writeheader()
        for task, r in results:
            w.writerow(csv_row(task, r))
    plot_forces(results, out / "forces.png")
    ratios = [r.replay["ratio"] for _, r in results if "ratio" in r.replay]
    summary: dict[str, Any] = {
        "rows": rows,
        "replay_ratio_mean": float(np.mean(ratios)) if ratios else None,
        "errors": sum(r.reason.startswith(ERROR_REASON) for _, r in results),
        **(extra or {}),
    }
    write_json(str(out / "bench.json"), summary)
    write_json(json_path, summary)
    return summary
