"""Table I of the paper in the simulated cell: teaching time and maximum contact force during
teaching, per teaching method, over seeded runs; next to the paper's figures.

    python -m tendtree.experiments.table1 --seeds 5 --out results/table1

writes ``table1.md``, ``table1.csv``, ``table1.json`` (rows) and ``runs.json`` (every run's
metrics). A row is::

    {"teaching", "runs", "successes", "time_s_min", "time_s_max", "time_s_mean",
     "max_force_n_min", "max_force_n_max", "max_force_n_mean", "dfp_error_mm_mean",
     "dfp_error_mm_max", "dfp_error_z_mm_mean", "attempts_mean",
     "paper_time_s", "paper_max_force_n"}

Every figure is one of :func:`tendtree.experiments.teaching_metrics.teaching_metrics`, defined
the same way for every method (:data:`DEFINITIONS`, printed under the table). Statistics are
over the successful runs.
"""

from __future__ import annotations

import argparse
import csv
import io
import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tendtree.experiments.teach_sim import teach
from tendtree.sim.config import CellConfig
from tendtree.skills.jsonio import write_json
from tendtree.trees.teaching_methods import TEACHING_METHODS

#: The paper's Table I: (time cost [s], maximum contact force [N]) ranges over four volunteers.
PAPER_TABLE1: dict[str, tuple[tuple[float, float], tuple[float, float]]] = {
    "pendant": ((60.0, 120.0), (15.0, 50.0)),
    "hand-guiding": ((15.0, 42.0), (30.0, 60.0)),
    "ibvs": ((23.0, 30.0), (3.0, 10.0)),
}
#: How each figure of the table is defined (printed under it).
DEFINITIONS = (
    "time: the teaching time, the span of the trajectory recorded while the person moves the "
    "part from the DGP to the DFP (IBVS following, pendant jogging or hand-guiding) [s]",
    "max force: the largest contact force on the robot's links and tool while the person "
    "teaches, or on the holder over the whole run, whichever is larger (ground truth) [N]",
    "DFP error: the taught DFP against the TCP pose that seats the part as grasped at the DGP "
    "[mm]; z offset: its base-frame z component (< 0: taught too deep, the cup was pressed)",
    "attempts: insertion attempts of the simulated person (guided methods only)",
)
#: Row fields, in order.
FIELDS = (
    "teaching",
    "runs",
    "successes",
    "time_s_min",
    "time_s_max",
    "time_s_mean",
    "max_force_n_min",
    "max_force_n_max",
    "max_force_n_mean",
    "dfp_error_mm_mean",
    "dfp_error_mm_max",
    "dfp_error_z_mm_mean",
    "attempts_mean",
    "paper_time_s",
    "paper_max_force_n",
)


def _stat(values: Sequence[float], fn: Any) -> float:
    return float(fn(values)) if len(values) else math.nan


