"""Ask the operator for something and (optionally) wait until it is done, on the robot clock."""

from __future__ import annotations

import numpy as np
from py_trees.common import Status

from tendtree.behaviours import keys
from tendtree.behaviours.base import DEFAULT_NAMESPACE, RobotLeaf
from tendtree.skills import operator as op


class OperatorRequest(RobotLeaf):
    """Request ``task`` from the operator once; succeed at once (``wait=False``) or when the
    operator reports it done; fail after ``timeout_s`` of robot time."""

    moves = False

    def __init__(
        self,
        task: str,
        *,
        wait: bool = False,
        timeout_s: float = 300.0,
        name: str | None = None,
        namespace: str = DEFAULT_NAMESPACE,
    ) -> None:
        super().__init__(name or f"Operator: {task}", namespace)
        self.task, self.wait, self.timeout_s = task, wait, timeout_s

    def start(self) -> None:
        self.operator.request(self.task)

    def step(self) -> Status:
        if not self.wait or self.operator.done(self.task):
            return Status.SUCCESS
        if self.elapsed > self.timeout_s:
            return self.fail(
                f"operator did not complete '{self.task}' within {self.timeout_s:.0f} s"
            )
        return Status.RUNNING


class DefineGrasp(RobotLeaf):
    """The user shows the robot the desired grasp pose (DGP); writes BASE_T_DGP."""

    moves = False

    def __init__(
        self,
        *,
        timeout_s: float = 300.0,
        name: str = "Define grasp pose (DGP)",
        namespace: str = DEFAULT_NAMESPACE,
    ) -> None:
        super().__init__(name, namespace)
        self.timeout_s = timeout_s
        self.writes(keys.BASE_T_DGP)

    def start(self) -> None:
        self.operator.request(op.DEFINE_GRASP)

    def step(self) -> Status:
        T = self.operator.grasp_pose()
        if T is not None:
            if not np.all(np.isfinite(T)):
                return self.fail("the grasp pose given by the operator is not finite")
            self.bb.set(keys.BASE_T_DGP, np.array(T, float))
            return Status.SUCCESS
        if self.elapsed > self.timeout_s:
            return self.fail(f"no grasp pose defined within {self.timeout_s:.0f} s")
        return Status.RUNNING
