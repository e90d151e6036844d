"""The replay view's data: one JSON document made from an episode log, folded tick by tick in
the page (statuses, blackboard, decisions) and drawn against the robot clock (streams).

The page holds the whole document, so moving the slider asks the server for nothing; streams are
thinned to at most ``max_points`` samples each (every k-th sample, the last one kept).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tendtree.episodes.reader import EpisodeLog
from tendtree.skills.jsonio import json_native

#: Streams the replay view plots, in this order, when the log has them.
PLOTTED = ("wrench", "holder_wrench", "contact_force", "ibvs_error_px")


def failure_of(log: EpisodeLog) -> dict[str, Any] | None:
    """The failure the page jumps to: the leaf that failed at the tick the root failed (the
    last failure before it), else the last leaf failure; for a run that ended without a failing
    leaf (a time-out, a stop) its last tick with the run's reason. None for a success."""
    fails = log.failures
    root_fail = next(
        (int(r["i"]) for r in log.of_type("status") if r["changed"].get("0") == "FAILURE"), None
    )
    pick = None
    if root_fail is not None:
        before = [f for f in fails if int(f["i"]) <= root_fail]
        pick = before[-1] if before else None
    if pick is None and fails and log.outcome != "SUCCESS":
        pick = fails[-1]
    if pick is not None:
        node = int(pick["node"])
        return {
            "i": int(pick["i"]),
            "t": float(pick["t"]),
            "node": node,
            "name": log.node_name(node),
            "path": log.node_path(node),
            "message": str(pick.get("message", "")),
            "reason": log.reason or str(pick.get("message", "")),
        }
    if log.outcome in ("FAILURE", "ABORTED", "INCOMPLETE"):
        last = max(log.ticks - 1, 0)
        return {
            "i": last,
            "t": None,
            "node": None,
            "name": "",
            "path": "",
            "message": "",
            "reason": log.reason or log.outcome,
        }
    return None


def _thin(t: np.ndarray, v: np.ndarray, max_points: int) -> tuple[np.ndarray, np.ndarray]:
    if len(t) <= max_points:
        return t, v
    idx = np.unique(np.r_[np.arange(0, len(t), int(np.ceil(len(t) / max_points))), len(t) - 1])
    return t[idx], v[idx]


def replay_document(log: EpisodeLog, max_points: int = 2000) -> dict[str, Any]:
    """Everything the replay page shows, JSON-native (NaN and inf as null)."""
    tick_t: dict[int, float] = {}
    for r in log.records:
        if isinstance(r.get("i"), int) and isinstance(r.get("t"), (int, float)):
            tick_t.setdefault(int(r["i"]), float(r["t"]))
    streams: dict[str, Any] = {}
    for name in (*PLOTTED, *sorted(set(log.streams) - set(PLOTTED))):
        s = log.streams.get(name)
        if s is None or not len(s.t):
            continue
        t, v = _thin(s.t, s.v, max_points)
        streams[name] = {
            "unit": s.unit,
            "columns": list(s.columns) or [f"c{k}" for k in range(v.shape[1])],
            "t": t,
            "v": v,
            "plotted": name in PLOTTED,
        }
    run = log.run
    return json_native(
        {
            "mode": "replay",
            "title": log.path.name,
            "command": run.get("command", ""),
            "seed": run.get("seed"),
            "nodes": log.nodes,
            "ticks": log.ticks,
            "duration_s": log.duration_s,
            "outcome": log.outcome,
            "reason": log.reason,
            "tick_t": sorted(tick_t.items()),
            "status": [[r["i"], r["t"], r["changed"]] for r in log.of_type("status")],
            "failures": [
                {
                    "i": f["i"],
                    "t": f["t"],
                    "node": f["node"],
                    "path": log.node_path(int(f["node"])),
                    "message": f.get("message", ""),
                }
                for f in log.failures
            ],
            "failure": failure_of(log),
            "bb": [
                [r["i"], r["t"], r["key"], r.get("client", ""), r.get("op", ""), r.get("value")]
                for r in log.of_type("bb")
            ],
            "steps": [[r["i"], r["t"], r.get("record")] for r in log.steps],
            "streams": streams,
        }
    )
