"""What ``tendtree log summary`` tells about an episode: outcome, duration, failures, forces,
IBVS error, the insertion's record, as JSON-native figures and as text.

The run's own figures (taken at the control rate and kept in the end record's metrics) are
preferred over the sampled streams; ``force_source`` says which were used.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tendtree.episodes.reader import EpisodeLog


def _max_norm(log: EpisodeLog, name: str, cols: slice = slice(0, 3)) -> float | None:
    s = log.streams.get(name)
    if s is None or not len(s.t):
        return None
    return float(np.max(np.linalg.norm(s.v[:, cols], axis=1)))


def summarise_episode(log: EpisodeLog) -> dict[str, Any]:
    """The figures ``tendtree log summary`` prints, JSON-native."""
    run = log.run
    d: dict[str, Any] = {
        "path": str(log.path),
        "command": run.get("command"),
        "seed": run.get("seed"),
        "options": run.get("options") or {},
        "outcome": log.outcome,
        "reason": log.reason,
        "duration_s": log.duration_s,
        "ticks": log.ticks,
        "wall_s": (log.end or {}).get("wall_s"),
        "truncated": log.truncated,
        "failures": [
            {
                "t": f.get("t"),
                "node": log.node_path(int(f.get("node", -1))),
                "message": f.get("message", ""),
            }
            for f in log.failures
        ],
    }
    # the run's own figures are taken at the control rate; the streams at their sampling rate
    m = (log.end or {}).get("metrics") or {}
    c = log.streams.get("contact_force")
    sampled = {
        "max_wrist_force_n": _max_norm(log, "wrench"),
        "max_holder_force_n": _max_norm(log, "holder_wrench"),
        "max_robot_contact_force_n": float(np.max(c.v)) if c is not None and len(c.t) else None,
    }
    full = {
        "max_wrist_force_n": m.get("max_wrist_reading_n", m.get("max_wrist_force_n")),
        "max_holder_force_n": m.get("max_holder_force_n"),
        "max_robot_contact_force_n": m.get("max_robot_contact_force_n"),
    }
    d["force_source"] = (
        "control rate"
        if any(isinstance(v, (int, float)) for v in full.values())
        else "sampled streams"
    )
    for k, v in sampled.items():
        d[k] = full[k] if isinstance(full[k], (int, float)) else v
    e = log.streams.get("ibvs_error_px")
    d["ibvs_final_error_px"] = float(e.v[-1, 0]) if e is not None and len(e.t) else None
    ins = log.bb_values("insertion")
    if ins:
        d["insertion"] = ins[-1].get("value")
    d["decisions"] = len(log.steps)
    return d


def _fmt_n(x: float | None) -> str:
    return "n/a" if x is None else f"{x:.1f} N"


def summary_text(d: dict[str, Any]) -> str:
    opts = d.get("options") or {}
    what = f"{d.get('command') or 'episode'}"
    if opts.get("insertion"):
        what += f" ({opts['insertion']})"
    lines = [f"{d['path']}: {what}, seed {d.get('seed')}"]
    wall = f", {d['wall_s']:.1f} s wall" if d.get("wall_s") is not None else ""
    lines.append(
        f"  outcome    {d['outcome']} after {d['duration_s']:.2f} s robot time "
        f"({d['ticks']} ticks{wall})" + ("; log truncated" if d["truncated"] else "")
    )
    for f in d["failures"][:3]:
        lines.append(f"  failed     {f['node']} at t={f['t']:.2f} s: {f['message']}")
    if d["reason"]:
        lines.append(f"  reason     {d['reason']}")
    force = f"wrist {_fmt_n(d['max_wrist_force_n'])}"
    if d["max_holder_force_n"] is not None:
        force += (
            f"; holder {_fmt_n(d['max_holder_force_n'])}, robot contact "
            f"{_fmt_n(d['max_robot_contact_force_n'])} (ground truth)"
        )
    lines.append(
        f"  max force  {force}" + (" [sampled]" if d["force_source"] != "control rate" else "")
    )
    if d.get("ibvs_final_error_px") is not None:
        lines.append(f"  IBVS       last feature error {d['ibvs_final_error_px']:.2f} px")
    ins = d.get("insertion")
    if isinstance(ins, dict):
        keep = {k: ins[k] for k in ("success", "depth_m", "time_s", "max_wrench_n") if k in ins}
        if keep:
            lines.append("  insertion  " + ", ".join(f"{k} {_short(v)}" for k, v in keep.items()))
    if d.get("decisions"):
        lines.append(f"  decisions  {d['decisions']} (learned leaf)")
    return "\n".join(lines)


def _short(v: Any) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)
