"""Training sweeps: seeds × a grid of learner hyper-parameters, each run a trial of the engine.

``tendtree train --seeds 0-9 --grid lr=1e-3,3e-4`` trains one RRRL policy per (grid point,
seed) with :func:`tendtree.experiments.train.train_policy`, evaluates its greedy policy on the
uncertainty group (``eval_trials`` searches, the same evaluation seed for every run), and
reports per grid point the mean, min and max greedy success over the seeds, with the learning
curves (running training success) of every seed: their mean and min-max band.

A run is a trial like a bench trial (:mod:`tendtree.experiments.engine`): its spec holds the
seed, the grid point's overrides of :func:`~tendtree.experiments.train.default_dqn_config`
(checked when the sweep is built), the episode count, the evaluation and the cell's fields; its
row holds the per-episode successes and the evaluation. Training is deterministic for a seed,
so a row does not depend on the engine. A sweep keeps no checkpoints: ``tendtree train --seed
S`` with the grid point's values gives the policy of a row again.
"""

from __future__ import annotations

import itertools
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tendtree.experiments.engine import Row, Spec
from tendtree.experiments.train import (
    CURVE_WINDOW,
    UNCERTAINTY_MM,
    default_dqn_config,
    evaluate_policy,
    train_policy,
)
from tendtree.sim.config import CellConfig
from tendtree.skills.config_io import to_dict
from tendtree.skills.errors import ConfigError
from tendtree.skills.jsonio import json_native, write_json
from tendtree.skills.rrrl import DQNConfig

#: Seed of the greedy evaluation of every run (other than the training seeds' defaults).
EVAL_SEED = 12345
#: Label of the grid point with no overrides.
DEFAULT_LABEL = "default"


def _number_fields() -> dict[str, type]:
    """DQNConfig fields a grid may vary (numbers) and their types."""
    base = default_dqn_config()
    return {k: type(v) for k, v in to_dict(base).items() if type(v) in (int, float)}


def grid_axis(text: str) -> tuple[str, list[float | int]]:
    """``name=v1,v2,...`` of ``--grid``: a learner hyper-parameter and its values.

    Raises:
        ConfigError: not ``name=values``, an unknown or non-numeric field, a bad number.
    """
    name, sep, values = text.partition("=")
    name = name.strip()
    fields = _number_fields()
    if not sep or not name or not values.strip():
        raise ConfigError(f"--grid {text!r}: give NAME=V1,V2,... (e.g. lr=1e-3,3e-4)")
    if name not in fields:
        raise ConfigError(
            f"--grid {text!r}: {name!r} is not a numeric learner parameter; choose from "
            f"{', '.join(sorted(fields))}"
        )
    out: list[float | int] = []
    for v in values.split(","):
        try:
            out.append(fields[name](v.strip()))
        except ValueError:
            raise ConfigError(
                f"--grid {text!r}: {v.strip()!r} is not a {fields[name].__name__}"
            ) from None
    return name, list(dict.fromkeys(out))


def grid_points(axes: Sequence[tuple[str, Sequence[float | int]]]) -> list[dict[str, Any]]:
    """Every combination of the axes' values, each checked as a DQNConfig (one point, no
    overrides, for no axes).

    Raises:
        ConfigError: an axis given twice, a combination the learner refuses (named).
    """
    names = [n for n, _ in axes]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ConfigError(f"--grid names {', '.join(twice)} more than once")
    points = [
        dict(zip(names, combo, strict=True)) for combo in itertools.product(*(v for _, v in axes))
    ]
    for p in points:
        default_dqn_config().replace(**p)  # raises ConfigError naming the field
    return points


def point_label(overrides: Mapping[str, Any]) -> str:
    """``lr=0.001,gamma=0.5`` (or ``default``)."""
    return ",".join(f"{k}={v:g}" for k, v in overrides.items()) or DEFAULT_LABEL


def sweep_specs(
    seeds: Sequence[int],
    points: Sequence[Mapping[str, Any]],
    *,
    episodes: int,
    eval_trials: int,
    cell: CellConfig,
    eval_seed: int = EVAL_SEED,
) -> list[dict[str, Any]]:
    """One spec per (grid point, seed), grid points first."""
    if not seeds:
        raise ConfigError("a sweep needs at least one seed")
    if episodes < 1 or eval_trials < 1:
        raise ConfigError(f"episodes and eval trials must be >= 1, got {episodes}, {eval_trials}")
    cell_data = json_native(to_dict(cell))
    return [
        {
            "key": f"{point_label(p)}/seed={s}",
            "config": point_label(p),
            "overrides": dict(p),
            "seed": int(s),
            "episodes": int(episodes),
            "eval_trials": int(eval_trials),
            "eval_seed": int(eval_seed),
            "cell": cell_data,
        }
        for p in points
        for s in seeds
    ]


