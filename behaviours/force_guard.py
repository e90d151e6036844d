"""A reactive force guard: pre-empt the guarded subtree when the wrist force is too high.

Blackboard: writes ``GUARD_TRIPPED`` ("" while armed, the reason once tripped) and, as the
first failure of the episode, ``FAILURE_REASON``.

Like py_trees' ``EternalGuard`` the check runs *before* every tick of the child: the tree ticks
once per control period and the wrench was measured at the end of the previous period, so the
child is stopped (``stop(INVALID)``, its ``terminate`` stops the motion it started) in the first
tick after the force exceeded the limit, i.e. within one control period. The guard then fails;
the tree decides what follows (the tending tree backs off, see :mod:`tendtree.trees.tending`)::

    guarded = ForceGuard(child=InsertSpiral(namespace=ns), limit_n=50.0, namespace=ns)
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import numpy as np
import py_trees
from py_trees.common import Access, Status

from tendtree.behaviours import keys
from tendtree.behaviours.base import DEFAULT_NAMESPACE
from tendtree.skills.errors import ConfigError, TendtreeError
from tendtree.skills.robot import Robot


class ForceGuard(py_trees.decorators.Decorator):
    """Fail, pre-empting ``child``, as soon as the wrist force magnitude exceeds ``limit_n`` (or
    is not finite: a NaN reading trips the guard).

    Args:
        child: the guarded behaviour or subtree.
        limit_n: force limit [N] on ``|F|`` of the TCP wrench (forces only, no torques).
        name: the guard's name.
        namespace: the episode's blackboard namespace.
    """

    def __init__(
        self,
        child: py_trees.behaviour.Behaviour,
        *,
        limit_n: float = 50.0,
        name: str = "Force guard",
        namespace: str = DEFAULT_NAMESPACE,
    ) -> None:
        super().__init__(name=name, child=child)
        if not limit_n > 0.0:
            raise ConfigError(f"ForceGuard.limit_n must be > 0 [N], got {limit_n!r}")
        self.limit_n = float(limit_n)
        self.namespace = namespace
        self.bb = self.attach_blackboard_client(name=name, namespace=namespace)
        self.bb.register_key(keys.GUARD_TRIPPED, access=Access.WRITE)
        self.bb.register_key(keys.FAILURE_REASON, access=Access.WRITE)
        self._robot: Robot | None = None
        self.tripped_at: float | None = None

    def setup(self, **kwargs: Any) -> None:
        robot = kwargs.get("robot")
        if robot is None:
            raise TendtreeError(f"{self.name}: setup needs robot=<Robot>")
        self._robot = robot

    def initialise(self) -> None:
        self.tripped_at = None
        self.bb.set(keys.GUARD_TRIPPED, "")

    def trip(self) -> bool:
        """Check the wrist force before the child's tick; over the limit, record why and stop
        (pre-empting the running child) and return True: the guard has failed this tick."""
        if self._robot is None:
            raise TendtreeError(f"{self.name}: not set up (call tree.setup(robot=...))")
        f = float(np.linalg.norm(self._robot.wrench()[:3]))
        if not f <= self.limit_n:  # a NaN reading trips too: an unknown force is not a safe one
            if math.isfinite(f):
                reason = f"|F| = {f:.1f} N exceeds the {self.limit_n:.0f} N limit"
            else:
                reason = f"|F| = {f} N: the wrist reading is not finite"
            self.tripped_at = self._robot.time
            self.bb.set(keys.GUARD_TRIPPED, reason)
            try:
                first = self.bb.get(keys.FAILURE_REASON)
            except KeyError:
                first = ""
            if not first:
                self.bb.set(keys.FAILURE_REASON, f"{self.name}: {reason}")
            self.feedback_message = reason
            self.stop(Status.FAILURE)  # pre-empts the running child (its terminate(INVALID))
            return True
        return False

    def tick(self) -> Iterator[py_trees.behaviour.Behaviour]:
        if self.trip():
            yield self
            return
        yield from super().tick()

    def update(self) -> Status:
        return self.decorated.status
