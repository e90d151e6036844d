"""The execution engine: runs a list of trials, each a pure function of plain data, and yields
their rows as they finish.

A bench, a population or a training sweep is a *job*: one ``context`` shared by all its trials
(the taught skills as data, for instance), a list of ``specs`` (one per trial, each with a unique
``key``) and a :class:`TrialFunction` that turns (context, spec) into a row. Context, specs and
rows are JSON-native plain data (checked here), so a trial means the same on any machine: the
skills and cells travel as their validated data and are validated again where the trial runs,
never as pickles of user files, and every engine gives the same row for the same spec.

Engines (:func:`make_engine`):

- ``local`` with one worker runs the trials in this process, one after the other;
- ``local`` with K workers runs them in K "spawn" processes (each builds its own simulator), one
  trial per process at a time, so that a process that dies is known to have died on its trial;
- ``ray`` runs them as Ray tasks on a cluster (:mod:`tendtree.experiments.ray_engine`).

:func:`run_trials` is the loop on top of any engine: it keeps every worker busy, retries a trial
whose worker died or whose function raised (at most ``attempts`` runs in all), and turns a trial
that keeps failing into an *error row* (``{"key": ..., "error": "..."}``), never dropping it.
Rows already finished (a resumed run, :mod:`tendtree.experiments.trial_store`) are given in
``done`` and not run again.
"""

from __future__ import annotations

import hashlib
import json
import math
import multiprocessing as mp
import multiprocessing.connection as mpc
import os
import signal
import traceback
from collections import deque
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

from tendtree.skills.errors import ConfigError

if TYPE_CHECKING:
    from tendtree.experiments.trial_store import TrialStore

#: A trial's spec, the job's context and a trial's row: JSON-native dicts.
Spec = Mapping[str, Any]
Row = dict[str, Any]

#: Engine names of ``--engine``.
ENGINES = ("local", "ray")
#: Runs of one trial before it becomes an error row (the first and two retries).
DEFAULT_ATTEMPTS = 3


class TrialFunction(Protocol):
    """What a job runs: ``prepare`` once per process and context, then one call per trial.

    It must be picklable by reference (a module-level class or function, or a
    ``functools.partial`` of one): it goes to the worker processes.
    """

    def prepare(self, context: Mapping[str, Any]) -> Any:
        """What the trials need, built from the context (e.g. the skills, validated)."""
        ...

    def __call__(self, prepared: Any, spec: Spec) -> Row:
        """The row of one trial: a pure function of (context, spec)."""
        ...


def check_plain(value: Any, where: str) -> None:
    """Raise ConfigError unless ``value`` is JSON-native (dicts with string keys, lists, str,
    finite float, int, bool, None): what a trial may receive or return."""
    if value is None or isinstance(value, (bool, int, str)):
        return
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ConfigError(f"{where} = {value!r}: trial data holds finite numbers only")
        return
    if isinstance(value, list):
        for i, v in enumerate(value):
            check_plain(v, f"{where}[{i}]")
        return
    if isinstance(value, dict):
        for k, v in value.items():
            if not isinstance(k, str):
                raise ConfigError(f"{where}: key {k!r} is not a string")
            check_plain(v, f"{where}.{k}")
        return
    raise ConfigError(
        f"{where} is a {type(value).__name__}: trial data must be plain JSON data "
        "(dict, list, str, number, bool, None)"
    )


