"""``tendtree log summary|plot|replay PATH``: read episode logs written with ``--log DIR``.

PATH is the folder given to ``--log`` (every episode in it) or one episode folder in it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

from tendtree.cli.common import add_json_arg, write_json
from tendtree.episodes.reader import EpisodeLog, find_episodes


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "log",
        help="summarise, plot or replay episode logs (written with --log)",
        description="Read the episode logs written by --log DIR. PATH is DIR or "
        "one episode folder in it.",
    )
    lsub = p.add_subparsers(dest="log_command", required=True, metavar="ACTION")
    s = lsub.add_parser("summary", help="outcome, duration, failures and reasons, max force")
    s.add_argument("path", metavar="PATH")
    add_json_arg(s)
    s.set_defaults(func=run_summary)
    pl = lsub.add_parser("plot", help="wrench, contact force, IBVS error and trajectory PNGs")
    pl.add_argument("path", metavar="PATH")
    pl.add_argument(
        "--out", metavar="DIR", help="folder for the figures (default: <episode>/plots)"
    )
    pl.add_argument("--format", choices=("png", "pdf", "svg"), default="png")
    pl.set_defaults(func=run_plot)
    r = lsub.add_parser(
        "replay",
        help="re-run the logged episode in simulation; exit 1 unless "
        "it reproduces (same statuses at the same ticks, outcome)",
    )
    r.add_argument("path", metavar="PATH")
    r.add_argument("--out", metavar="DIR", help="keep the replay's own episode log in DIR")
    r.add_argument(
        "--stream-tol",
        type=float,
        metavar="X",
        help="also require the sensor streams to agree within X (absolute)",
    )
    add_json_arg(r)
    r.set_defaults(func=run_replay)


# --- summary ---------------------------------------------------------------------------------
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


def run_summary(args: argparse.Namespace) -> int:
    eps = [EpisodeLog.open(p) for p in find_episodes(args.path)]
    ds = [summarise_episode(e) for e in eps]
    print("\n".join(summary_text(d) for d in ds))
    if len(ds) > 1:
        counts: dict[str, int] = {}
        for d in ds:
            counts[d["outcome"]] = counts.get(d["outcome"], 0) + 1
        print(f"{len(ds)} episodes: " + ", ".join(f"{n} {k}" for k, n in sorted(counts.items())))
    write_json(args.json, {"episodes": ds})
    return 0


# --- plot ------------------------------------------------------------------------------------
def run_plot(args: argparse.Namespace) -> int:
    from tendtree.episodes.plots import plot_episode

    paths = find_episodes(args.path)
    for p in paths:
        log = EpisodeLog.open(p)
        out = (
            Path(args.out) / p.name
            if args.out and len(paths) > 1
            else Path(args.out)
            if args.out
            else p / "plots"
        )
        written = plot_episode(log, out, fmt=args.format)
        for name, f in written.items():
            print(f"{name:<14} {f}")
    return 0


# --- replay ----------------------------------------------------------------------------------
def run_replay(args: argparse.Namespace) -> int:
    from tendtree.episodes.replay import replay_episode

    paths = find_episodes(args.path)
    ok = True
    results = []
    for p in paths:
        out = (Path(args.out) / p.name if len(paths) > 1 else Path(args.out)) if args.out else None
        rep = replay_episode(p, out_dir=out, stream_tol=args.stream_tol)
        print(rep.text())
        ok = ok and rep.reproduced
        results.append(
            {
                "path": str(p),
                "reproduced": rep.reproduced,
                "differences": rep.differences,
                "notes": rep.notes,
                "transitions": rep.transitions,
                "stream_deviation": rep.stream_deviation,
            }
        )
    write_json(args.json, {"reproduced": ok, "episodes": results})
    if not ok:
        print("replay: the recorded episode(s) did not reproduce", file=sys.stderr)
    return 0 if ok else 1
