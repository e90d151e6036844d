"""The episode-log reader (format: :mod:`tendtree.episodes.format`).

::

    ep = EpisodeLog.open("runs/log/0000-teach")
    ep.outcome, ep.failures, ep.streams["wrench"].v
"""

from __future__ import annotations

import io
import json
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tendtree.behaviours import keys
from tendtree.episodes.format import CHUNK_GLOB, EVENTS_FILE, check_version
from tendtree.skills.errors import ArtefactError

#: Largest ``episode.jsonl`` and stream chunk a reader opens [bytes]; a log of a 10-minute
#: episode is a few MB.
MAX_EVENTS_BYTES = 512 * 2**20
MAX_CHUNK_BYTES = 256 * 2**20
_STATUSES = {"RUNNING", "SUCCESS", "FAILURE", "INVALID"}
_NUMBER = (int, float)
#: The fields a reader relies on, per record type (other fields and types are ignored: minor
#: versions only add).
_RECORD_FIELDS: dict[str, dict[str, tuple[type, ...]]] = {
    "tree": {"nodes": (list,)},
    "streams": {"streams": (dict,)},
    "status": {"i": (int,), "t": _NUMBER, "changed": (dict,)},
    "failure": {"i": (int,), "t": _NUMBER, "node": (int,)},
    "bb": {"i": (int,), "t": _NUMBER, "key": (str,)},
    "step": {"i": (int,), "t": _NUMBER},
    "end": {"status": (str,), "ticks": (int,), "reason": (str,)},  # duration_s: see below
}
_NODE_FIELDS: dict[str, tuple[type, ...]] = {
    "id": (int,),
    "parent": (int,),
    "name": (str,),
    "type": (str,),
}


def _check_record(rec: dict[str, Any], where: str) -> None:
    """A record of a known type has the fields the reader uses, of the right types."""
    kind = rec.get("type")
    for name, types in _RECORD_FIELDS.get(str(kind), {}).items():
        v = rec.get(name)
        if isinstance(v, bool) or not isinstance(v, types):
            want = " or ".join(t.__name__ for t in types)
            raise ArtefactError(
                f"{where}: a {kind!r} record needs '{name}' ({want}), got {v!r:.80}"
            )
    if kind == "end" and rec.get("duration_s") is not None:  # absent for an aborted run
        d = rec["duration_s"]
        if isinstance(d, bool) or not isinstance(d, _NUMBER):
            raise ArtefactError(f"{where}: an 'end' record's duration_s must be a number")
    if kind == "status":
        for node, status in rec["changed"].items():
            if not str(node).isdigit() or status not in _STATUSES:
                raise ArtefactError(
                    f"{where}: a 'status' record maps node ids to statuses, got "
                    f"{node!r:.40}: {status!r:.40}"
                )
    if kind == "tree":
        _check_nodes(rec["nodes"], where)


def _check_nodes(nodes: Any, where: str) -> None:
    if not isinstance(nodes, list):
        raise ArtefactError(f"{where}: the tree must be a list of nodes")
    for k, node in enumerate(nodes):
        if not isinstance(node, dict):
            raise ArtefactError(f"{where}: tree node {k} is not an object")
        for name, types in _NODE_FIELDS.items():
            v = node.get(name)
            if isinstance(v, bool) or not isinstance(v, types):
                raise ArtefactError(f"{where}: tree node {k} needs '{name}', got {v!r:.80}")
        if node["id"] != k or not -1 <= node["parent"] < k:
            raise ArtefactError(
                f"{where}: tree node {k} has id {node['id']} and parent {node['parent']} "
                "(nodes are in pre-order, each parent before its children)"
            )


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
        size = events.stat().st_size
        if size > MAX_EVENTS_BYTES:
            raise ArtefactError(f"{events} is {size} bytes, more than {MAX_EVENTS_BYTES}")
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
            except RecursionError:
                raise ArtefactError(f"{events}:{n + 1}: a record nested too deeply") from None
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
        for n, rec in enumerate(records, start=2):
            _check_record(rec, f"{events}:{n}")
        nodes = header.get("tree") or []
        _check_nodes(nodes, f"{events}:1")
        if not isinstance(header.get("streams") or {}, dict) or not isinstance(
            header.get("run") or {}, dict
        ):
            raise ArtefactError(f"{events}:1: the header's 'streams' and 'run' must be objects")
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


def _read_chunks(folder: Path, descr: dict[str, Any]) -> dict[str, Stream]:
    parts: dict[str, tuple[list[np.ndarray], list[np.ndarray]]] = {}
    for f in sorted(folder.glob(CHUNK_GLOB)):
        size = f.stat().st_size
        if size > MAX_CHUNK_BYTES:
            raise ArtefactError(f"{f}: a stream chunk of {size} bytes, more than {MAX_CHUNK_BYTES}")
        try:
            with np.load(io.BytesIO(f.read_bytes()), allow_pickle=False) as z:
                names = {k[:-2] for k in z.files if k.endswith(".t")}
                for n in names:
                    t = np.asarray(z[f"{n}.t"], float)
                    v = np.asarray(z[f"{n}.v"], float)
                    if t.ndim != 1 or v.ndim not in (1, 2) or len(v) != len(t):
                        raise ArtefactError(
                            f"{f}: stream {n} has times of shape {t.shape} and values of shape "
                            f"{v.shape} (expected (n,) and (n, k))"
                        )
                    v = v.reshape(len(v), -1)
                    ts, vs = parts.setdefault(n, ([], []))
                    if vs and vs[0].shape[1] != v.shape[1]:
                        raise ArtefactError(
                            f"{f}: stream {n} has {v.shape[1]} columns here, "
                            f"{vs[0].shape[1]} in the earlier chunks"
                        )
                    ts.append(t)
                    vs.append(v)
        except ArtefactError:
            raise
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, zlib.error) as e:
            raise ArtefactError(f"{f}: unreadable stream chunk ({type(e).__name__}: {e})") from None
    out = {}
    for n, (ts, vs) in parts.items():
        d = descr.get(n)
        if not isinstance(d, dict):
            d = {}
        out[n] = Stream(
            np.concatenate(ts),
            np.concatenate(vs),
            str(d.get("unit", "")),
            tuple(str(c) for c in d.get("columns", ()) or ()),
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
