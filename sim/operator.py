"""SimOperator: the simulated person of the cell, answering the trees' requests.

- ``define_grasp``: the user's grasp-pose definition, the part's pick pose plus the configured
  human error (:meth:`SimCell.grasp_pose_taught`).
- ``demonstrate``: the demonstrator takes the part and carries it into the holder; done when the
  hand has come to rest and the pause is over.
- ``release``: the hand lets go of the part.
"""

from __future__ import annotations

import numpy as np

from tendtree.sim.cell import SimCell
from tendtree.skills import operator as op


class SimOperator:
    """Implements :class:`tendtree.skills.operator.Operator` on a simulated cell."""

    def __init__(self, cell: SimCell) -> None:
        self.cell = cell
        self._done: set[str] = set()
        self._grasp: np.ndarray | None = None
        self.requests: list[tuple[float, str]] = []

    def request(self, task: str) -> None:
        self.requests.append((self.cell.time, task))
        if task == op.DEFINE_GRASP:
            self._grasp = self.cell.grasp_pose_taught()
            self._done.add(task)
        elif task == op.DEMONSTRATE:
            self.cell.start_demonstration()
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

    def step(self) -> None:
        """Nothing to do between ticks: the demonstrator moves on the cell's own clock."""
