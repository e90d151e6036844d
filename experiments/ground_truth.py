"""Where the part really is: the simulated cell's ground-truth verdict after (or during) any tree.

A tree reports what it believes (``RunResult``); :func:`judge` reports what a person at the cell
would see, from the simulator's state, for any tree and any cell: for every station whether the
part is in its bore (axis within :data:`IN_BORE_M`, at least ``min_depth_fraction`` of the bore
deep), for every tray slot whether the part stands there (upright, on the plate, within
:data:`ON_SLOT_M`), and whether the cup holds it.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from tendtree.sim.cell import SimCell
from tendtree.sim.layout import slot_poses
from tendtree.sim.sim_robot import SimRobot

#: A part whose bottom centre is this close to a bore's axis is in that bore [m] (the bore's
#: radial clearance is a few tenths of a millimetre; a part beside the holder is centimetres off).
IN_BORE_M = 1e-3
#: A part standing this close to a slot's centre, upright within 5°, its bottom within 1 mm of
#: the plate, stands in that slot [m].
ON_SLOT_M = 3e-3
UPRIGHT_DEG = 5.0
ON_PLATE_M = 1e-3


@dataclass(frozen=True)
class StationTruth:
    """The part against one station: depth below its top [m], distance from its axis [m]."""

    seated_depth_m: float
    offset_from_bore_m: float
    in_bore: bool


@dataclass(frozen=True)
class CellTruth:
    """The ground truth of the cell at one instant (see the module docstring).

    Attributes:
        held: the cup holds the part (sealed). released: suction off and nothing held.
        stations: station name -> :class:`StationTruth`.
        slot: ``("input_tray" | "output_tray", index)`` of the slot the part stands in, or None.
        slot_error_m: distance from that slot's centre [m] (NaN when in none).
        part_pose: base_T_part (4, 4), bottom centre, z along its axis.
    """

    held: bool
    released: bool
    stations: dict[str, StationTruth]
    slot: tuple[str, int] | None
    slot_error_m: float
    part_pose: np.ndarray

    def in_station(self, name: str) -> bool:
        """The part is in the bore of station ``name``."""
        return self.stations[name].in_bore

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["part_pose"] = self.part_pose.tolist()
        return d


def judge(robot: SimRobot | SimCell, min_depth_fraction: float = 0.8) -> CellTruth:
    """The ground truth of the simulated cell now (the robot's cell, or a cell)."""
    cell = robot.cell if isinstance(robot, SimRobot) else robot
    stations = {}
    for st in cell.geometry.stations:
        depth = cell.seated_depth(st.name)
        off = cell.part_offset_from_bore(st.name)
        ok = off < IN_BORE_M and depth >= min_depth_fraction * st.bore_depth
        stations[st.name] = StationTruth(depth, off, bool(ok))
    P = cell.part_pose()
    slot: tuple[str, int] | None = None
    err = float("nan")
    for tray_name in ("input_tray", "output_tray"):
        for i, S in enumerate(slot_poses(getattr(cell.cfg, tray_name))):
            d = P[:3, 3] - S[:3, 3]
            up = float(d @ S[:3, 2])
            lateral = float(np.linalg.norm(d - S[:3, 2] * up))
            tilt = math.degrees(math.acos(min(1.0, float(P[:3, 2] @ S[:3, 2]))))
            if lateral < ON_SLOT_M and abs(up) < ON_PLATE_M and tilt < UPRIGHT_DEG:
                slot, err = (tray_name, i), lateral
    held = bool(cell.sealed)
    released = not cell.suction_cmd and not held
    return CellTruth(held, released, stations, slot, err, P)
