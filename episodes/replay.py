"""Re-run a logged simulated episode and check that it reproduces.

The header's ``run`` holds what rebuilds the episode::

    {"command": "teach", "cell": {...CellConfig.to_dict()...}, "seed": 0,
     "namespace": "/tendtree", "options": {"timeout_s": 240.0, "occlude": null,
                                            "correct_residual": false, "law": "feedforward",
                                            "station": "B"}}
    {"command": "tend", "cell": {...}, "seed": 3, "skill_dir": "skill", "namespace": "/tend",
     "options": {"insertion": "spiral", "timeout_s": 120.0}}

:func:`replay_episode` runs the same command with the same cell and seed, logs it into a new
episode and compares: the tree, every status change (same node, same status, same tick), the
outcome (status, reason, ticks). Stream samples (wrench, TCP pose, ...) are compared as a
maximum deviation, reported, and part of the verdict only with ``stream_tol``.

Commands are looked up in :data:`REPLAYERS`; :func:`register_replayer` adds one.
"""

from __future__ import annotations

import hashlib
import math
import shutil
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tendtree.behaviours.ibvs_follow import LAWS, IbvsFollowConfig
from tendtree.behaviours.insertion_leaves import insertion_chain, policy_options
from tendtree.behaviours.namespace import clear_namespace
from tendtree.episodes.reader import EpisodeLog
from tendtree.episodes.writer import EpisodeLogger
from tendtree.experiments.teach_sim import teach_in_sim
from tendtree.experiments.tend_sim import tend_in_sim
from tendtree.sim.config import CellConfig
from tendtree.skills import taught_skill
from tendtree.skills.errors import ArtefactError, ConfigError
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
    law: str = "feedforward",
    station: str | None = None,
) -> dict[str, Any]:
    """The header ``run`` of a :func:`~tendtree.experiments.teach_sim.teach_in_sim` episode
    (the IBVS teaching of ``tendtree teach``); ``station`` (None: the first) is recorded only
    when given, so older logs read the same."""
    spec: dict[str, Any] = {
        "command": "teach",
        "cell": cell.to_dict(),
        "seed": int(cell.seed),
        "namespace": namespace,
        "options": {
            "timeout_s": float(timeout_s),
            "occlude": list(occlude) if occlude else None,
            "correct_residual": bool(correct_residual),
            "law": str(law),
        },
    }
    if station is not None:
        spec["options"]["station"] = str(station)
    return spec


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


def _options(run: dict[str, Any], allowed: dict[str, Callable[[str, Any], Any]]) -> dict[str, Any]:
    """The header's run options, each validated like the command-line option it came from."""
    opts = run.get("options") or {}
    if not isinstance(opts, dict):
        raise ArtefactError(f"the log's run.options must be an object, got {opts!r:.80}")
    unknown = sorted(set(opts) - set(allowed))
    if unknown:
        raise ArtefactError(
            f"the log's run.options has unknown option(s) {', '.join(unknown)}; a replay "
            f"takes {', '.join(sorted(allowed))}"
        )
    return {k: allowed[k](f"run.options.{k}", v) for k, v in opts.items()}


def _timeout(name: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 < v <= 3600.0:
        raise ArtefactError(f"{name} must be a time in (0, 3600] s, got {v!r:.80}")
    return float(v)


def _occlusion(name: str, v: Any) -> tuple[float, float] | None:
    if v is None:
        return None
    if (
        not isinstance(v, list)
        or len(v) != 2
        or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)
        or not (0.0 <= v[0] <= 3600.0 and 0.0 < v[1] <= 3600.0)
    ):
        raise ArtefactError(f"{name} must be [start >= 0, duration > 0] in s, got {v!r:.80}")
    return float(v[0]), float(v[1])


def _law(name: str, v: Any) -> str:
    if v not in LAWS:
        raise ArtefactError(f"{name} must be one of {', '.join(LAWS)}, got {v!r:.80}")
    return str(v)


def _station_name(name: str, v: Any) -> str:
    if not isinstance(v, str) or not v or len(v) > 64 or not v.replace("_", "").isalnum():
        raise ArtefactError(f"{name} must be a station name (letters, digits, '_'), got {v!r:.80}")
    return v


