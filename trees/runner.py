"""Ticks a tree against a robot: one tick per control period, all timing on the robot clock.

The runner is deterministic for a deterministic robot: the same seed gives the same statuses at
the same ticks. A run that exceeds its time budget is pre-empted (every running leaf's
``terminate(INVALID)`` stops the motion it started) and the robot is stopped.

Observers (episode logs, video, progress displays, ground-truth probes) are py_trees post-tick
handlers: :func:`run_tree` registers each ``hook(tree, robot)`` of ``post_tick`` with
``BehaviourTree.add_post_tick_handler``, in order; they run after every tick, before the robot
steps.

A hook may ask for the run to end by raising :class:`StopRequested` (the web view's STOP
button does): the tick it observed completes, the other hooks still see that tick, and the tree
is then pre-empted exactly as on a time-out.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import py_trees
from py_trees.common import Status

from tendtree.behaviours import keys
from tendtree.behaviours.base import DEFAULT_NAMESPACE
from tendtree.behaviours.namespace import snapshot
from tendtree.skills.robot import Robot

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
    """Outcome of one run: final status, ticks, robot-clock duration [s] and the failure reason."""

    status: Status
    ticks: int
    duration_s: float
    reason: str = ""
    blackboard: dict[str, Any] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.status is Status.SUCCESS


def _tick(tree: py_trees.trees.BehaviourTree) -> None:
    """``BehaviourTree.tick`` walking the tree once.

    py_trees' ``tick`` walks the whole tree a second time after the tick, for visitors that want
    every node; with no visitor that walk does nothing but costs a generator step per node and
    tick. Handlers and the tick count behave as in ``tick``.
    """
    if tree.visitors or tree.pre_tick_handlers:
        tree.tick()
        return
    for _ in tree.root.tick():
        pass
    for handler in tree.post_tick_handlers:
        handler(tree)
    tree.count += 1


def run_tree(
    root: py_trees.behaviour.Behaviour,
    robot: Robot,
    *,
    timeout_s: float,
    namespace: str = DEFAULT_NAMESPACE,
    setup_kwargs: dict[str, Any] | None = None,
    post_tick: Sequence[TickHook] = (),
    ticks_per_period: int = 1,
) -> RunResult:
    """Set up and tick ``root`` until it succeeds, fails, or ``timeout_s`` of robot time passes.

    Args:
        root: the tree's root behaviour.
        robot: the robot every leaf receives in ``setup(robot=...)``.
        timeout_s: time budget on the robot clock [s].
        namespace: the episode's blackboard namespace (to read the result and failure reason).
        setup_kwargs: further resources for ``setup`` (e.g. ``operator=``).
        post_tick: observers ``hook(tree, robot)``, called after every tick in this order.
        ticks_per_period: ``sync()`` calls per tick (1: tick at the control rate).
    """
    tree = py_trees.trees.BehaviourTree(root)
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
            _tick(tree)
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
    bb = snapshot(namespace)
    reason = str(bb.get(keys.FAILURE_REASON, "") or "")
    if timed_out:
        status = Status.FAILURE
        if stops:
            reason = f"stopped: {stops[0]}"
        else:
            reason = (
                reason or f"timeout: the tree did not finish within {timeout_s:.1f} s (robot clock)"
            )
    return RunResult(status, ticks, robot.time - t0, reason, bb)
