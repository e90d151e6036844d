"""The Operator protocol: the person (or simulated person) the trees ask for input.

On a real cell the operator is a person at the robot confirming steps (a console or pendant
prompt); in simulation :class:`tendtree.sim.operator.SimOperator` plays the demonstrator. Calls
never block: a leaf asks once with :meth:`Operator.request` and polls :meth:`Operator.done`.
While the person demonstrates, the following leaf tells them how it is going with
:meth:`Operator.notify` (one of the feedback constants below).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

#: Requests the trees make.
DEFINE_GRASP = "define_grasp"  # show the robot the grasp pose (DGP)
DEMONSTRATE = "demonstrate"  # carry the part to its final place
RELEASE = "release"  # let go of the part (end of the demonstration)

#: Feedback the following leaf gives the person while they demonstrate.
SLOW_DOWN = "slow down"  # the tracking error grows: the part moves faster than the robot follows
LOST_PART = "I lost the part"  # the marker is out of sight: the robot holds and waits
RESUMED = "resumed"  # the marker is back: the robot follows again
YIELDING = "yielding to a push"  # a contact pushes the tool: the robot gives way
FEEDBACK = (SLOW_DOWN, LOST_PART, RESUMED, YIELDING)


@runtime_checkable
class Operator(Protocol):
    def request(self, task: str) -> None:
        """Ask the operator for ``task`` (one of the module constants). Returns at once."""

    def done(self, task: str) -> bool:
        """Whether the operator has completed ``task``."""

    def grasp_pose(self) -> np.ndarray | None:
        """The grasp pose base_T_tcp the operator showed (after DEFINE_GRASP), else None."""

    def notify(self, message: str) -> None:
        """Tell the operator ``message`` (one of :data:`FEEDBACK`). Returns at once."""
