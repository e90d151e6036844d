"""ConsoleOperator: a person at a real robot answering the trees' requests on the terminal.

Requests print an instruction; the person confirms with Enter. Nothing blocks: ``done`` polls
standard input with ``select`` (zero timeout), so the tree keeps ticking (and the robot keeps its
500 Hz loop) while the person works. The grasp pose is the robot's TCP pose at the moment the
person confirms (they guide the robot there in freedrive or with the pendant).
"""

from __future__ import annotations

import select
import sys
from typing import TextIO

import numpy as np

from tendtree.skills import operator as op
from tendtree.skills.robot import Robot

PROMPTS = {
    op.DEFINE_GRASP: "Guide the robot so that the cup sits centred on the part (freedrive), "
    "then press Enter.",
    op.DEMONSTRATE: "Take the part and carry it slowly into its holder; the robot follows. "
    "Hold it still at the end and press Enter.",
    op.RELEASE: "Let go of the part, keep your hands clear, then press Enter.",
}


#: What the person reads for each feedback message.
FEEDBACK_TEXT = {
    op.SLOW_DOWN: "Slow down: the robot is falling behind the part.",
    op.LOST_PART: "I lost the part: hold it still where the camera can see the marker.",
    op.RESUMED: "Resumed: the robot sees the part again, carry on.",
    op.YIELDING: "Something pushes the tool: the robot gives way.",
}


class ConsoleOperator:
    """Implements :class:`tendtree.skills.operator.Operator` with terminal prompts."""

    def __init__(
        self, robot: Robot, stream_in: TextIO = sys.stdin, stream_out: TextIO = sys.stdout
    ) -> None:
        self.robot = robot
        self._in, self._out = stream_in, stream_out
        self._pending: str | None = None
        self._done: set[str] = set()
        self._grasp: np.ndarray | None = None

    def request(self, task: str) -> None:
        if task not in PROMPTS:
            raise ValueError(f"ConsoleOperator: unknown request {task!r}")
        self._pending = task
        self._done.discard(task)
        print(f"\n>>> {PROMPTS[task]}", file=self._out, flush=True)

    def _poll(self) -> None:
        if self._pending is None:
            return
        ready, _, _ = select.select([self._in], [], [], 0.0)
        if ready:
            self._in.readline()
            if self._pending == op.DEFINE_GRASP:
                self._grasp = self.robot.tcp_pose()
            self._done.add(self._pending)
            self._pending = None

    def done(self, task: str) -> bool:
        self._poll()
        return task in self._done

    def grasp_pose(self) -> np.ndarray | None:
        self._poll()
        return None if self._grasp is None else self._grasp.copy()

    def notify(self, message: str) -> None:
        """Print the feedback (an unknown message is printed as it is)."""
        print(f"--- {FEEDBACK_TEXT.get(message, message)}", file=self._out, flush=True)