@dataclass(frozen=True)
class SweepTrials:
    """One training run and its greedy evaluation (a :class:`~tendtree.experiments.engine.
    TrialFunction`)."""

    def prepare(self, context: Mapping[str, Any]) -> None:
        return None

    def __call__(self, prepared: None, spec: Spec) -> Row:
        cell = CellConfig.from_dict(dict(spec["cell"]))
        dqn: DQNConfig = default_dqn_config().replace(**spec["overrides"])
        with tempfile.TemporaryDirectory(prefix="tendtree-sweep-") as tmp:
            report = train_policy(
                episodes=int(spec["episodes"]),
                seed=int(spec["seed"]),
                cell=cell,
                dqn=dqn,
                out=Path(tmp) / "policy.pt",
            )
            ev = evaluate_policy(
                report.checkpoint,
                trials=int(spec["eval_trials"]),
                offset_mm=UNCERTAINTY_MM,
                seed=int(spec["eval_seed"]),
                cell=cell,
            )
        return {
            "key": spec["key"],
            "config": spec["config"],
            "seed": spec["seed"],
            "success": [int(s) for s in report.success],
            "final_success_rate": report.final_success_rate,
            "greedy_successes": ev.successes,
            "greedy_trials": ev.trials,
            "greedy_max_force_n": float(max(ev.max_force_n)),
        }


def summarize(rows: Sequence[Row]) -> list[dict[str, Any]]:
    """Per grid point (first-seen order): greedy success rate over the seeds (mean, min, max,
    each seed's), and the final training success; error rows are counted, not averaged."""
    by: dict[str, list[Row]] = {}
    for r in rows:
        by.setdefault(r.get("config") or r["key"].split("/seed=")[0], []).append(r)
    out = []
    for label, rs in by.items():
        ok = [r for r in rs if "error" not in r]
        rates = [r["greedy_successes"] / r["greedy_trials"] for r in ok]
        out.append(
            {
                "config": label,
                "seeds": [r["seed"] for r in ok],
                "greedy_success": rates,
                "greedy_success_mean": float(np.mean(rates)) if rates else None,
                "greedy_success_min": float(min(rates)) if rates else None,
                "greedy_success_max": float(max(rates)) if rates else None,
                "final_train_success_mean": (
                    float(np.mean([r["final_success_rate"] for r in ok])) if ok else None
                ),
                "eval_trials": ok[0]["greedy_trials"] if ok else 0,
                "errors": len(rs) - len(ok),
            }
        )
    return out


def markdown(summary: Sequence[Mapping[str, Any]]) -> str:
    """The summary table."""

    def pct(v: float | None) -> str:
        return "-" if v is None else f"{100 * v:.0f} %"

    lines = [
        "| config | seeds | greedy success mean | min | max | per seed | final training "
        "success | errors |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for s in summary:
        per = " ".join(
            f"{seed}:{100 * r:.0f}" for seed, r in zip(s["seeds"], s["greedy_success"], strict=True)
        )
        lines.append(
            f"| {s['config']} | {len(s['seeds'])} | {pct(s['greedy_success_mean'])} | "
            f"{pct(s['greedy_success_min'])} | {pct(s['greedy_success_max'])} | {per} | "
            f"{pct(s['final_train_success_mean'])} | {s['errors']} |"
        )
    return "\n".join(lines) + "\n"


def running_rate(flags: Sequence[int], window: int = CURVE_WINDOW) -> list[float]:
    """Running success rate over the last ``window`` episodes, one per episode."""
    c = np.cumsum(np.asarray(flags, dtype=float))
    n = np.arange(1, len(c) + 1)
    lo = np.maximum(0, n - window)
    prev = np.where(lo > 0, c[lo - 1], 0.0)
    return ((c - prev) / (n - lo)).tolist()


def curves(rows: Sequence[Row]) -> dict[str, Any]:
    """Learning curves per grid point: every seed's running success, their mean, min, max."""
    by: dict[str, dict[str, list[float]]] = {}
    for r in rows:
        if "error" not in r:
            by.setdefault(r["config"], {})[str(r["seed"])] = running_rate(r["success"])
    out: dict[str, Any] = {"window": CURVE_WINDOW, "configs": {}}
    for label, seeds in by.items():
        a = np.asarray(list(seeds.values()))  # (seeds, episodes)
        out["configs"][label] = {
            "seeds": seeds,
            "mean": a.mean(axis=0).tolist(),
            "min": a.min(axis=0).tolist(),
            "max": a.max(axis=0).tolist(),
        }
    return out


def plot_curves(data: Mapping[str, Any], path: Path) -> Path:
    """The mean learning curve of each grid point with its min-max band over the seeds."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 3.4), dpi=100)
    for k, (label, c) in enumerate(data["configs"].items()):
        x = np.arange(1, len(c["mean"]) + 1)
        color = f"C{k % 10}"
        ax.fill_between(x, c["min"], c["max"], color=color, alpha=0.2, lw=0)
        ax.plot(x, c["mean"], color=color, label=f"{label} ({len(c['seeds'])} seeds)")
    ax.set_xlabel("training episode")
    ax.set_ylabel(f"success rate (last {data['window']})")
    ax.set_ylim(-0.05, 1.05)
    ax.set_title("RRRL training over seeds: mean, band min-max")
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def write_outputs(rows: Sequence[Row], out_dir: Path, extra: Mapping[str, Any]) -> dict[str, Any]:
    """summary.md, sweep.json (the summary and every row), curves.json and curves.png."""
    summary = summarize(rows)
    data = curves(rows)
    (out_dir / "summary.md").write_text(markdown(summary))
    write_json(out_dir / "curves.json", data)
    if data["configs"]:
        plot_curves(data, out_dir / "curves.png")
    doc = {"summary": summary, **extra}
    write_json(out_dir / "sweep.json", doc)
    return doc
