"""Let go of the part: pump off, then wait until the cup's seal has dropped.

Blackboard: none. The pose at the start is held (streamed) while the vacuum decays, so nothing
moves the part while it is being let go. Fails if the seal is still reported after
``timeout_s`` of robot time (a stuck valve), with the pump left off.
"""

from __future__ import annotations

from py_trees.common import Status

from tendtree.behaviours.base import DEFAULT_NAMESPACE, RobotLeaf
from tendtree.skills.errors import ConfigError


class Release(RobotLeaf):
    """Switch the suction off and wait for the seal to drop.

    Args:
        timeout_s: time allowed for the seal to drop [s] (robot clock).
        dwell_s: extra time held still after the seal dropped [s] (the cup relaxes).
        name: the leaf's name.
        namespace: the episode's blackboard namespace.
    """

    def __init__(
        self,
        *,
        timeout_s: float = 0.5,
        dwell_s: float = 0.05,
        name: str = "Release",
        namespace: str = DEFAULT_NAMESPACE,
    ) -> None:
        super().__init__(name, namespace)
        if not timeout_s > 0.0 or dwell_s < 0.0:
            raise ConfigError(
                f"Release needs timeout_s > 0 and dwell_s >= 0 [s], got {timeout_s!r}, {dwell_s!r}"
            )
        self.timeout_s, self.dwell_s = float(timeout_s), float(dwell_s)
        self._dropped_at: float | None = None

    def start(self) -> None:
        self._q_hold = self.robot.joint_positions()
        self._dropped_at = None
        self.robot.set_suction(False)

    def step(self) -> Status:
        r = self.robot
        r.servo_joints(self._q_hold)
        if r.suction_sealed():
            if self.elapsed > self.timeout_s:
                return self.fail(
                    f"the seal did not drop within {self.timeout_s:.2f} s of "
                    "switching the suction off"
                )
            return Status.RUNNING
        if self._dropped_at is None:
            self._dropped_at = r.time
        return Status.SUCCESS if r.time - self._dropped_at >= self.dwell_s else Status.RUNNING
