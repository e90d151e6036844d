"""Episode logs: what a tree did, tick by tick, in a documented, versioned, append-only format.

Writing::

    log = EpisodeLogger(new_episode_dir("runs/log", "teach"), header={"run": run_spec})
    result = run_tree(root, robot, timeout_s=60.0, on_tick=log.on_tick)
    log.close(result)

Reading::

    ep = EpisodeLog.open("runs/log/0000-teach")
    ep.outcome, ep.failures, ep.streams["wrench"].v

Format ``tendtree.episode_log`` version 1.0 (also in ``docs/episode-log.md``)
-------------------------------------------------------------------------------

An episode is a folder holding ``episode.jsonl`` and ``streams-NNNN.npz`` chunk files. A log
folder (the ``--log DIR`` of a command) holds one episode folder per episode, named
``NNNN-<label>``.

``episode.jsonl`` is JSON lines, one record per line, each a JSON object with a ``"type"``. The
file is only appended to, and flushed after every line, so a run that crashes leaves every
record written before the crash. Times ``t`` are on the robot clock [s]; ``i`` is the tick
index (0 for the first tick). Records:

``header`` (first line)
    ``format`` ("tendtree.episode_log"), ``version`` ("MAJOR.MINOR"), ``run`` (what is needed to
    re-run the episode: ``command`` "teach"/"tend", ``cell`` (CellConfig dict), ``seed``,
    ``namespace``, ``options`` (the tree's options), ``skill_dir`` for tend), ``argv``,
    ``tendtree_version``, ``code_digest`` (hash of the sources, :func:`code_digest`),
    ``created`` (wall-clock ISO time, metadata only), ``streams`` (name → rate [Hz], unit,
    columns; may come in a ``streams`` record), ``tree`` (the nodes, see below; may be null and
    come in a ``tree`` record).
``tree``
    ``nodes``: one dict per node in pre-order (``id`` 0 is the root): ``id``, ``parent``,
    ``name``, ``type``, ``kind``, ``memory``, ``policy``, ``slot``
    (:func:`tendtree.trees.show.tree_structure`). Status records refer to nodes by ``id``.
``status``
    ``i``, ``t``, ``changed``: {node id (string): status} for every node whose status differs
    from the previous tick ("RUNNING", "SUCCESS", "FAILURE", "INVALID"); only ticks where
    something changed are written. A node starts as "INVALID".
``failure``
    ``i``, ``t``, ``node``, ``name``, ``message``: a leaf changed to FAILURE, with its feedback.
``bb``
    ``i``, ``t``, ``key`` (absolute), ``client`` (the writer's name), ``op`` ("INITIALISED",
    "WRITE", "UNSET"), ``value``: a summary (:func:`summarise`: numbers and strings as they are,
    arrays of at most 16 elements in full, larger ones as ``{"array": shape, "dtype", "min",
    "max"}``, dataclasses by their fields). A write whose writer and summary equal the previous
    one of that key is counted, not written (``end.bb_repeats``).
``step``
    ``i``, ``t``, ``record``: one decision of a learned leaf (the new entries of the
    blackboard's ``step_log`` list: state, action, α, ...), summarised.
``chunk``
    ``file``, ``t0``, ``t1``, ``counts`` (samples per stream): a chunk file was completed.
``end`` (last line of a complete episode)
    ``status``, ``ticks``, ``duration_s``, ``reason`` (the failure reason, "" on success),
    ``metrics`` (optional dict), ``bb_repeats``, ``wall_s`` (metadata only). Missing when the run
    crashed or was killed.

``streams-NNNN.npz`` (NumPy ``savez``, no pickled objects) holds, for every stream with samples
in that chunk, ``<name>.t`` (n,) [s] and ``<name>.v`` (n, k). A chunk is written to a temporary
name and renamed, so a chunk file is always complete; chunks are written every ``chunk_s`` of
robot time and at the end, so a crash loses at most the last ``chunk_s`` of stream samples.
Streams (sampled on the robot clock at their own rates):

============== ============================================ ======================
name           columns                                      unit
============== ============================================ ======================
wrench         fx fy fz tx ty tz (TCP frame, filtered)      N, N·m
tcp            x y z rx ry rz (base_T_tcp, rotation vector) m, rad
q              q1..q6                                       rad
holder_wrench  fx fy fz tx ty tz (simulation ground truth)  N, N·m
contact_force  robot links/tool contact |F| (sim truth)     N
ibvs_error_px  RMS feature error, at each write of the key  px
============== ============================================ ======================

Readers accept every file of the same major version (unknown record types and fields are
ignored: minor versions only add), refuse other major versions with an
:class:`~tendtree.skills.errors.ArtefactError`, and ignore a truncated last line.
"""