def _flag(name: str, v: Any) -> bool:
    if not isinstance(v, bool):
        raise ArtefactError(f"{name} must be true or false, got {v!r:.80}")
    return v


def _insertion(name: str, v: Any) -> str:
    """A leaf name or a chain ``a+b`` of them, as ``--insertion`` takes (``tendtree tend``'s
    default is a chain)."""
    if not isinstance(v, str):
        raise ArtefactError(f"{name} must be an insertion leaf or chain, got {v!r:.80}")
    try:
        insertion_chain(v)
    except ConfigError as e:
        raise ArtefactError(f"{name}: {e}") from None
    return v


def policy_run_options(policy: str) -> dict[str, Any]:
    """The run options that record the rrrl leaf's policy checkpoint ``policy`` ("" for the
    shipped one: nothing): its path and the sha256 of its bytes, which a replay checks."""
    return {"policy": policy, "policy_sha256": file_sha256(policy)} if policy else {}


def file_sha256(path: str | Path) -> str:
    """The sha256 of a file's bytes (hex)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _sha256(name: str, v: Any) -> str:
    if not isinstance(v, str) or len(v) != 64 or any(c not in "0123456789abcdef" for c in v):
        raise ArtefactError(f"{name} must be a sha256 (64 hex digits), got {v!r:.80}")
    return v


def _policy(name: str, v: Any) -> str:
    if not isinstance(v, str) or not v or len(v) > 4096:
        raise ArtefactError(f"{name} must be a policy checkpoint's path, got {v!r:.80}")
    if not Path(v).is_file():
        raise ArtefactError(f"{name}: the policy checkpoint {v} is not there to replay with")
    return v


def _force_every(name: str, v: Any) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= 1000:
        raise ArtefactError(f"{name} must be an integer in [1, 1000], got {v!r:.80}")
    return v


def _cell(run: dict[str, Any]) -> CellConfig:
    cell = run.get("cell")
    if not isinstance(cell, dict):
        raise ArtefactError(f"the log's run.cell must be an object, got {cell!r:.80}")
    return CellConfig.from_dict(cell)


def _replay_teach(run: dict[str, Any], hook: TickHook) -> Any:
    cfg = _cell(run)
    opts = _options(
        run,
        {
            "timeout_s": _timeout,
            "occlude": _occlusion,
            "correct_residual": _flag,
            "law": _law,
            "station": _station_name,
        },
    )
    occ = opts.get("occlude")
    follow = IbvsFollowConfig(law=opts.get("law", "feedforward"))
    with tempfile.TemporaryDirectory(prefix="tendtree-replay-skill-") as tmp:
        res = teach_in_sim(
            cfg,
            out_dir=Path(tmp) / "skill",
            config=TeachingConfig(
                correct_residual=bool(opts.get("correct_residual")), follow=follow
            ),
            namespace=_namespace(run, "/tendtree"),
            timeout_s=float(opts.get("timeout_s", 240.0)),
            occlude=occ,
            post_tick=[hook],
            station=opts.get("station"),
        )
    return res.run


def _replay_tend(run: dict[str, Any], hook: TickHook) -> Any:
    cfg = _cell(run)
    opts = _options(
        run,
        {
            "insertion": _insertion,
            "timeout_s": _timeout,
            "force_every": _force_every,
            "policy": _policy,
            "policy_sha256": _sha256,
        },
    )
    skill_dir = run.get("skill_dir")
    if not skill_dir or not isinstance(skill_dir, str):
        raise ArtefactError("the log's run has no skill_dir: cannot rebuild the tending episode")
    skill, _, _ = taught_skill.load(skill_dir)
    insertion = opts.pop("insertion", "rrrl")
    policy, sha = opts.pop("policy", None), opts.pop("policy_sha256", None)
    if policy and sha and file_sha256(policy) != sha:
        raise ArtefactError(
            f"the policy checkpoint {policy} changed since the episode was logged (sha256 "
            f"{file_sha256(policy)[:12]}..., logged {sha[:12]}...): cannot replay with it"
        )
    opts |= policy_options(insertion, policy)
    # a TrialResult reads as a run result: status, ticks, duration_s, reason
    return tend_in_sim(
        skill, cfg, insertion, namespace=_namespace(run, "/tend"), post_tick=[hook], **opts
    )


def _namespace(run: dict[str, Any], default: str) -> str:
    ns = run.get("namespace", default)
    if not isinstance(ns, str) or not ns.startswith("/") or len(ns) > 200:
        raise ArtefactError(f"the log's run.namespace must be a '/name', got {ns!r:.80}")
    return ns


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
    dev = _compare_streams(recorded, replayed, stream_tol, diffs, notes)
    return ReplayReport(not diffs, diffs, notes, n_cmp, dev, recorded, replayed)


def _compare_streams(
    recorded: EpisodeLog,
    replayed: EpisodeLog,
    stream_tol: float | None,
    diffs: list[str],
    notes: list[str],
) -> dict[str, float]:
    """Every stream compared, or said why not: a stream missing on one side or of another
    shape is a difference; NaN samples must sit at the same places on both sides."""
    if stream_tol is not None and not (math.isfinite(stream_tol) and stream_tol >= 0.0):
        raise ConfigError(f"stream_tol must be a finite number >= 0, got {stream_tol!r}")
    dev: dict[str, float] = {}
    for name in sorted(set(recorded.streams) | set(replayed.streams)):
        s, r = recorded.streams.get(name), replayed.streams.get(name)
        if s is None or r is None:
            side = "replay" if r is None else "recording"
            if (s if r is None else r).t.size:
                diffs.append(f"stream {name}: missing in the {side}")
            continue
        if s.v.shape[1:] != r.v.shape[1:]:
            diffs.append(f"stream {name}: {s.v.shape[1]} columns recorded, {r.v.shape[1]} replayed")
            continue
        n = min(len(s.t), len(r.t))
        if len(s.t) != len(r.t) and recorded.end is not None:
            diffs.append(f"stream {name}: {len(s.t)} samples recorded, {len(r.t)} replayed")
        if n == 0:
            notes.append(f"stream {name}: not compared (no samples)")
            continue
        a_v, b_v = s.v[:n], r.v[:n]
        nan_a, nan_b = ~np.isfinite(a_v), ~np.isfinite(b_v)
        if not np.array_equal(nan_a, nan_b):
            k = int(np.flatnonzero((nan_a != nan_b).any(axis=1))[0])
            diffs.append(f"stream {name}: non-finite samples differ (first at sample {k})")
            continue
        if nan_a.any():
            notes.append(f"stream {name}: {int(nan_a.any(axis=1).sum())} non-finite samples")
        finite = ~nan_a
        dv = float(np.max(np.abs(a_v[finite] - b_v[finite]), initial=0.0))
        dev[name] = max(dv, float(np.max(np.abs(s.t[:n] - r.t[:n]))))
        if stream_tol is not None and dev[name] > stream_tol:
            diffs.append(f"stream {name}: deviates by {dev[name]:.3g} > {stream_tol:g}")
    return dev


def replay_episode(
    path: str | Path, *, out_dir: str | Path | None = None, stream_tol: float | None = None
) -> ReplayReport:
    """Re-run the episode logged at ``path`` and compare (see the module docstring).

    Args:
        path: an episode folder.
        out_dir: keep the replay's log here, a new (or empty) folder (default: a temporary
            folder, removed).
        stream_tol: also require every stream within this maximum absolute deviation.

    Raises:
        ArtefactError: the log does not say how to re-run it, its command is unknown, its run
            options are invalid, or ``out_dir`` already holds something.
        ConfigError: ``stream_tol`` is not a finite number >= 0.
    """
    if stream_tol is not None and not (math.isfinite(stream_tol) and stream_tol >= 0.0):
        raise ConfigError(f"stream_tol must be a finite number >= 0, got {stream_tol!r}")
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
        if out.exists() and (not out.is_dir() or any(out.iterdir())):
            raise ArtefactError(
                f"refusing to write the replay into {out}: it exists and is not an empty "
                "folder (a replay never appends to or overwrites an episode); give a new folder"
            )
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
