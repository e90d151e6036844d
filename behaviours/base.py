"""The base of every tendtree leaf: robot injection, fault checks, failure reasons, clean stops.

Lifecycle (py_trees): ``__init__`` is configuration only (a tree renders offline); ``setup``
receives the robot (and the operator) as keyword arguments; ``initialise`` starts a goal;
``update`` does one control step and never blocks; ``terminate`` stops what the leaf started,
also when pre-empted (``INVALID``).
"""

from __future__ import annotations

from typing import Any

import py_trees
from py_trees.common import Access, Status

from tendtree.behaviours import keys
from tendtree.skills.errors import TendtreeError
from tendtree.skills.operator import Operator
from tendtree.skills.robot import Fault, Robot

DEFAULT_NAMESPACE = "/tendtree"


class RobotLeaf(py_trees.behaviour.Behaviour):
    """A leaf that drives a Robot. Subclasses implement :meth:`start` and :meth:`step`.

    Args:
        name: the leaf's name in the tree.
        namespace: the episode's blackboard namespace (each episode its own).
        moves: whether the leaf commands motion (it is then stopped on failure or pre-emption).
    """

    moves: bool = True

    def __init__(self, name: str, namespace: str = DEFAULT_NAMESPACE) -> None:
        super().__init__(name=name)
        self.namespace = namespace
        self.bb = self.attach_blackboard_client(name=name, namespace=namespace)
        self.bb.register_key(keys.FAILURE_REASON, access=Access.WRITE)
        self._robot: Robot | None = None
        self._operator: Operator | None = None
        self.t_start = 0.0

    def reads(self, *names: str) -> None:
        for n in names:
            self.bb.register_key(n, access=Access.READ)

    def writes(self, *names: str) -> None:
        for n in names:
            self.bb.register_key(n, access=Access.WRITE)

    # --- py_trees hooks ---------------------------------------------------------------------
    def setup(self, **kwargs: Any) -> None:
        robot = kwargs.get("robot")
        if robot is None:
            raise TendtreeError(f"{self.name}: setup needs robot=<Robot>")
        self._robot = robot
        self._operator = kwargs.get("operator")

    @property
    def robot(self) -> Robot:
        if self._robot is None:
            raise TendtreeError(f"{self.name}: not set up (call tree.setup(robot=...))")
        return self._robot

    @property
    def operator(self) -> Operator:
        if self._operator is None:
            raise TendtreeError(f"{self.name}: this leaf needs an operator (setup(operator=...))")
        return self._operator

    def initialise(self) -> None:
        self.t_start = self.robot.time
        self.feedback_message = ""
        try:
            self.start()
        except TendtreeError as e:
            self._start_error = str(e)
        else:
            self._start_error = ""

    def update(self) -> Status:
        if self._start_error:
            return self.fail(self._start_error)
        fault = self.robot.fault()
        if fault is not Fault.NONE:
            return self.fail(f"robot fault {fault.value}: {self.robot.fault_reason()}")
        try:
            return self.step()
        except TendtreeError as e:
            return self.fail(str(e))

    def terminate(self, new_status: Status) -> None:
        if (
            self.moves
            and new_status in (Status.FAILURE, Status.INVALID)
            and self._robot is not None
        ):
            self._robot.stop()
        self.finish(new_status)

    # --- for subclasses ---------------------------------------------------------------------
    def start(self) -> None:
        """Begin the goal (called from ``initialise``); raise TendtreeError to fail at once."""

    def step(self) -> Status:
        """One control step; return RUNNING, SUCCESS or FAILURE (use :meth:`fail`)."""
        raise NotImplementedError

    def finish(self, new_status: Status) -> None:
        """Clean up after success, failure or pre-emption (motion is already stopped)."""

    @property
    def elapsed(self) -> float:
        """Robot-clock time since this leaf started [s]."""
        return self.robot.time - self.t_start

    def fail(self, reason: str) -> Status:
        """Record why this leaf failed (the first failure of an episode wins) and fail."""
        self.feedback_message = reason
        try:
            existing = self.bb.get(keys.FAILURE_REASON)
        except KeyError:
            existing = ""
        if not existing:
            self.bb.set(keys.FAILURE_REASON, f"{self.name}: {reason}")
        return Status.FAILURE