from __future__ import annotations

import dataclasses
import datetime
import functools
import io
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import py_trees
from py_trees.common import Status

from tendtree.behaviours import keys
from tendtree.skills.errors import ArtefactError
from tendtree.skills.transforms import R_to_rotvec
from tendtree.trees.show import tree_structure, walk

FORMAT_NAME = "tendtree.episode_log"
#: "MAJOR.MINOR": a reader accepts its own major version; minor versions only add fields/records.
FORMAT_VERSION = "1.0"
EVENTS_FILE = "episode.jsonl"
CHUNK_GLOB = "streams-*.npz"
#: Arrays with at most this many elements are logged in full.
FULL_ARRAY_MAX = 16
_STR_MAX = 300

TickHook = Callable[[py_trees.trees.BehaviourTree, Any], None]


# --- value summaries ---------------------------------------------------------------------------
def _num(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def summarise(value: Any, depth: int = 0) -> Any:
    """A JSON-native summary of a blackboard value: scalars and short strings as they are, small
    arrays in full, large arrays by shape and range, containers and dataclasses shallowly."""
    if value is None or isinstance(value, bool):
        return value
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return _num(float(value))
    if isinstance(value, str):
        return value if len(value) <= _STR_MAX else value[:_STR_MAX] + "…"
    if isinstance(value, np.ndarray):
        if value.size <= FULL_ARRAY_MAX and value.dtype.kind in "biuf":
            return (
                [summarise(v) for v in value.tolist()]
                if value.ndim == 1
                else {"array": list(value.shape), "values": _plain_list(value)}
            )
        d: dict[str, Any] = {"array": list(value.shape), "dtype": str(value.dtype)}
        if value.dtype.kind in "biuf" and value.size:
            d["min"], d["max"] = _num(float(np.min(value))), _num(float(np.max(value)))
        return d
    if depth >= 2:
        return {"type": type(value).__name__}
    if isinstance(value, (list, tuple)):
        if len(value) <= 8:
            return [summarise(v, depth + 1) for v in value]
        return {"list": len(value), "last": summarise(value[-1], depth + 1)}
    if isinstance(value, dict):
        items = list(value.items())
        out = {str(k): summarise(v, depth + 1) for k, v in items[:24]}
        if len(items) > 24:
            out["…"] = f"{len(items) - 24} more"
        return out
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {
            "type": type(value).__name__,
            "fields": {
                f.name: summarise(getattr(value, f.name), depth + 1)
                for f in dataclasses.fields(value)
            },
        }
    if hasattr(value, "value") and type(value).__module__ == "py_trees.common":
        return str(value.value)
    return {"type": type(value).__name__, "repr": repr(value)[:120]}


def _plain_list(a: np.ndarray) -> Any:
    return (
        [[_num(float(x)) for x in row] for row in a.reshape(a.shape[0], -1).tolist()]
        if a.ndim > 1
        else [_num(float(x)) for x in a.tolist()]
    )


def _dumps(record: dict[str, Any]) -> str:
    return json.dumps(record, separators=(",", ":"), allow_nan=False, default=_json_default)


def _json_default(o: Any) -> Any:
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    if isinstance(o, np.ndarray):
        return summarise(o)
    if isinstance(o, Path):
        return str(o)
    return repr(o)


def _finite(o: Any) -> Any:
    """Replace NaN/inf (not JSON) by None, recursively."""
    if isinstance(o, float):
        return o if math.isfinite(o) else None
    if isinstance(o, dict):
        return {str(k): _finite(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_finite(v) for v in o]
    if isinstance(o, np.ndarray):
        return _finite(o.tolist())
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return _finite(o.item())
    return o


# --- streams -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class StreamSpec:
    """A sensor stream sampled on the robot clock.

    Attributes:
        name: the stream's name in the chunk files.
        rate_hz: sampling rate [Hz] (0: sampled by events, not by the clock).
        unit: unit of the columns.
        columns: column names.
        read: ``read(robot) -> array (k,)``; None for event streams.
    """

    name: str
    rate_hz: float
    unit: str
    columns: tuple[str, ...]
    read: Callable[[Any], np.ndarray] | None = None

    def describe(self) -> dict[str, Any]:
        return {"rate_hz": self.rate_hz, "unit": self.unit, "columns": list(self.columns)}


def _tcp6(robot: Any) -> np.ndarray:
    T = robot.tcp_pose()
    return np.concatenate([T[:3, 3], R_to_rotvec(T[:3, :3])])


def default_streams(robot: Any | None = None, rate_hz: float = 50.0) -> list[StreamSpec]:
    """Wrench, TCP pose and joints at ``rate_hz`` for any robot; for the simulated cell also the
    ground-truth holder wrench and robot contact force (``robot.cell``)."""
    streams = [
        StreamSpec(
            "wrench", rate_hz, "N, N·m", ("fx", "fy", "fz", "tx", "ty", "tz"), lambda r: r.wrench()
        ),
        StreamSpec("tcp", rate_hz, "m, rad", ("x", "y", "z", "rx", "ry", "rz"), _tcp6),
        StreamSpec(
            "q", rate_hz, "rad", tuple(f"q{i}" for i in range(1, 7)), lambda r: r.joint_positions()
        ),
    ]
    cell = getattr(robot, "cell", None)
    if cell is not None and hasattr(cell, "holder_wrench_filtered"):
        streams.append(
            StreamSpec(
                "holder_wrench",
                rate_hz,
                "N, N·m",
                ("fx", "fy", "fz", "tx", "ty", "tz"),
                lambda r: np.array(r.cell.holder_wrench_filtered, float),
            )
        )
    if cell is not None and hasattr(cell, "robot_contact_force"):
        streams.append(
            StreamSpec(
                "contact_force",
                rate_hz,
                "N",
                ("f",),
                lambda r: np.array([r.cell.robot_contact_force()], float),
            )
        )
    return streams


IBVS_STREAM = StreamSpec("ibvs_error_px", 0.0, "px", ("rms",))


# --- writer ------------------------------------------------------------------------------------
def new_episode_dir(log_dir: str | Path, label: str) -> Path:
    """The next free ``log_dir/NNNN-<label>`` (created)."""
    root = Path(log_dir)
    root.mkdir(parents=True, exist_ok=True)
    taken = [int(p.name[:4]) for p in root.iterdir() if p.is_dir() and p.name[:4].isdigit()]
    n = max(taken, default=-1) + 1
    while True:
        path = root / f"{n:04d}-{label}"
        try:
            path.mkdir()
            return path
        except FileExistsError:  # another process took it
            n += 1


class EpisodeLogger:
    """Writes one episode log; pass :meth:`on_tick` to :func:`~tendtree.trees.runner.run_tree`.

    The logger reads the tree, the blackboard and the robot; it changes nothing, so a logged
    run is the same as an unlogged one (it enables py_trees' blackboard activity stream, which
    only records). Wall time is recorded as metadata only.

    Args:
        path: the episode folder (created); see :func:`new_episode_dir`.
        header: extra header fields, above all ``run`` (what replay needs, see the format).
        root: the tree, if known now (otherwise taken at the first tick).
        namespace: the episode's blackboard namespace (metadata; the ``step_log`` and
            ``ibvs_error_px`` keys are found in any namespace).
        streams: the sampled streams; default :func:`default_streams` of the first tick's robot.
        rate_hz: rate of the default streams [Hz].
        chunk_s: robot time between chunk files [s].
    """

    def __init__(
        self,
        path: str | Path,
        header: dict[str, Any] | None = None,
        *,
        root: py_trees.behaviour.Behaviour | None = None,
        namespace: str = "/tendtree",
        streams: list[StreamSpec] | None = None,
        rate_hz: float = 50.0,
        chunk_s: float = 1.0,
    ) -> None:
        self.path = Path(path)
        self.path.mkdir(parents=True, exist_ok=True)
        self.namespace = "/" + namespace.strip("/")
        self.rate_hz = rate_hz
        self.chunk_s = chunk_s
        self._streams = streams
        self._file = open(self.path / EVENTS_FILE, "a", encoding="utf-8")  # noqa: SIM115
        self._wall0 = time.monotonic()
        self._nodes: list[py_trees.behaviour.Behaviour] = []
        self._last: list[Status] = []
        self._tick = -1
        self._t_last = 0.0
        self._next_sample: dict[str, float] = {}
        self._buf: dict[str, tuple[list[float], list[np.ndarray]]] = {}
        self._chunk_index = 0
        self._chunk_t0: float | None = None
        self._steps_seen = 0
        self._step_key = ""
        self._bb_last: dict[str, tuple[str, str]] = {}
        self.bb_repeats: dict[str, int] = {}
        self.closed = False
        hdr: dict[str, Any] = {
            "type": "header",
            "format": FORMAT_NAME,
            "version": FORMAT_VERSION,
            "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
            "tendtree_version": _version(),
            "code_digest": code_digest(),
            "argv": list(sys.argv),
            "namespace": self.namespace,
            "run": {},
            "tree": None,
        }
        hdr.update(_finite(dict(header or {})))
        if root is not None:
            hdr["tree"] = tree_structure(root)
            self._attach(root)
        if streams is not None:
            hdr["streams"] = self._describe_streams(streams)
        self._header_has_streams = streams is not None
        self._write(hdr)
        self._activity_ready = False
        self._enable_activity_stream()

    # --- hooks ---------------------------------------------------------------------------------
    def on_tick(self, tree: py_trees.trees.BehaviourTree, robot: Any) -> None:
        """Record the tick that has just run (call after every tick, before the robot steps)."""
        if self.closed:
            return
        self._tick += 1
        i, t = self._tick, float(robot.time)
        if not self._nodes:
            self._attach(tree.root)
            self._write({"type": "tree", "nodes": tree_structure(tree.root)})
        if self._streams is None:
            self._streams = default_streams(robot, self.rate_hz)
        if not self._header_has_streams:
            self._write({"type": "streams", "streams": self._describe_streams(self._streams)})
            self._header_has_streams = True
        self._log_statuses(i, t)
        self._log_blackboard(i, t)
        self._log_steps(i, t)
        self._sample(robot, t)
        if self._chunk_t0 is None:
            self._chunk_t0 = t
        elif t - self._chunk_t0 >= self.chunk_s:
            self._flush_chunk(t)

    def close(
        self, result: Any = None, metrics: dict[str, Any] | None = None, error: str | None = None
    ) -> None:
        """Write the remaining samples and the ``end`` record.

        Args:
            result: a :class:`~tendtree.trees.runner.RunResult` (status, ticks, duration, reason);
                None when the run raised (give ``error``).
            metrics: figures of merit to keep with the episode.
            error: what went wrong when there is no result.
        """
        if self.closed:
            return
        self._log_blackboard(self._tick, self._t_last)
        self._flush_chunk(self._t_last)
        end: dict[str, Any] = {
            "type": "end",
            "ticks": self._tick + 1,
            "wall_s": round(time.monotonic() - self._wall0, 3),
            "bb_repeats": self.bb_repeats,
        }
        if result is not None:
            ticks = int(result.ticks) if int(result.ticks) >= 0 else self._tick + 1
            end |= {
                "status": result.status.name,
                "ticks": ticks,
                "duration_s": float(result.duration_s),
                "reason": str(result.reason or ""),
            }
        else:
            end |= {"status": "ABORTED", "reason": error or "the run raised"}
        if metrics:
            end["metrics"] = _finite(metrics)
        self._write(end)
        self._file.close()
        self.closed = True

    def __enter__(self) -> EpisodeLogger:
        return self

    def __exit__(self, exc_type: Any, exc: BaseException | None, tb: Any) -> None:
        if not self.closed:
            self.close(None, error=f"{type(exc).__name__}: {exc}" if exc else "not closed")

    # --- internals -----------------------------------------------------------------------------
    def _describe_streams(self, streams: Iterable[StreamSpec]) -> dict[str, Any]:
        d = {s.name: s.describe() for s in streams}
        d[IBVS_STREAM.name] = IBVS_STREAM.describe()
        return d

    def _write(self, record: dict[str, Any]) -> None:
        self._file.write(_dumps(record) + "\n")
        self._file.flush()

    def _attach(self, root: py_trees.behaviour.Behaviour) -> None:
        self._nodes = [n for _, _, n in walk(root)]
        self._last = [Status.INVALID] * len(self._nodes)

    def _enable_activity_stream(self) -> None:
        bb = py_trees.blackboard.Blackboard
        if bb.activity_stream is None:
            bb.enable_activity_stream(maximum_size=10**7)
        else:
            bb.activity_stream.maximum_size = max(bb.activity_stream.maximum_size, 10**7)
        bb.activity_stream.clear()  # type: ignore[union-attr]

    def _log_statuses(self, i: int, t: float) -> None:
        self._t_last = t
        changed: dict[str, str] = {}
        for k, node in enumerate(self._nodes):
            s = node.status
            if s is not self._last[k]:
                self._last[k] = s
                changed[str(k)] = s.name
                if s is Status.FAILURE and not node.children:
                    self._write(
                        {
                            "type": "failure",
                            "i": i,
                            "t": t,
                            "node": k,
                            "name": node.name,
                            "message": str(node.feedback_message or ""),
                        }
                    )
        if changed:
            self._write({"type": "status", "i": i, "t": t, "changed": changed})

    def _log_blackboard(self, i: int, t: float) -> None:
        stream = py_trees.blackboard.Blackboard.activity_stream
        if stream is None:  # cleared by someone (Blackboard.clear()): start again
            self._enable_activity_stream()
            return
        items, stream.data = stream.data, []
        ibvs_suffix = "/" + keys.IBVS_ERROR_PX
        for item in items:
            op = item.activity_type
            if op not in ("INITIALISED", "WRITE", "UNSET"):
                continue
            value = item.current_value
            if item.key.endswith(ibvs_suffix) and isinstance(value, (int, float)):
                self._append(IBVS_STREAM.name, t, np.array([float(value)]))
                continue  # a stream, not a bb record (30 Hz)
            summary = summarise(value)
            sig = (item.client_name, _dumps({"v": summary}))
            if op == "WRITE" and self._bb_last.get(item.key) == sig:
                self.bb_repeats[item.key] = self.bb_repeats.get(item.key, 0) + 1
                continue
            self._bb_last[item.key] = sig
            self._write(
                {
                    "type": "bb",
                    "i": i,
                    "t": t,
                    "key": item.key,
                    "client": item.client_name,
                    "op": op,
                    "value": summary,
                }
            )

    def _log_steps(self, i: int, t: float) -> None:
        storage = py_trees.blackboard.Blackboard.storage
        steps = storage.get(self._step_key) if self._step_key else None
        if steps is None:
            self._step_key = next((k for k in storage if k.endswith("/" + keys.STEP_LOG)), "")
            steps = storage.get(self._step_key) if self._step_key else None
        if not isinstance(steps, (list, tuple)):
            return
        if len(steps) < self._steps_seen:  # a new list (a new episode of the leaf)
            self._steps_seen = 0
        for rec in steps[self._steps_seen :]:
            self._write({"type": "step", "i": i, "t": t, "record": summarise(rec)})
        self._steps_seen = len(steps)

    def _sample(self, robot: Any, t: float) -> None:
        assert self._streams is not None
        for s in self._streams:
            if s.read is None or s.rate_hz <= 0:
                continue
            due = self._next_sample.get(s.name)
            if due is not None and t < due - 1e-9:
                continue
            self._next_sample[s.name] = (due if due is not None else t) + 1.0 / s.rate_hz
            if t >= self._next_sample[s.name]:  # fell behind (slow ticks): re-anchor
                self._next_sample[s.name] = t + 1.0 / s.rate_hz
            self._append(s.name, t, np.asarray(s.read(robot), float).reshape(-1))

    def _append(self, name: str, t: float, v: np.ndarray) -> None:
        ts, vs = self._buf.setdefault(name, ([], []))
        ts.append(t)
        vs.append(v)

    def _flush_chunk(self, t: float) -> None:
        if not any(ts for ts, _ in self._buf.values()):
            self._chunk_t0 = t
            return
        arrays: dict[str, np.ndarray] = {}
        counts: dict[str, int] = {}
        t0 = min(ts[0] for ts, _ in self._buf.values() if ts)
        for name, (ts, vs) in self._buf.items():
            if ts:
                arrays[f"{name}.t"] = np.asarray(ts, float)
                arrays[f"{name}.v"] = np.stack(vs).astype(float)
                counts[name] = len(ts)
        fname = f"streams-{self._chunk_index:04d}.npz"
        tmp = self.path / f".{fname}.tmp"
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)  # type: ignore[arg-type]
        os.replace(tmp, self.path / fname)
        self._write({"type": "chunk", "file": fname, "t0": t0, "t1": t, "counts": counts})
        self._chunk_index += 1
        self._buf = {}
        self._chunk_t0 = t


def _version() -> str:
    try:
        from importlib.metadata import version

        return version("tendtree")
    except Exception:  # noqa: BLE001 - metadata is optional (source checkout)
        return "unknown"


@functools.cache
def code_digest() -> str:
    """SHA-256 (first 16 hex digits) of tendtree's Python sources, taken once per process (the
    code this process runs): tells whether a replay runs the code that made the recording."""
    import hashlib
    import importlib

    h = hashlib.sha256()
    for pkg in ("skills", "behaviours", "trees", "sim"):
        mod = importlib.import_module(f"tendtree.{pkg}")
        root = Path(mod.__file__ or "").parent
        for f in sorted(root.rglob("*.py")):
            h.update(f"{pkg}/{f.relative_to(root).as_posix()}".encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:16]


def chain(*hooks: TickHook | None) -> TickHook:
    """One ``on_tick`` calling every given hook in order (None entries are skipped)."""
    live = [h for h in hooks if h is not None]

    def on_tick(tree: py_trees.trees.BehaviourTree, robot: Any) -> None:
        for h in live:
            h(tree, robot)

    return on_tick


# --- reader ------------------------------------------------------------------------------------
@dataclass
class Stream:
    """One sensor stream: sample times ``t`` (n,) [s] and values ``v`` (n, k)."""

    t: np.ndarray
    v: np.ndarray
    unit: str = ""
    columns: tuple[str, ...] = ()


@dataclass
class EpisodeLog:
    """One episode read back (see the module docstring for the format).

    Attributes:
        path: the episode folder.
        header: the header record.
        nodes: the tree's nodes (pre-order dicts), [] if the episode died before its first tick.
        records: every record after the header, in file order.
        streams: name → :class:`Stream`, the chunks concatenated.
        end: the end record, None when the run did not finish (crash, kill).
        truncated: the last line was cut off (and ignored).
    """

    path: Path
    header: dict[str, Any]
    nodes: list[dict[str, Any]]
    records: list[dict[str, Any]]
    streams: dict[str, Stream] = field(default_factory=dict)
    end: dict[str, Any] | None = None
    truncated: bool = False

    @classmethod
    def open(cls, path: str | Path) -> EpisodeLog:
        """Read an episode folder (or its ``episode.jsonl``).

        Raises:
            ArtefactError: not an episode log, another major version, or a corrupt line that is
                not the last one.
        """
        p = Path(path)
        folder = p.parent if p.is_file() else p
        events = folder / EVENTS_FILE
        if not events.is_file():
            raise ArtefactError(f"{folder}: not an episode log (no {EVENTS_FILE})")
        raw = events.read_bytes().decode("utf-8", errors="replace")
        lines = raw.split("\n")
        truncated = False
        if lines and lines[-1] == "":
            lines.pop()
        elif lines:  # no final newline: the writer died mid-line
            truncated = True
        records: list[dict[str, Any]] = []
        for n, line in enumerate(lines):
            try:
                rec = json.loads(line)
                if not isinstance(rec, dict):
                    raise ValueError("not a JSON object")
            except ValueError as e:
                if n == len(lines) - 1:
                    truncated = True
                    break
                raise ArtefactError(f"{events}:{n + 1}: corrupt record ({e})") from None
            else:
                if truncated and n == len(lines) - 1:
                    truncated = False  # complete JSON, only the newline was lost
                records.append(rec)
        if not records or records[0].get("type") != "header":
            raise ArtefactError(f"{events}: the first line is not an episode-log header")
        header = records.pop(0)
        check_version(header, str(events))
        nodes = header.get("tree") or []
        end = None
        descr: dict[str, Any] = dict(header.get("streams") or {})
        for rec in records:
            if rec.get("type") == "tree" and not nodes:
                nodes = rec.get("nodes") or []
            elif rec.get("type") == "streams":
                descr.update(rec.get("streams") or {})
            elif rec.get("type") == "end":
                end = rec
        log = cls(folder, header, list(nodes), records, end=end, truncated=truncated)
        log.streams = _read_chunks(folder, descr)
        return log

    # --- views ---------------------------------------------------------------------------------
    def of_type(self, kind: str) -> list[dict[str, Any]]:
        return [r for r in self.records if r.get("type") == kind]

    @property
    def run(self) -> dict[str, Any]:
        return dict(self.header.get("run") or {})

    @property
    def outcome(self) -> str:
        """SUCCESS, FAILURE, ABORTED, or INCOMPLETE (no end record)."""
        return str(self.end.get("status", "INCOMPLETE")) if self.end else "INCOMPLETE"

    @property
    def reason(self) -> str:
        if self.end and self.end.get("reason"):
            return str(self.end["reason"])
        for r in reversed(self.of_type("bb")):
            if r.get("key", "").endswith("/" + keys.FAILURE_REASON) and r.get("value"):
                return str(r["value"])
        return ""

    @property
    def duration_s(self) -> float:
        if self.end and self.end.get("duration_s") is not None:
            return float(self.end["duration_s"])
        ts = [r["t"] for r in self.records if "t" in r and isinstance(r["t"], (int, float))]
        return float(max(ts) - min(ts)) if ts else 0.0

    @property
    def ticks(self) -> int:
        if self.end:
            return int(self.end.get("ticks", 0))
        ids = [r["i"] for r in self.records if isinstance(r.get("i"), int)]
        return max(ids) + 1 if ids else 0

    @property
    def failures(self) -> list[dict[str, Any]]:
        return self.of_type("failure")

    @property
    def steps(self) -> list[dict[str, Any]]:
        return self.of_type("step")

    def transitions(self) -> list[tuple[int, int, str]]:
        """Every status change as ``(tick, node id, status)``, in order."""
        out = []
        for r in self.of_type("status"):
            for k, s in sorted(r["changed"].items(), key=lambda kv: int(kv[0])):
                out.append((int(r["i"]), int(k), str(s)))
        return out

    def node_name(self, node_id: int) -> str:
        return self.nodes[node_id]["name"] if 0 <= node_id < len(self.nodes) else f"#{node_id}"

    def node_path(self, node_id: int) -> str:
        """``Root > Parent > Node`` of a node id."""
        names = []
        k = node_id
        while 0 <= k < len(self.nodes):
            names.append(self.nodes[k]["name"])
            k = int(self.nodes[k]["parent"])
        return " > ".join(reversed(names)) if names else f"#{node_id}"

    def intervals(self, parent: int = 0) -> list[tuple[str, float, float, str]]:
        """Phases: for each child of ``parent``, ``(name, t_start, t_end, final status)`` of every
        stretch it ran (from RUNNING or a direct result to the next result)."""
        children = {n["id"] for n in self.nodes if n["parent"] == parent}
        t_end_all = self.records[-1].get("t", 0.0) if self.records else 0.0
        t_end_all = max(
            [r["t"] for r in self.records if isinstance(r.get("t"), (int, float))],
            default=t_end_all,
        )
        open_: dict[int, float] = {}
        out: list[tuple[str, float, float, str]] = []
        for r in self.of_type("status"):
            for k, s in r["changed"].items():
                k = int(k)
                if k not in children:
                    continue
                t = float(r["t"])
                if s == "RUNNING":
                    open_.setdefault(k, t)
                elif s in ("SUCCESS", "FAILURE"):
                    out.append((self.node_name(k), open_.pop(k, t), t, s))
                elif s == "INVALID" and k in open_:
                    out.append((self.node_name(k), open_.pop(k), t, "INVALID"))
        for k, t0 in open_.items():
            out.append((self.node_name(k), t0, float(t_end_all), "RUNNING"))
        return sorted(out, key=lambda x: x[1])

    def bb_values(self, key: str) -> list[dict[str, Any]]:
        """The ``bb`` records of ``key`` (relative to the namespace, or absolute)."""
        suffix = "/" + key.strip("/")
        return [r for r in self.of_type("bb") if r.get("key", "").endswith(suffix)]


def check_version(header: dict[str, Any], where: str) -> None:
    """Accept headers of this format and major version.

    Raises:
        ArtefactError: another format or another major version, with what to do.
    """
    if header.get("format") != FORMAT_NAME:
        raise ArtefactError(
            f"{where}: not a tendtree episode log (format {header.get('format')!r},"
            f" expected {FORMAT_NAME!r})"
        )
    version = str(header.get("version", ""))
    major = version.split(".")[0]
    ours = FORMAT_VERSION.split(".")[0]
    if not major.isdigit() or major != ours:
        raise ArtefactError(
            f"{where}: episode-log format version {version!r} is not supported; "
            f"this tendtree reads version {ours}.x (use the tendtree release that "
            "wrote the log)"
        )


def _read_chunks(folder: Path, descr: dict[str, Any]) -> dict[str, Stream]:
    parts: dict[str, tuple[list[np.ndarray], list[np.ndarray]]] = {}
    for f in sorted(folder.glob(CHUNK_GLOB)):
        try:
            with np.load(io.BytesIO(f.read_bytes()), allow_pickle=False) as z:
                names = {k[:-2] for k in z.files if k.endswith(".t")}
                for n in names:
                    ts, vs = parts.setdefault(n, ([], []))
                    ts.append(np.asarray(z[f"{n}.t"], float))
                    v = np.asarray(z[f"{n}.v"], float)
                    vs.append(v.reshape(len(v), -1))
        except (OSError, ValueError, KeyError) as e:
            raise ArtefactError(f"{f}: unreadable stream chunk ({e})") from None
    out = {}
    for n, (ts, vs) in parts.items():
        d = descr.get(n) or {}
        out[n] = Stream(
            np.concatenate(ts),
            np.concatenate(vs),
            str(d.get("unit", "")),
            tuple(d.get("columns", ())),
        )
    return out


def find_episodes(path: str | Path) -> list[Path]:
    """The episode folders at ``path``: itself if it is one, else its sub-folders that are.

    Raises:
        ArtefactError: no episode there.
    """
    p = Path(path)
    if p.is_file() and p.name == EVENTS_FILE:
        return [p.parent]
    if (p / EVENTS_FILE).is_file():
        return [p]
    if p.is_dir():
        eps = sorted(d for d in p.iterdir() if (d / EVENTS_FILE).is_file())
        if eps:
            return eps
    raise ArtefactError(
        f"{path}: no episode log here (expected {EVENTS_FILE} in it or in its "
        "sub-folders; write one with --log DIR)"
    )
