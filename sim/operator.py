"""SimOperator: the simulated person of the cell, answering the trees' requests.

- ``define_grasp``: the user's grasp-pose definition, the part's pick pose plus the configured
  human error (:meth:`SimCell.grasp_pose_taught`).
- ``demonstrate``: the demonstrator takes the part and carries it into the holder (of the
  station given, default the first); done when the hand has come to rest and the pause is over.
- ``release``: the hand lets go of the part.

What the robot tells the person while they demonstrate (:meth:`SimOperator.notify`) reaches
them ``demonstrator.reaction_s`` later, and they react as a person does (parameters in the
cell's ``[demonstrator]`` section, :class:`tendtree.sim.config.DemonstratorConfig`):

- ``slow down``: they scale their pace by ``slow_down_factor`` (never below ``min_pace``) and
  keep the slower pace for the rest of the demonstration;
- ``I lost the part``: with ``stops_when_lost`` they stop where they are (the demonstration's
  clock stands still; the pace eases to zero, :data:`tendtree.sim.demonstrator.
  PACE_TIME_CONSTANT_S`);
- ``resumed``: they carry on at their (possibly slowed) pace;
- ``yielding to a push``: noted, nothing changes.
"""

from __future__ import annotations

import numpy as np

from tendtree.sim.cell import SimCell
from tendtree.skills import operator as op


class SimOperator:
    """Implements :class:`tendtree.skills.operator.Operator` on a simulated cell."""

    def __init__(self, cell: SimCell, station: str | None = None) -> None:
        self.cell = cell
        #: The station whose bore the person carries the part into (None: the first).
        self.station = station
        cell.station(station)  # an unknown name is refused here
        self._done: set[str] = set()
        self._grasp: np.ndarray | None = None
        self.requests: list[tuple[float, str]] = []
        #: (time heard, message) of every notification.
        self.notes: list[tuple[float, str]] = []
        self._due: list[tuple[float, str]] = []  # (time the person reacts, message)
        self.pace = 1.0  # the person's own pace (lowered by "slow down")
        self.stopped = False

    def request(self, task: str) -> None:
        self.requests.append((self.cell.time, task))
        if task == op.DEFINE_GRASP:
            self._grasp = self.cell.grasp_pose_taught()
            self._done.add(task)
        elif task == op.DEMONSTRATE:
            self.cell.start_demonstration(self.cell.seated_part_pose(self.station))
        elif task == op.RELEASE:
            self.cell.end_demonstration()
            self._done.add(task)
        else:
            raise ValueError(f"SimOperator: unknown request {task!r}")

    def done(self, task: str) -> bool:
        if task == op.DEMONSTRATE:
            d = self.cell.demonstrator
            return d is not None and d.finished(self.cell.time)
        return task in self._done

    def grasp_pose(self) -> np.ndarray | None:
        return None if self._grasp is None else self._grasp.copy()

    def notify(self, message: str) -> None:
        """Hear ``message``; the reaction comes ``reaction_s`` later (in :meth:`step`)."""
        if message not in op.FEEDBACK:
            raise ValueError(f"SimOperator: unknown feedback {message!r}")
        t = self.cell.time
        self.notes.append((t, message))
        self._due.append((t + self.cell.cfg.demonstrator.reaction_s, message))

    def step(self) -> None:
        """React to the feedback whose reaction time has come (the demonstrator moves on the
        cell's own clock)."""
        t = self.cell.time
        c = self.cell.cfg.demonstrator
        while self._due and self._due[0][0] <= t:
            _, message = self._due.pop(0)
            if message == op.SLOW_DOWN:
                self.pace = max(c.min_pace, self.pace * c.slow_down_factor)
            elif message == op.LOST_PART and c.stops_when_lost:
                self.stopped = True
            elif message == op.RESUMED:
                self.stopped = False
            demo = self.cell.demonstrator
            if demo is not None:
                demo.pace_target = 0.0 if self.stopped else self.pace
