"""Figures of an episode log (matplotlib, Agg backend): wrench and contact forces (as the paper's
Figs. 7-8), the IBVS feature error, the TCP trajectory, and the RRRL decisions.

Each ``fig_*`` function returns a :class:`matplotlib.figure.Figure` (None when the log has no
data for it); :func:`plot_episode` writes them all as PNG. The phases of the episode (the root's
children, from the status changes) are shaded and named along the top of time plots.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from tendtree.behaviours import keys  # noqa: E402
from tendtree.episodes.reader import EpisodeLog  # noqa: E402

_RC: dict[str, Any] = {
    "font.size": 9,
    "axes.titlesize": 10,
    "axes.labelsize": 9,
    "legend.fontsize": 8,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "lines.linewidth": 1.1,
    "savefig.dpi": 200,
    "figure.dpi": 100,
}
_XYZ = ("#1f77b4", "#2ca02c", "#d62728")


def _style() -> Any:
    """The figures' matplotlib style (a context manager)."""
    return plt.rc_context(_RC)  # type: ignore[arg-type]


def _phases(ax: Any, log: EpisodeLog, *, label: bool = True) -> None:
    """Shade the root's children's running intervals; name them along the top."""
    spans = [s for s in log.intervals(0) if s[2] > s[1]]
    total = max((s[2] for s in spans), default=0.0) - min((s[1] for s in spans), default=0.0)
    for k, (name, t0, t1, status) in enumerate(spans):
        colour = "#f2c4c4" if status == "FAILURE" else ("#e8e8e8" if k % 2 == 0 else "#f6f6f6")
        ax.axvspan(t0, t1, color=colour, lw=0, zorder=0)
        if label and total > 0 and (t1 - t0) / total > 0.035:
            ax.text(
                (t0 + t1) / 2,
                0.98,
                name,
                transform=ax.get_xaxis_transform(),
                ha="center",
                va="top",
                fontsize=6.5,
                rotation=90,
                color="#555555",
                clip_on=True,
            )


def _xlim(ax: Any, t: np.ndarray) -> None:
    lo, hi = float(t[0]), float(t[-1])
    pad = 0.01 * (hi - lo) if hi > lo else 0.05
    ax.set_xlim(lo - (pad if hi <= lo else 0.0), hi + (pad if hi <= lo else 0.0))


def _title(log: EpisodeLog) -> str:
    run = log.run
    what = run.get("command", "episode")
    opts = run.get("options") or {}
    if what == "tend" and opts.get("insertion"):
        what += f" ({opts['insertion']})"
    return f"{what}, seed {run.get('seed', '?')}: {log.outcome} after {log.duration_s:.1f} s"


def fig_wrench(log: EpisodeLog) -> Figure | None:
    """Wrist force and torque in the TCP frame vs time, two panels."""
    s = log.streams.get("wrench")
    if s is None or not len(s.t):
        return None
    with _style():
        fig, (af, at) = plt.subplots(2, 1, figsize=(7.0, 4.6), sharex=True, layout="constrained")
        for k, (c, name) in enumerate(zip(_XYZ, ("x", "y", "z"), strict=True)):
            af.plot(s.t, s.v[:, k], color=c, label=f"$F_{name}$")
            at.plot(s.t, s.v[:, 3 + k], color=c, label=f"$M_{name}$")
        af.set_ylabel("wrist force [N]")
        at.set_ylabel("wrist torque [N·m]")
        at.set_xlabel("time [s]")
        for ax in (af, at):
            _phases(ax, log, label=ax is af)
            ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), framealpha=0.8)
            _xlim(ax, s.t)
        af.set_title(f"Wrist wrench (TCP frame) — {_title(log)}")
    return fig


def fig_contact_force(log: EpisodeLog) -> Figure | None:
    """Force magnitudes vs time: the wrist reading, and where simulated, the holder's and the
    robot's true contact forces."""
    w = log.streams.get("wrench")
    if w is None or not len(w.t):
        return None
    with _style():
        fig, ax = plt.subplots(figsize=(7.0, 3.3), layout="constrained")
        ax.plot(
            w.t,
            np.linalg.norm(w.v[:, :3], axis=1),
            color="#555555",
            lw=0.9,
            label="wrist |F| (sensor, incl. inertia)",
        )
        h = log.streams.get("holder_wrench")
        if h is not None and len(h.t):
            ax.plot(
                h.t,
                np.linalg.norm(h.v[:, :3], axis=1),
                color="#d62728",
                label="holder contact |F| (ground truth)",
            )
        c = log.streams.get("contact_force")
        if c is not None and len(c.t):
            ax.plot(
                c.t, c.v[:, 0], color="#1f77b4", ls="--", label="robot/tool contact |F| (truth)"
            )
        _phases(ax, log)
        _xlim(ax, w.t)
        ax.set_ylim(bottom=0.0)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("force [N]")
        ax.set_title(f"Contact forces — {_title(log)}")
        fig.legend(loc="outside lower center", ncol=3, framealpha=0.8)
    return fig