def digest(data: Any) -> str:
    """A stable hash of plain data (sorted keys): names a context or a list of specs."""
    text = json.dumps(data, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


# --- running one trial, in whatever process ----------------------------------------------------
#: Per process: (context digest, prepared context) of the last job (one job at a time).
_PREPARED: dict[tuple[str, str], Any] = {}


def run_one(fn: TrialFunction, context_id: str, context: Mapping[str, Any], spec: Spec) -> Row:
    """Run one trial here: prepare the context once per process, call ``fn``, check the row."""
    key = (type(fn).__qualname__, context_id)
    if key not in _PREPARED:
        _PREPARED.clear()
        _PREPARED[key] = fn.prepare(context)
    row = fn(_PREPARED[key], spec)
    check_plain(row, f"row of trial {spec.get('key')!r}")
    return row


def failure_text(exc: BaseException) -> str:
    """One line on why a trial failed: the exception and where it was raised."""
    tb = traceback.extract_tb(exc.__traceback__)
    where = f" ({tb[-1].filename.rsplit('/', 1)[-1]}:{tb[-1].lineno})" if tb else ""
    return f"{type(exc).__name__}: {exc}{where}"


# --- engines -----------------------------------------------------------------------------------
class Engine(Protocol):
    """Runs trials somewhere; :func:`run_trials` drives it."""

    #: Trials it can run at once.
    slots: int

    def start(self, fn: TrialFunction, context: Mapping[str, Any], context_id: str) -> None: ...

    def submit(self, index: int, spec: Spec) -> None: ...

    def wait(self) -> list[tuple[int, Row | None, str]]:
        """Block until at least one submitted trial ends; (index, row or None, failure)."""
        ...

    def close(self) -> None:
        """Stop every worker (also on an interrupt): nothing is left running."""
        ...


class InlineEngine:
    """The trials one after the other in this process (``--engine local --workers 1``)."""

    slots = 1

    def __init__(self) -> None:
        self._queue: deque[tuple[int, Spec]] = deque()

    def start(self, fn: TrialFunction, context: Mapping[str, Any], context_id: str) -> None:
        self._fn, self._context, self._id = fn, context, context_id

    def submit(self, index: int, spec: Spec) -> None:
        self._queue.append((index, spec))

    def wait(self) -> list[tuple[int, Row | None, str]]:
        index, spec = self._queue.popleft()
        try:
            return [(index, run_one(self._fn, self._id, self._context, spec), "")]
        except Exception as e:  # a trial's failure becomes its row, the run goes on
            return [(index, None, failure_text(e))]

    def close(self) -> None:
        self._queue.clear()


def _worker_main(
    conn: mpc.Connection, fn: TrialFunction, context: Mapping[str, Any], context_id: str
) -> None:
    # Ctrl-C reaches the whole process group: the parent stops the workers itself.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.environ.setdefault("MUJOCO_GL", "egl")
    while True:
        try:
            index, spec = conn.recv()
        except (EOFError, OSError):  # the parent is gone
            return
        try:
            conn.send((index, run_one(fn, context_id, context, spec), ""))
        except Exception as e:
            conn.send((index, None, failure_text(e)))


@dataclass
class _Worker:
    proc: Any  # multiprocessing.context.SpawnProcess
    conn: mpc.Connection
    busy: int | None = None  # index of the trial it runs


class ProcessEngine:
    """K "spawn" worker processes, one trial each at a time; a dead worker is replaced and its
    trial reported as failed (``--engine local --workers K``)."""

    def __init__(self, workers: int) -> None:
        if workers < 1:
            raise ConfigError(f"workers must be >= 1, got {workers}")
        self.slots = workers
        self._ctx = mp.get_context("spawn")
        self._workers: list[_Worker] = []
        self._queue: deque[tuple[int, Spec]] = deque()

    def start(self, fn: TrialFunction, context: Mapping[str, Any], context_id: str) -> None:
        self._args = (fn, context, context_id)
        os.environ.setdefault("MUJOCO_GL", "egl")
        for _ in range(self.slots):
            self._workers.append(self._spawn())

    def _spawn(self) -> _Worker:
        parent, child = self._ctx.Pipe()
        proc = self._ctx.Process(target=_worker_main, args=(child, *self._args), daemon=True)
        proc.start()
        child.close()
        return _Worker(proc, parent)

    def worker_pids(self) -> list[int]:
        """Process ids of the live workers (tests kill one)."""
        return [w.proc.pid for w in self._workers if w.proc.is_alive()]

    def submit(self, index: int, spec: Spec) -> None:
        self._queue.append((index, spec))
        self._dispatch()

    def _dispatch(self) -> None:
        for k, w in enumerate(self._workers):
            if w.busy is None and self._queue:
                index, spec = self._queue.popleft()
                try:
                    w.conn.send((index, spec))
                except OSError:  # it died while idle: a new one takes the trial
                    w.conn.close()
                    w = self._workers[k] = self._spawn()
                    w.conn.send((index, spec))
                w.busy = index

    def wait(self) -> list[tuple[int, Row | None, str]]:
        busy = [w for w in self._workers if w.busy is not None]
        assert busy, "wait() with no trial running"
        ready = mpc.wait([w.conn for w in busy] + [w.proc.sentinel for w in busy])
        out: list[tuple[int, Row | None, str]] = []
        for k, w in enumerate(self._workers):
            index = w.busy
            if index is None or (w.conn not in ready and w.proc.sentinel not in ready):
                continue
            try:
                if w.conn.poll():
                    out.append(w.conn.recv())
                    w.busy = None
                    continue
            except (EOFError, OSError):
                pass
            w.proc.join(timeout=5.0)
            out.append((index, None, f"worker process died (exit code {w.proc.exitcode})"))
            w.conn.close()
            self._workers[k] = self._spawn()
        self._dispatch()
        return out

    def close(self) -> None:
        self._queue.clear()
        for w in self._workers:
            w.conn.close()
            if w.proc.is_alive():
                w.proc.terminate()
        for w in self._workers:
            w.proc.join(timeout=10.0)
            if w.proc.is_alive():  # pragma: no cover - a worker stuck in C code
                w.proc.kill()
                w.proc.join()
        self._workers.clear()


def make_engine(name: str = "local", *, workers: int = 1, address: str | None = None) -> Engine:
    """The engine of ``--engine NAME`` (``address``: the Ray cluster, ray only).

    Raises:
        ConfigError: an unknown engine, bad worker count, an address without ray.
        TendtreeError: ray is not installed (with how to install it).
    """
    if name not in ENGINES:
        raise ConfigError(f"unknown engine {name!r}; choose from {', '.join(ENGINES)}")
    if name == "ray":
        from tendtree.experiments.ray_engine import RayEngine

        return RayEngine(address)
    if address is not None:
        raise ConfigError("--address names a Ray cluster; it needs --engine ray")
    if workers < 1:
        raise ConfigError(f"workers must be >= 1, got {workers}")
    return InlineEngine() if workers == 1 else ProcessEngine(workers)


# --- the loop ----------------------------------------------------------------------------------
def check_specs(specs: Sequence[Spec]) -> None:
    """Raise ConfigError unless every spec is plain data with a unique non-empty ``key``."""
    seen: set[str] = set()
    for i, spec in enumerate(specs):
        if not isinstance(spec, dict):
            raise ConfigError(f"trial spec {i} is a {type(spec).__name__}, not a dict")
        key = spec.get("key")
        if not isinstance(key, str) or not key:
            raise ConfigError(f"trial spec {i} has no 'key' (a non-empty string)")
        if key in seen:
            raise ConfigError(f"two trial specs have the key {key!r}")
        seen.add(key)
        check_plain(spec, f"spec {key!r}")


def error_row(spec: Spec, failure: str, attempts: int) -> Row:
    """The row of a trial that kept failing."""
    return {"key": spec["key"], "error": f"failed {attempts} time(s); last: {failure}"}


def run_trials(
    fn: TrialFunction,
    context: Mapping[str, Any],
    specs: Sequence[Spec],
    engine: Engine,
    *,
    done: Mapping[str, Row] | None = None,
    attempts: int = DEFAULT_ATTEMPTS,
) -> Iterator[tuple[int, Row]]:
    """Run the specs not in ``done`` on ``engine``; yield (index in ``specs``, row) as each
    trial finishes (in completion order). A failure (worker died, function raised) is retried
    until the trial has run ``attempts`` times, then yields :func:`error_row`. The engine is
    closed at the end, also when the caller stops early or is interrupted.

    Raises:
        ConfigError: specs or context that are not plain data, duplicate keys, attempts < 1.
    """
    if attempts < 1:
        raise ConfigError(f"attempts must be >= 1, got {attempts}")
    check_plain(dict(context), "context")
    check_specs(specs)
    done = done or {}
    todo = deque(i for i, s in enumerate(specs) if s["key"] not in done)
    if not todo:
        return
    tries = dict.fromkeys(todo, 0)
    running = 0
    try:
        engine.start(fn, context, digest(dict(context)))
        while todo or running:
            while todo and running < engine.slots:
                i = todo.popleft()
                engine.submit(i, specs[i])
                running += 1
            for i, row, failure in engine.wait():
                running -= 1
                tries[i] += 1
                if row is not None:
                    yield i, row
                elif tries[i] < attempts:
                    todo.appendleft(i)
                else:
                    yield i, error_row(specs[i], failure, tries[i])
    finally:
        engine.close()


def run_job(
    fn: TrialFunction,
    context: Mapping[str, Any],
    specs: Sequence[Spec],
    engine: Engine,
    *,
    store: TrialStore | None = None,
    on_result: Callable[[int, int], None] | None = None,
    on_row: Callable[[int, Row], None] | None = None,
) -> list[Row]:
    """:func:`run_trials` with the rows streamed to ``store`` (resumed from it: the rows
    found there are not run again); returns every row in spec order.

    Args:
        on_result: called as ``(done, total)`` once before the first trial (with the rows
            found finished) and after each trial (progress display).
        on_row: called as ``(index, row)`` with each row run now, as it arrives.
    """
    check_plain(dict(context), "context")
    check_specs(specs)
    done = store.open(digest(list(specs)), digest(dict(context))) if store is not None else {}
    rows = {i: done[s["key"]] for i, s in enumerate(specs) if s["key"] in done}
    if on_result:
        on_result(len(rows), len(specs))
    try:
        for i, row in run_trials(fn, context, specs, engine, done=done):
            rows[i] = row
            if store is not None:
                store.append(row)
            if on_row:
                on_row(i, row)
            if on_result:
                on_result(len(rows), len(specs))
    finally:
        if store is not None:
            store.close()
    ordered = [rows[i] for i in range(len(specs))]
    if store is not None:
        store.finish(ordered)
    return ordered
