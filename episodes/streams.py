"""The sensor streams an episode log samples on the robot clock (the format's chunk files)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from tendtree.skills.transforms import R_to_rotvec


@dataclass(frozen=True)
class StreamSpec:
    """A sensor stream sampled on the robot clock.

    Attributes:
        name: the stream's name in the chunk files.
        rate_hz: sampling rate [Hz] (0: sampled by events, not by the clock).
        unit: unit of the columns.
        columns: column names.
        read: ``read(robot) -> array (k,)``; None for event streams.
    """

    name: str
    rate_hz: float
    unit: str
    columns: tuple[str, ...]
    read: Callable[[Any], np.ndarray] | None = None

    def describe(self) -> dict[str, Any]:
        return {"rate_hz": self.rate_hz, "unit": self.unit, "columns": list(self.columns)}


def _tcp6(robot: Any) -> np.ndarray:
    T = robot.tcp_pose()
    return np.concatenate([T[:3, 3], R_to_rotvec(T[:3, :3])])


def default_streams(robot: Any | None = None, rate_hz: float = 50.0) -> list[StreamSpec]:
    """Wrench, TCP pose and joints at ``rate_hz`` for any robot; for the simulated cell also the
    ground-truth holder wrench and robot contact force (``robot.cell``)."""
    streams = [
        StreamSpec(
            "wrench", rate_hz, "N, N·m", ("fx", "fy", "fz", "tx", "ty", "tz"), lambda r: r.wrench()
        ),
        StreamSpec("tcp", rate_hz, "m, rad", ("x", "y", "z", "rx", "ry", "rz"), _tcp6),
        StreamSpec(
            "q", rate_hz, "rad", tuple(f"q{i}" for i in range(1, 7)), lambda r: r.joint_positions()
        ),
    ]
    cell = getattr(robot, "cell", None)
    if cell is not None and hasattr(cell, "holder_wrench_filtered"):
        streams.append(
            StreamSpec(
                "holder_wrench",
                rate_hz,
                "N, N·m",
                ("fx", "fy", "fz", "tx", "ty", "tz"),
                lambda r: np.array(r.cell.holder_wrench_filtered, float),
            )
        )
    if cell is not None and hasattr(cell, "robot_contact_force"):
        streams.append(
            StreamSpec(
                "contact_force",
                rate_hz,
                "N",
                ("f",),
                lambda r: np.array([r.cell.robot_contact_force()], float),
            )
        )
    return streams


IBVS_STREAM = StreamSpec("ibvs_error_px", 0.0, "px", ("rms",))
