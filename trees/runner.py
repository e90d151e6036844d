"""Ticks a tree against a robot: one tick per control period, all timing on the robot clock.

The runner is deterministic for a deterministic robot: the same seed gives the same statuses at
the same ticks. A run that exceeds its time budget is pre-empted (every running leaf's
``terminate(INVALID)`` stops the motion it started) and the robot is stopped.

Observers (episode logs, video, progress displays, ground-truth probes) are py_trees post-tick
handlers: :func:`run_tree` registers each ``hook(tree, robot)`` of ``post_tick`` with
``BehaviourTree.add_post_tick_handler``, in order; they run after every tick, before the robot
steps.

**An episode owns its namespace.** The tree carries it (:func:`tendtree.behaviours.namespace
.tag_namespace`, set by the factories), so it is given once; the runner refuses a namespace that
another run of this process is using, unsets before the run every value under the namespace
except the tree's inputs (keys it reads and does not write: the caller set them), so a value
left by an earlier episode cannot leak into this one's result, and checks at set-up that every
key a leaf reads has a writer (:func:`tendtree.behaviours.wiring.check_inputs`). The result's
``reason`` is the failure that ended the run ("" on success); failures the tree recovered from
(a Selector that tried another leaf) are listed in ``recovered`` (:mod:`tendtree.trees.failures`).

A hook may ask for the run to end by raising :class:`StopRequested` (the web view's STOP
button does): the tick it observed completes, the other hooks still see that tick, and the tree
is then pre-empted exactly as on a time-out.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import py_trees
from py_trees.blackboard import Blackboard
from py_trees.common import Status

from tendtree.behaviours import keys
from tendtree.behaviours.base import DEFAULT_NAMESPACE
from tendtree.behaviours.namespace import namespace_keys, normalised, snapshot, tree_namespace
from tendtree.behaviours.wiring import check_inputs, input_keys
from tendtree.skills.errors import TendtreeError
from tendtree.skills.robot import Robot
from tendtree.trees import tick_walk
from tendtree.trees.failures import FailureLog

#: An observer called after every tick with the tree and the robot it drives.
TickHook = Callable[[py_trees.trees.BehaviourTree, Any], None]


class StopRequested(Exception):  # noqa: N818 - a request, not an error
    """Raised by a post-tick hook to end the run after this tick (pre-empted as on a time-out).

    Args:
        reason: why the run was stopped; the run's failure reason becomes ``stopped: <reason>``.
    """

    def __init__(self, reason: str = "stop requested") -> None:
        super().__init__(reason)
        self.reason = reason


@dataclass
class RunResult:
    """Outcome of one run.

    Attributes:
        status: SUCCESS or FAILURE (a timeout is a FAILURE).
        ticks: ticks run.
        duration_s: robot-clock duration [s].
        reason: ``"<node>: <why>"`` of the failure that ended the run; "" on success.
        blackboard: the namespace's values at the end, by their relative names.
        recovered: (node path, reason) of each failure the tree recovered from, in order.
        namespace: the blackboard namespace the episode ran under.
    """

    status: Status
    ticks: int
    duration_s: float
    reason: str = ""
    blackboard: dict[str, Any] = field(default_factory=dict)
    recovered: list[tuple[str, str]] = field(default_factory=list)
    namespace: str = DEFAULT_NAMESPACE

    @property
    def success(self) -> bool:
        return self.status is Status.SUCCESS


def _tick(tree: py_trees.trees.BehaviourTree, failures: FailureLog) -> None:
    """``BehaviourTree.tick`` walking the tree once, showing every node ticked to ``failures``.

    py_trees' ``tick`` walks the whole tree a second time after the tick, for visitors that want
    every node; the failure log needs only the nodes ticked, in tick order, so it sees them as
    the tick reaches them and that second walk is skipped. The tick itself is
    :func:`tendtree.trees.tick_walk.tick` (py_trees' semantics without its generators).
    Handlers and the tick count behave as in ``tick``.
    """
    for handler in tree.pre_tick_handlers:
        handler(tree)
    failures.initialise()
    tick_walk.tick(tree.root, failures.run)
    for handler in tree.post_tick_handlers:
        handler(tree)
    tree.count += 1


def run_tree(
    root: py_trees.behaviour.Behaviour,
    robot: Robot,
    *,
    timeout_s: float,
    namespace: str | None = None,
    setup_kwargs: dict[str, Any] | None = None,
    post_tick: Sequence[TickHook] = (),
    ticks_per_period: int = 1,
) -> RunResult:
    """Set up and tick ``root`` until it succeeds, fails, or ``timeout_s`` of robot time passes.

    Args:
        root: the tree's root behaviour.
        robot: the robot every leaf receives in ``setup(robot=...)``.
        timeout_s: time budget on the robot clock [s].
        namespace: the episode's blackboard namespace; default: the tree's own
            (:func:`~tendtree.behaviours.namespace.tree_namespace`), else ``/tendtree``. Given,
            it must be the tree's (for a tree whose behaviours declare none, it is used).
        setup_kwargs: further resources for ``setup`` (e.g. ``operator=``).
        post_tick: observers ``hook(tree, robot)``, called after every tick in this order.
        ticks_per_period: ``sync()`` calls per tick (1: tick at the control rate).
    """
    declared = tree_namespace(root)
    ns = declared or normalised(namespace or DEFAULT_NAMESPACE)
    if namespace is not None and normalised(namespace) != ns:
        raise TendtreeError(
            f"run_tree(namespace={namespace!r}) but the tree '{root.name}' runs under {ns}: "
            "leave namespace out (the tree carries it)"
        )
    with _owned(ns):
        return _run(root, robot, ns, timeout_s, setup_kwargs, post_tick, ticks_per_period)


_ACTIVE: set[str] = set()
_ACTIVE_LOCK = threading.Lock()


def _overlaps(a: str, b: str) -> bool:
    a, b = a.rstrip("/") + "/", b.rstrip("/") + "/"
    return a.startswith(b) or b.startswith(a)


@contextmanager
def _owned(ns: str) -> Iterator[None]:
    """Hold ``ns`` for one run; refuse it while another run of this process holds it (or a
    namespace inside it, or one it lies in)."""
    with _ACTIVE_LOCK:
        busy = sorted(a for a in _ACTIVE if _overlaps(a, ns))
        if busy:
            raise TendtreeError(
                f"the blackboard namespace {ns} is in use by another episode ({busy[0]}): give "
                "each episode its own namespace"
            )
        _ACTIVE.add(ns)
    try:
        yield
    finally:
        with _ACTIVE_LOCK:
            _ACTIVE.discard(ns)


def _run(
    root: py_trees.behaviour.Behaviour,
    robot: Robot,
    ns: str,
    timeout_s: float,
    setup_kwargs: dict[str, Any] | None,
    post_tick: Sequence[TickHook],
    ticks_per_period: int,
) -> RunResult:
    inputs = input_keys(root)
    for key in namespace_keys(ns):
        if key not in inputs:
            py_trees.blackboard.Blackboard.unset(key)
    check_inputs(root)
    tree = py_trees.trees.BehaviourTree(root)
    failures = FailureLog()
    stops: list[str] = []

    def call(t: py_trees.trees.BehaviourTree, hook: TickHook) -> None:
        try:
            hook(t, robot)
        except StopRequested as e:
            stops.append(e.reason)

    for hook in post_tick:
        tree.add_post_tick_handler(lambda t, hook=hook: call(t, hook))  # type: ignore[misc]
    tree.setup(robot=robot, **(setup_kwargs or {}))
    t0 = robot.time
    ticks = 0
    status = Status.RUNNING
    try:
        while True:
            _tick(tree, failures)
            ticks += 1
            status = root.status
            if status in (Status.SUCCESS, Status.FAILURE):
                break
            if stops or robot.time - t0 >= timeout_s:
                break
            for _ in range(ticks_per_period):
                robot.sync()
    finally:
        timed_out = status not in (Status.SUCCESS, Status.FAILURE)
        if timed_out:
            root.stop(Status.INVALID)  # pre-empt: every running leaf stops its motion
        robot.stop()
    key = ns.rstrip("/") + "/" + keys.FAILURE_REASON
    first = str(py_trees.blackboard.Blackboard.get(key) or "") if Blackboard.exists(key) else ""
    if timed_out:
        status = Status.FAILURE
        if stops:
            reason = f"stopped: {stops[0]}"
        else:
            reason = (failures.reason if failures.recovered else first) or (
                f"timeout: the tree did not finish within {timeout_s:.1f} s (robot clock)"
            )
    elif status is Status.SUCCESS:
        reason = ""
    elif not failures.recovered and first:
        reason = first  # no recovery: the episode's first failure, in the leaf's own words
    else:
        reason = failures.reason or first or f"{root.name}: failed"
    if reason != first:  # the run's verdict, not a failure the tree recovered from
        py_trees.blackboard.Blackboard.set(key, reason)
    return RunResult(status, ticks, robot.time - t0, reason, snapshot(ns), failures.recovered, ns)
