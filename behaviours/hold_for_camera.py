"""HoldForCamera: hold still so that the next camera frame shows the robot at rest.

A camera whose frames arrive late (the MJPEG stream of the simulated controller delivers them
tens of ms behind) would otherwise give a reference photo taken during the move before it, and
IBVS would chase a wrong reference. :func:`tendtree.trees.teaching.hold_before_captures` puts one
before every reference capture.
"""

from __future__ import annotations

from py_trees.common import Status

from tendtree.behaviours.base import DEFAULT_NAMESPACE, RobotLeaf
from tendtree.skills.errors import ConfigError


class HoldForCamera(RobotLeaf):
    """Hold still for ``duration_s`` of robot time.

    Args:
        duration_s: how long to wait [s]; longer than the camera's latency plus one frame.
        name: the leaf's name.
        namespace: the episode's blackboard namespace.
    """

    moves = False

    def __init__(
        self,
        duration_s: float,
        *,
        name: str = "Hold for a fresh frame",
        namespace: str = DEFAULT_NAMESPACE,
    ) -> None:
        super().__init__(name, namespace)
        if not duration_s >= 0.0:
            raise ConfigError(f"duration_s must be >= 0 [s], got {duration_s!r}")
        self.duration_s = float(duration_s)

    def step(self) -> Status:
        return Status.SUCCESS if self.elapsed + 1e-9 >= self.duration_s else Status.RUNNING
