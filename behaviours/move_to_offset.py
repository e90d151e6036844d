"""MoveToOffset: carry the held part to a random start of a training search.

The start is ``offset`` away from the measured bore axis (``BASE_T_SEATED``) in the tool plane,
``height_m`` above the seated pose along the tool axis (the part clear of the holder), with
|offset| drawn uniformly in ``[lo, hi]`` and its direction uniformly, from a generator seeded
with ``(seed, episode)`` so a run repeats. The search then believes the bore is right below
(``TRAINING_DFP`` = the seated pose displaced by the offset), as the robot believes a taught DFP
that a mobile base's error displaced: the offset is the δP of that episode.

Blackboard: reads ``BASE_T_SEATED``; writes ``TRAINING_DFP`` and ``PRE_INSERT``.
"""

from __future__ import annotations

import numpy as np
from py_trees.common import Status

from tendtree.behaviours import keys
from tendtree.behaviours.base import DEFAULT_NAMESPACE, RobotLeaf
from tendtree.behaviours.motion import TcpLine
from tendtree.skills.errors import ConfigError
from tendtree.skills.transforms import make_T


class MoveToOffset(RobotLeaf):
    """Move to a random start ``offset_mm`` off the bore axis and ``height_m`` above it.

    Args:
        offset_mm: range of |δP| [mm] (low <= high).
        height_m: start height above the seated TCP pose along the tool axis [m].
        seed: seed of the draws (episode ``i`` draws from ``(seed, i)``).
        speed: peak TCP speed [m/s].
        tolerance_m: arrival tolerance [m].
        name: the leaf's name.
        namespace: the episode's blackboard namespace.
    """

    def __init__(
        self,
        offset_mm: tuple[float, float],
        height_m: float,
        *,
        seed: int = 0,
        speed: float = 0.05,
        tolerance_m: float = 1e-3,
        name: str = "Move to a random offset",
        namespace: str = DEFAULT_NAMESPACE,
    ) -> None:
        super().__init__(name, namespace)
        lo, hi = (float(x) for x in offset_mm)
        if not 0.0 <= lo <= hi <= 20.0:
            raise ConfigError(f"offset_mm must be 0 <= low <= high <= 20 mm, got {offset_mm!r}")
        if not 0.0 < height_m <= 0.2 or not speed > 0.0 or not tolerance_m > 0.0:
            raise ConfigError(
                f"height_m must be in (0, 0.2] m and speed, tolerance_m > 0; got {height_m!r}, "
                f"{speed!r}, {tolerance_m!r}"
            )
        self.offset_mm, self.height_m = (lo, hi), float(height_m)
        self.seed, self.speed, self.tolerance_m = int(seed), float(speed), float(tolerance_m)
        self.episode = 0
        self.offset_m = np.zeros(2)
        self.reads(keys.BASE_T_SEATED)
        self.writes(keys.TRAINING_DFP, keys.PRE_INSERT)
        self._line: TcpLine | None = None

    def start(self) -> None:
        try:
            seated = self.bb.get(keys.BASE_T_SEATED)
        except KeyError:
            seated = None
        if seated is None:
            raise ConfigError("no seated pose measured yet (extract the part first)")
        rng = np.random.default_rng([self.seed, self.episode])
        self.episode += 1
        r = rng.uniform(*self.offset_mm) * 1e-3
        a = rng.uniform(-np.pi, np.pi)
        self.offset_m = np.array([r * np.cos(a), r * np.sin(a)])
        dfp = np.asarray(seated, float) @ make_T(p=[*self.offset_m, 0.0])
        start = dfp @ make_T(p=[0.0, 0.0, -self.height_m])
        self.bb.set(keys.TRAINING_DFP, dfp)
        self.bb.set(keys.PRE_INSERT, start)
        self._line = TcpLine(self.robot.tcp_pose(), start, self.speed)

    def step(self) -> Status:
        assert self._line is not None
        t = self.elapsed
        self.robot.servo_tcp(self._line.pose(t))
        if not self.robot.suction_sealed():
            return self.fail("the seal was lost on the way to the start")
        if not self._line.finished(t):
            return Status.RUNNING
        err = float(np.linalg.norm(self.robot.tcp_pose()[:3, 3] - self._line.goal[:3, 3]))
        if err < self.tolerance_m:
            return Status.SUCCESS
        if t > self._line.duration + 1.0:
            return self.fail(f"did not arrive: {err * 1e3:.1f} mm from the start")
        return Status.RUNNING
