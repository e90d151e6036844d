"""Record time, joint positions and TCP poses at the control rate while a sibling moves the robot.

Runs beside IBVS-follow in a Parallel; it never finishes by itself. When the parallel ends (its
sibling succeeded or failed) it is stopped and writes the trajectory to the blackboard.
"""

from __future__ import annotations

import numpy as np
from py_trees.common import Status

from tendtree.behaviours import keys
from tendtree.behaviours.base import DEFAULT_NAMESPACE, RobotLeaf
from tendtree.skills.taught_skill import Trajectory


class RecordTrajectory(RobotLeaf):
    moves = False

    def __init__(
        self, *, name: str = "Record trajectory", namespace: str = DEFAULT_NAMESPACE
    ) -> None:
        super().__init__(name, namespace)
        self.writes(keys.TRAJECTORY)
        self._t: list[float] = []
        self._q: list[np.ndarray] = []
        self._T: list[np.ndarray] = []

    def start(self) -> None:
        self._t, self._q, self._T = [], [], []

    def step(self) -> Status:
        self._t.append(self.robot.time)
        self._q.append(self.robot.joint_positions())
        self._T.append(self.robot.tcp_pose())
        return Status.RUNNING

    def finish(self, new_status: Status) -> None:
        if len(self._t) >= 2:
            self.bb.set(
                keys.TRAJECTORY, Trajectory(np.array(self._t), np.array(self._q), np.array(self._T))
            )