def row(method: str, runs: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """One Table I row from the metrics of ``runs`` of ``method``."""
    ok = [m for m in runs if m.get("success")]
    t = [float(m["teach_time_s"]) for m in ok]
    f = [float(m["max_contact_force_n"]) for m in ok]
    e = [float(m["dfp_error_mm"]) for m in ok]
    z = [float(m["dfp_error_xyz_mm"][2]) for m in ok]
    a = [float(m["attempts"]) for m in ok if m.get("attempts") is not None]
    paper = PAPER_TABLE1.get(method)
    return {
        "teaching": method,
        "runs": len(runs),
        "successes": len(ok),
        "time_s_min": _stat(t, np.min),
        "time_s_max": _stat(t, np.max),
        "time_s_mean": _stat(t, np.mean),
        "max_force_n_min": _stat(f, np.min),
        "max_force_n_max": _stat(f, np.max),
        "max_force_n_mean": _stat(f, np.mean),
        "dfp_error_mm_mean": _stat(e, np.mean),
        "dfp_error_mm_max": _stat(e, np.max),
        "dfp_error_z_mm_mean": _stat(z, np.mean),
        "attempts_mean": _stat(a, np.mean),
        "paper_time_s": None if paper is None else f"{paper[0][0]:g}–{paper[0][1]:g}",
        "paper_max_force_n": None if paper is None else f"{paper[1][0]:g}–{paper[1][1]:g}",
    }


def measure(
    cell_cfg: CellConfig,
    methods: Iterable[str] = tuple(TEACHING_METHODS),
    seeds: Iterable[int] = range(5),
    out_dir: str | Path | None = None,
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Teach with every method for every seed; returns (rows, per-run metrics).

    Args:
        cell_cfg: the cell (each run replaces its seed).
        methods: names in :data:`TEACHING_METHODS`.
        seeds: run seeds.
        out_dir: when given, each run's skill is saved under ``out_dir/<method>/seed<k>``.
    """
    rows, runs = [], []
    for method in methods:
        ms = []
        for seed in seeds:
            skill_dir = None if out_dir is None else Path(out_dir) / method / f"seed{seed}"
            res = teach(method, cell_cfg, int(seed), skill_dir)
            m = {k: v for k, v in res.metrics.items() if k != "holder_force_curve"}
            ms.append(m)
        runs.extend(ms)
        rows.append(row(method, ms))
    return rows, runs


def _fmt_range(lo: float, hi: float, unit: str) -> str:
    if math.isnan(lo):
        return "—"
    nd = 1 if hi < 10.0 else 0
    return f"{lo:.{nd}f}–{hi:.{nd}f} {unit}"


def to_markdown(rows: Sequence[dict[str, Any]]) -> str:
    """Table I as Markdown, the simulated figures next to the paper's."""
    out = [
        "| Teaching | runs (ok) | time, sim | time, paper | max force, sim | max force, paper "
        "| DFP error mean (max) | DFP z offset mean | attempts |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        out.append(
            f"| {_label(r['teaching'])} | {r['runs']} ({r['successes']}) "
            f"| {_fmt_range(r['time_s_min'], r['time_s_max'], 's')} | {r['paper_time_s'] or '—'} s "
            f"| {_fmt_range(r['max_force_n_min'], r['max_force_n_max'], 'N')} "
            f"| {r['paper_max_force_n'] or '—'} N "
            f"| {r['dfp_error_mm_mean']:.2f} ({r['dfp_error_mm_max']:.2f}) mm "
            f"| {r['dfp_error_z_mm_mean']:+.2f} mm "
            f"| {'—' if math.isnan(r['attempts_mean']) else format(r['attempts_mean'], '.1f')} |"
        )
    out += ["", *(f"- {d}" for d in DEFINITIONS)]
    return "\n".join(out) + "\n"


def _label(method: str) -> str:
    m = TEACHING_METHODS.get(method)
    return m.label if m is not None else method


def to_csv(rows: Sequence[dict[str, Any]]) -> str:
    """Table I rows as CSV (header :data:`FIELDS`)."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(FIELDS), lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: r[k] for k in FIELDS})
    return buf.getvalue()


def write(rows: Sequence[dict[str, Any]], runs: Sequence[dict[str, Any]], out: str | Path) -> Path:
    """Write table1.md, table1.csv, table1.json and runs.json into ``out``; returns it."""
    d = Path(out)
    d.mkdir(parents=True, exist_ok=True)
    (d / "table1.md").write_text(to_markdown(rows), encoding="utf-8")
    (d / "table1.csv").write_text(to_csv(rows), encoding="utf-8")
    write_json(d / "table1.json", list(rows))
    write_json(d / "runs.json", list(runs))
    return d


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: measure Table I and write it (see the module docstring)."""
    ap = argparse.ArgumentParser(
        prog="python -m tendtree.experiments.table1", description=__doc__.split("\n")[0]
    )
    ap.add_argument("--seeds", type=int, default=5, help="runs per method (seeds 0..N-1)")
    ap.add_argument("--methods", default=",".join(TEACHING_METHODS), help="comma-separated names")
    ap.add_argument("--cell", type=Path, default=None, help="cell TOML (default: the default cell)")
    ap.add_argument("--out", type=Path, default=Path("table1"), help="output directory")
    ap.add_argument(
        "--skills", action="store_true", help="also save every taught skill under --out"
    )
    args = ap.parse_args(argv)
    cell = CellConfig.load(args.cell) if args.cell else CellConfig()
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    rows, runs = measure(
        cell, methods, range(args.seeds), out_dir=args.out / "skills" if args.skills else None
    )
    write(rows, runs, args.out)
    print(to_markdown(rows), end="")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
