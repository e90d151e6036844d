"""Re-run a logged simulated episode and check that it reproduces.

The header's ``run`` holds what rebuilds the episode::

    {"command": "teach", "cell": {...CellConfig.to_dict()...}, "seed": 0,
     "namespace": "/tendtree", "options": {"timeout_s": 240.0, "occlude": null,
                                            "correct_residual": false}}
    {"command": "tend", "cell": {...}, "seed": 3, "skill_dir": "skill", "namespace": "/tend",
     "options": {"insertion": "spiral", "timeout_s": 120.0}}

:func:`replay_episode` runs the same command with the same cell and seed, logs it into a new
episode and compares: the tree, every status change (same node, same status, same tick), the
outcome (status, reason, ticks). Stream samples (wrench, TCP pose, ...) are compared as a
maximum deviation, reported, and part of the verdict only with ``stream_tol``.

Commands are looked up in :data:`REPLAYERS`; :func:`register_replayer` adds one.
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tendtree.behaviours.namespace import clear_namespace
from tendtree.episodes.reader import EpisodeLog
from tendtree.episodes.writer import EpisodeLogger
from tendtree.experiments.teach_sim import teach_in_sim
from tendtree.experiments.tend_sim import tend_in_sim
from tendtree.sim.config import CellConfig
from tendtree.skills import taught_skill
from tendtree.skills.errors import ArtefactError
from tendtree.trees.runner import TickHook
from tendtree.trees.teaching import TeachingConfig

#: ``replayer(run, hook) -> result`` with ``status``, ``ticks``, ``duration_s``, ``reason``; it
#: re-runs the episode with ``hook`` (the new log) among its post-tick observers.
Replayer = Callable[[dict[str, Any], TickHook], Any]
REPLAYERS: dict[str, Replayer] = {}


def register_replayer(command: str, replayer: Replayer) -> None:
    """Make episodes whose ``run.command`` is ``command`` replayable."""
    REPLAYERS[command] = replayer


# --- run specifications -----------------------------------------------------------------------
def teach_run_spec(
    cell: Any,
    *,
    timeout_s: float = 240.0,
    occlude: tuple[float, float] | None = None,
    correct_residual: bool = False,
    namespace: str = "/tendtree",
) -> dict[str, Any]:
    """The header ``run`` of a :func:`~tendtree.experiments.teach_sim.teach_in_sim` episode
    (the IBVS teaching of ``tendtree teach``)."""
    return {
        "command": "teach",
        "cell": cell.to_dict(),
        "seed": int(cell.seed),
        "namespace": namespace,
        "options": {
            "timeout_s": float(timeout_s),
            "occlude": list(occlude) if occlude else None,
            "correct_residual": bool(correct_residual),
        },
    }


def tend_run_spec(
    cell: Any,
    skill_dir: str | Path,
    *,
    insertion: str,
    timeout_s: float = 120.0,
    namespace: str = "/tend",
    **options: Any,
) -> dict[str, Any]:
    """The header ``run`` of a ``tend_in_sim`` episode; ``options`` must be JSON-native keyword
    arguments of ``tend_in_sim``."""
    return {
        "command": "tend",
        "cell": cell.to_dict(),
        "seed": int(cell.seed),
        "skill_dir": str(Path(skill_dir).resolve()),
        "namespace": namespace,
        "options": {"insertion": insertion, "timeout_s": float(timeout_s)} | options,
    }


def _replay_teach(run: dict[str, Any], hook: TickHook) -> Any:
    cfg = CellConfig.from_dict(run["cell"])
    opts = dict(run.get("options") or {})
    occ = opts.get("occlude")
    with tempfile.TemporaryDirectory(prefix="tendtree-replay-skill-") as tmp:
        res = teach_in_sim(
            cfg,
            out_dir=Path(tmp) / "skill",
            config=TeachingConfig(correct_residual=bool(opts.get("correct_residual"))),
            namespace=run.get("namespace", "/tendtree"),
            timeout_s=float(opts.get("timeout_s", 240.0)),
            occlude=(float(occ[0]), float(occ[1])) if occ else None,
            post_tick=[hook],
        )
    return res.run


def _replay_tend(run: dict[str, Any], hook: TickHook) -> Any:
    cfg = CellConfig.from_dict(run["cell"])
    opts = dict(run.get("options") or {})
    skill_dir = run.get("skill_dir")
    if not skill_dir:
        raise ArtefactError("the log's run has no skill_dir: cannot rebuild the tending episode")
    skill, _, _ = taught_skill.load(skill_dir)
    insertion = opts.pop("insertion", "rrrl")
    # a TrialResult reads as a run result: status, ticks, duration_s, reason
    return tend_in_sim(
        skill, cfg, insertion, namespace=run.get("namespace", "/tend"), post_tick=[hook], **opts
    )


register_replayer("teach", _replay_teach)
register_replayer("tend", _replay_tend)


# --- comparison ----------------------------------------------------------------------------------
@dataclass
class ReplayReport:
    """The verdict of :func:`replay_episode`.

    Attributes:
        reproduced: same tree, same status changes at the same ticks, same outcome (and streams
            within ``stream_tol`` when given).
        differences: what differs, first difference first ([] when reproduced).
        notes: remarks that do not decide the verdict (e.g. an incomplete recording).
        transitions: number of status changes compared.
        stream_deviation: stream name → maximum absolute difference over the common samples.
        recorded: the original episode.
        replayed: the new episode.
    """

    reproduced: bool
    differences: list[str]
    notes: list[str]
    transitions: int
    stream_deviation: dict[str, float]
    recorded: EpisodeLog
    replayed: EpisodeLog
    extra: dict[str, Any] = field(default_factory=dict)

    def text(self) -> str:
        rec, rep = self.recorded, self.replayed
        head = "REPRODUCED" if self.reproduced else "NOT REPRODUCED"
        lines = [
            f"{head}: {rec.path}",
            f"  recorded  {rec.outcome} after {rec.ticks} ticks, {rec.duration_s:.3f} s",
            f"  replayed  {rep.outcome} after {rep.ticks} ticks, {rep.duration_s:.3f} s",
            f"  status changes compared: {self.transitions}",
        ]
        if self.stream_deviation:
            dev = ", ".join(f"{k} {v:.3g}" for k, v in sorted(self.stream_deviation.items()))
            lines.append(f"  max stream deviation: {dev}")
        lines += [f"  differs: {d}" for d in self.differences[:10]]
        if len(self.differences) > 10:
            lines.append(f"  ... and {len(self.differences) - 10} more")
        lines += [f"  note: {n}" for n in self.notes]
        return "\n".join(lines)


def _describe(log: EpisodeLog, tr: tuple[int, int, str] | None) -> str:
    if tr is None:
        return "nothing"
    return f"{log.node_path(tr[1])} -> {tr[2]} at tick {tr[0]}"


def compare(
    recorded: EpisodeLog, replayed: EpisodeLog, stream_tol: float | None = None
) -> ReplayReport:
    """Compare two episodes of the same run (see :class:`ReplayReport`)."""
    diffs: list[str] = []
    notes: list[str] = []
    shape = [(n["id"], n["parent"], n["name"], n["type"]) for n in recorded.nodes]
    if shape != [(n["id"], n["parent"], n["name"], n["type"]) for n in replayed.nodes]:
        diffs.append("the tree differs from the recorded one (the code changed?)")
    a, b = recorded.transitions(), replayed.transitions()
    complete = recorded.end is not None
    if not complete:
        last = recorded.ticks - 1
        b = [x for x in b if x[0] <= last]
        notes.append(
            f"the recording ends at tick {last} without an end record (crash?); "
            "compared up to there"
        )
    n_cmp = min(len(a), len(b))
    for k in range(n_cmp):
        if a[k] != b[k]:
            diffs.append(
                f"status change #{k}: recorded {_describe(recorded, a[k])}, "
                f"replayed {_describe(replayed, b[k])}"
            )
            break
    else:
        if len(a) != len(b):
            k = n_cmp
            diffs.append(
                f"status change #{k}: recorded "
                f"{_describe(recorded, a[k] if k < len(a) else None)}, replayed "
                f"{_describe(replayed, b[k] if k < len(b) else None)}"
            )
    if complete:
        if recorded.outcome != replayed.outcome:
            diffs.append(f"outcome: recorded {recorded.outcome}, replayed {replayed.outcome}")
        if recorded.reason != replayed.reason:
            diffs.append(
                f"failure reason: recorded {recorded.reason!r}, replayed {replayed.reason!r}"
            )
        if recorded.ticks != replayed.ticks:
            diffs.append(f"ticks: recorded {recorded.ticks}, replayed {replayed.ticks}")
    old, new = recorded.header.get("code_digest"), replayed.header.get("code_digest")
    if old and new and old != new:
        notes.append(f"the sources changed since the recording (code digest {old} -> {new})")
    dev: dict[str, float] = {}
    for name, s in recorded.streams.items():
        r = replayed.streams.get(name)
        if r is None or not len(s.t):
            continue
        n = min(len(s.t), len(r.t))
        if n == 0 or s.v.shape[1:] != r.v.shape[1:]:
            continue
        dt = float(np.max(np.abs(s.t[:n] - r.t[:n])))
        dev[name] = max(float(np.max(np.abs(s.v[:n] - r.v[:n]))), dt)
        if stream_tol is not None and dev[name] > stream_tol:
            diffs.append(f"stream {name}: deviates by {dev[name]:.3g} > {stream_tol:g}")
    return ReplayReport(not diffs, diffs, notes, n_cmp, dev, recorded, replayed)


def replay_episode(
    path: str | Path, *, out_dir: str | Path | None = None, stream_tol: float | None = None
) -> ReplayReport:
    """Re-run the episode logged at ``path`` and compare (see the module docstring).

    Args:
        path: an episode folder.
        out_dir: keep the replay's log here (default: a temporary folder, removed).
        stream_tol: also require every stream within this maximum absolute deviation.

    Raises:
        ArtefactError: the log does not say how to re-run it, or its command is unknown.
    """
    recorded = EpisodeLog.open(path)
    run = recorded.run
    command = run.get("command")
    if not command or "cell" not in run:
        raise ArtefactError(
            f"{recorded.path}: the header's run does not say how to rebuild the "
            "episode (needs command and cell); was it logged by a tendtree "
            "command?"
        )
    if command not in REPLAYERS:
        raise ArtefactError(
            f"{recorded.path}: cannot replay command {command!r}; known: "
            f"{', '.join(sorted(REPLAYERS))}"
        )
    tmp = None
    if out_dir is None:
        tmp = tempfile.mkdtemp(prefix="tendtree-replay-")
        out = Path(tmp) / recorded.path.name
    else:
        out = Path(out_dir)
    try:
        namespace = str(run.get("namespace", recorded.header.get("namespace", "/tendtree")))
        clear_namespace(namespace)
        logger = EpisodeLogger(
            out, {"run": run, "replay_of": str(recorded.path)}, namespace=namespace
        )
        with logger:
            result = REPLAYERS[command](run, logger.on_tick)
            logger.close(result)
        replayed = EpisodeLog.open(out)
        return compare(recorded, replayed, stream_tol)
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