def fig_ibvs_error(log: EpisodeLog) -> Figure | None:
    """RMS image-feature error of IBVS vs time (one point per camera frame)."""
    s = log.streams.get("ibvs_error_px")
    if s is None or not len(s.t):
        return None
    with _style():
        fig, ax = plt.subplots(figsize=(7.0, 2.8), layout="constrained")
        ax.plot(s.t, s.v[:, 0], ".-", ms=2.5, color="#9467bd", label="RMS feature error")
        _phases(ax, log)
        pad = 0.02 * max(s.t[-1] - s.t[0], 1e-3)
        ax.set_xlim(s.t[0] - pad, s.t[-1] + pad)
        ax.set_yscale("log")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("feature error [px]")
        ax.set_title(f"IBVS feature error — {_title(log)}")
    return fig


def _pose_xyz(log: EpisodeLog, key: str) -> np.ndarray | None:
    for r in reversed(log.bb_values(key)):
        v = r.get("value")
        if isinstance(v, dict) and v.get("array") == [4, 4] and v.get("values"):
            return np.array(v["values"], float)[:3, 3]
    return None


def fig_trajectory(log: EpisodeLog) -> Figure | None:
    """TCP path: top view (x, y) and height z vs time, with the taught poses marked."""
    s = log.streams.get("tcp")
    if s is None or not len(s.t):
        return None
    p = s.v[:, :3] * 1e3  # [mm]
    marks = {
        name: _pose_xyz(log, key)
        for name, key in (
            ("DGP", keys.BASE_T_DGP),
            ("DVSP", keys.BASE_T_DVSP),
            ("DFP", keys.BASE_T_DFP),
            ("pre-insert", keys.PRE_INSERT),
        )
    }
    with _style():
        fig, (axy, az) = plt.subplots(
            1, 2, figsize=(7.0, 3.2), layout="constrained", gridspec_kw={"width_ratios": [1, 1.5]}
        )
        sc = axy.scatter(p[:, 0], p[:, 1], c=s.t, s=3, cmap="viridis", zorder=2)
        axy.plot(p[:, 0], p[:, 1], color="#999999", lw=0.6, zorder=1)
        axy.set_aspect("equal", adjustable="datalim")
        axy.set_xlabel("x [mm]")
        axy.set_ylabel("y [mm]")
        axy.set_title("TCP path, top view")
        fig.colorbar(sc, ax=axy, label="time [s]", shrink=0.8)
        az.plot(s.t, p[:, 2], color="#333333", label="TCP z")
        _phases(az, log)
        for (name, xyz), m in zip(marks.items(), "o^s*", strict=True):
            if xyz is not None:
                axy.plot(xyz[0] * 1e3, xyz[1] * 1e3, m, ms=7, mfc="none", mew=1.4, label=name)
                az.axhline(xyz[2] * 1e3, ls=":", lw=0.9, color="#888888")
                az.text(s.t[-1], xyz[2] * 1e3, f" {name}", va="center", fontsize=7)
        if any(v is not None for v in marks.values()):
            axy.legend(loc="best", framealpha=0.8)
        _xlim(az, s.t)
        az.set_xlabel("time [s]")
        az.set_ylabel("z [mm]")
        az.set_title(f"TCP height — {_title(log)}")
    return fig


def _step_series(log: EpisodeLog, field: str) -> tuple[np.ndarray, np.ndarray] | None:
    ts, vs = [], []
    for r in log.steps:
        rec = r.get("record")
        if isinstance(rec, dict) and isinstance(rec.get(field), (int, float)):
            ts.append(float(r.get("t", rec.get("t", 0.0))))
            vs.append(float(rec[field]))
    return (np.array(ts), np.array(vs)) if ts else None


def fig_rrrl(log: EpisodeLog) -> Figure | None:
    """The learned leaf's decisions (``step_log``): the action index and the α guard."""
    alpha = _step_series(log, "alpha")
    action = _step_series(log, "action")
    if alpha is None and action is None:
        return None
    with _style():
        fig, (aa, ag) = plt.subplots(2, 1, figsize=(7.0, 3.6), sharex=True, layout="constrained")
        if action is not None:
            aa.step(action[0], action[1], where="post", color="#1f77b4")
            aa.set_yticks(sorted(set(action[1].astype(int).tolist())))
        aa.set_ylabel("action index")
        if alpha is not None:
            ag.step(alpha[0], alpha[1], where="post", color="#d62728")
        ag.set_ylim(-0.1, 1.1)
        ag.set_ylabel("α (1: RL in region)")
        ag.set_xlabel("time [s]")
        aa.set_title(f"RRRL decisions — {_title(log)}")
    return fig


FIGURES = {
    "wrench": fig_wrench,
    "contact_force": fig_contact_force,
    "ibvs_error": fig_ibvs_error,
    "trajectory": fig_trajectory,
    "rrrl": fig_rrrl,
}


def plot_episode(log: EpisodeLog, out_dir: str | Path, *, fmt: str = "png") -> dict[str, Path]:
    """Write every figure the log has data for as ``out_dir/<name>.<fmt>``; returns the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: dict[str, Path] = {}
    for name, make in FIGURES.items():
        fig = make(log)
        if fig is None:
            continue
        path = out / f"{name}.{fmt}"
        fig.savefig(path)
        plt.close(fig)
        written[name] = path
    return written
