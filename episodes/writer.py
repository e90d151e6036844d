"""The episode-log writer (format: :mod:`tendtree.episodes.format`).

::

    log = EpisodeLogger(new_episode_dir("runs/log", "teach"), header={"run": run_spec})
    result = run_tree(root, robot, timeout_s=60.0, post_tick=[log.on_tick])
    log.close(result)
"""

from __future__ import annotations

import datetime
import functools
import os
import sys
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
import py_trees
from py_trees.common import Status

from tendtree.behaviours import keys
from tendtree.episodes.format import EVENTS_FILE, FORMAT_NAME, FORMAT_VERSION
from tendtree.episodes.streams import IBVS_STREAM, StreamSpec, default_streams
from tendtree.episodes.values import dumps_record, summarise
from tendtree.skills.jsonio import json_native
from tendtree.trees.structure import tree_structure, walk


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
    """Writes one episode log; give :meth:`on_tick` to :func:`~tendtree.trees.runner.run_tree`
    among its ``post_tick`` hooks.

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
        hdr.update(json_native(dict(header or {})))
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
            end["metrics"] = json_native(metrics)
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
        self._file.write(dumps_record(record) + "\n")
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
            sig = (item.client_name, dumps_record({"v": summary}))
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
        bb = py_trees.blackboard.Blackboard
        steps = bb.get(self._step_key) if self._step_key and bb.exists(self._step_key) else None
        if steps is None:  # the learned leaf's list, in whichever namespace holds one now
            suffix = "/" + keys.STEP_LOG
            self._step_key = next(
                (k for k in sorted(bb.keys()) if k.endswith(suffix) and bb.exists(k)), ""
            )
            steps = bb.get(self._step_key) if self._step_key else None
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


#: The sub-packages of tendtree whose sources make up the code digest.
PACKAGES = ("skills", "behaviours", "trees", "sim", "experiments", "episodes", "cli")


@functools.cache
def code_digest() -> str:
    """SHA-256 (first 16 hex digits) of tendtree's Python sources, taken once per process (the
    code this process runs): tells whether a replay runs the code that made the recording."""
    import hashlib
    import importlib

    h = hashlib.sha256()
    for pkg in PACKAGES:
        mod = importlib.import_module(f"tendtree.{pkg}")
        root = Path(mod.__file__ or "").parent
        for f in sorted(root.rglob("*.py")):
            h.update(f"{pkg}/{f.relative_to(root).as_posix()}".encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:16]
