"""Which failures of a run ended it and which the tree recovered from.

A Selector that tries a second insertion leaf after the first failed succeeds: the first leaf's
failure must not become the run's failure reason. :class:`FailureLog` is a py_trees visitor
that the runner adds to the tree; it sees every node ticked, in tick order, with its status:

- a node that FAILS while none of its children failed in the same tick is where a failure
  started (a leaf, or a guard that pre-empted its child): it is recorded as
  ``(node path, reason)``, the reason being the node's feedback message;
- a node that SUCCEEDS recovers every failure recorded so far below it.

At the end, the run's reason is the first failure not recovered ("" when the root succeeded:
every failure below it is recovered), and :attr:`FailureLog.recovered` lists the others.
"""

from __future__ import annotations

from dataclasses import dataclass

import py_trees
from py_trees.common import Status

from tendtree.behaviours.wiring import node_path


@dataclass
class _Failure:
    node: py_trees.behaviour.Behaviour
    path: str
    reason: str
    recovered: bool = False


def _below(node: py_trees.behaviour.Behaviour, ancestor: py_trees.behaviour.Behaviour) -> bool:
    n: py_trees.behaviour.Behaviour | None = node
    while n is not None:
        if n is ancestor:
            return True
        n = n.parent
    return False


class FailureLog(py_trees.visitors.VisitorBase):
    """Records where failures started and which were recovered (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__(full=False)
        self.failures: list[_Failure] = []
        self._failed_this_tick: set[int] = set()

    def initialise(self) -> None:
        self._failed_this_tick = set()

    def run(self, behaviour: py_trees.behaviour.Behaviour) -> None:
        if behaviour.status is Status.FAILURE:
            self._failed_this_tick.add(id(behaviour))
            if not any(id(c) in self._failed_this_tick for c in behaviour.children):
                reason = str(behaviour.feedback_message or "") or "failed"
                self.failures.append(_Failure(behaviour, node_path(behaviour), reason))
        elif behaviour.status is Status.SUCCESS:
            for f in self.failures:
                if not f.recovered and _below(f.node, behaviour):
                    f.recovered = True

    @property
    def reason(self) -> str:
        """``"<node name>: <reason>"`` of the first failure not recovered ("" if none)."""
        for f in self.failures:
            if not f.recovered:
                return f"{f.node.name}: {f.reason}"
        return ""

    @property
    def recovered(self) -> list[tuple[str, str]]:
        """(node path, reason) of every failure the tree recovered from, in order."""
        return [(f.path, f.reason) for f in self.failures if f.recovered]

    @property
    def unrecovered(self) -> list[tuple[str, str]]:
        """(node path, reason) of every failure not recovered, in order."""
        return [(f.path, f.reason) for f in self.failures if not f.recovered]
