"""Stations and trays of a cell: more holders than one, and where parts come from and go to.

The cell's first station is its ``[holder]`` (with ``[hole]`` and ``[base_error]``), named
:data:`PRIMARY_STATION`; a cell TOML adds more with ``[[station]]`` tables, each with its own
bore, position, yaw and base error (the mobile base's error when it docks at that station)::

    [[station]]
    name = "B"
    position_m = [0.45, 0.0, 0.0]
    yaw_deg = 30.0
    offset_mm = [2.0, -1.5]

Extra stations have no box around them (the robot reaches them from any side). Trays are flat
plates on the table with slots where a part stands: the cell's part starts in the first slot of
``[input_tray]`` (when that tray has slots; otherwise at ``[pick]``), and a task places parts
in the slots of ``[output_tray]``. A tray without slots is not built.

Positions are in the robot base frame; slots in the tray's frame (x, y) [mm], the tray's yaw
turning them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from tendtree.sim.holder_geometry import BoreGeometry, HolderOffset, HolderPlacement
from tendtree.skills.config_io import Config, field, field_as

#: The name of the station the cell's ``[holder]`` section describes.
PRIMARY_STATION = "A"


@dataclass(frozen=True)
class StationConfig(HolderPlacement, BoreGeometry, HolderOffset):
    """One more holder with its own bore (``[[station]]``): the fields of
    :class:`~tendtree.sim.holder_geometry.HolderPlacement`, ``BoreGeometry`` and
    ``HolderOffset`` (the same keys as ``[holder]``, ``[hole]`` and ``[base_error]``), and a
    name."""

    SECTION: ClassVar[str] = "station"

    name: str = field("B", "the station's name (unique in the cell; 'A' is the [holder])")
    position_m: tuple[float, float, float] = field_as(
        HolderPlacement, "position_m", (0.45, 0.0, 0.0)
    )

    def check(self) -> None:
        if not self.name or not self.name.replace("_", "").isalnum():
            raise self.error("name", f"= {self.name!r} must be letters, digits or '_'")


@dataclass(frozen=True)
class TrayConfig(Config):
    """A flat tray on the table with slots where a part stands (``[input_tray]``,
    ``[output_tray]``)."""

    SECTION: ClassVar[str] = "tray"

    position_m: tuple[float, float, float] = field(
        (0.3, -0.35, 0.0),
        "table point under the tray's centre, robot base frame [m]",
        unit="m",
        bounds=((None, None), (None, None), (-0.2, 0.3)),
    )
    yaw_deg: float = field(
        0.0, "tray rotation about the vertical [deg]", unit="deg", bounds=(-180.0, 180.0)
    )
    height_mm: float = field(
        10.0,
        "thickness of the tray plate [mm] (parts stand on its top)",
        unit="mm",
        bounds=(2.0, 50.0),
    )
    size_mm: tuple[float, float] = field(
        (120.0, 80.0), "the plate's sides (x, y) [mm]", unit="mm", bounds=(20.0, 400.0)
    )
    slots_mm: tuple[tuple[float, float], ...] = field(
        (), "slot centres (x, y) in the tray's frame [mm]; none: no tray", unit="mm"
    )

    @property
    def enabled(self) -> bool:
        """Whether the tray exists (it has slots)."""
        return bool(self.slots_mm)

    def check(self) -> None:
        hx, hy = self.size_mm[0] / 2, self.size_mm[1] / 2
        for i, (x, y) in enumerate(self.slots_mm):
            if abs(x) > hx or abs(y) > hy:
                raise self.error(
                    "slots_mm",
                    f"[{i}] = {[x, y]!r} lies off the {list(self.size_mm)!r} mm plate",
                )
