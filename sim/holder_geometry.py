"""The fields a holder and its bore are declared with, once: the cell's first station
(``[holder]`` with ``[hole]`` and ``[base_error]``) and every ``[[station]]`` take them from here.

Each class is a group of fields that configs derive from, so a TOML file keeps its flat keys
(``[[station]] clearance_mm = 0.6`` reads as it always did) while every field, its unit, its
documentation and its bounds are written in one place.
"""

from __future__ import annotations

from dataclasses import dataclass

from tendtree.skills.config_io import Config, field


@dataclass(frozen=True)
class HolderPlacement(Config):
    """Where a holder block stands and how high it is."""

    position_m: tuple[float, float, float] = field(
        (0.45, 0.25, 0.0),
        "top of the table under the holder's axis, in the robot base frame [m] (0.25-0.75 m "
        "from the base axis)",
        unit="m",
        bounds=((None, None), (None, None), (-0.2, 0.3)),
    )
    yaw_deg: float = field(
        0.0, "holder rotation about the vertical [deg]", unit="deg", bounds=(-180.0, 180.0)
    )
    height_mm: float = field(
        40.0, "height of the holder block above the table [mm]", unit="mm", bounds=(25.0, 120.0)
    )


@dataclass(frozen=True)
class BoreGeometry(Config):
    """The bore in a holder: its play around the part, depth and chamfer."""

    clearance_mm: float = field(
        0.5, "diametral clearance between part and bore [mm]", unit="mm", bounds=(0.2, 5.0)
    )
    depth_mm: float = field(20.0, "bore depth [mm]", unit="mm", bounds=(5.0, 60.0))
    chamfer_mm: float = field(
        0.5, "chamfer width at the bore mouth [mm] (0 for none)", unit="mm", bounds=(0.0, 3.0)
    )


@dataclass(frozen=True)
class HolderOffset(Config):
    """The holder's offset from where the robot believes it (the mobile base's error there)."""

    offset_mm: tuple[float, float] = field(
        (0.0, 0.0),
        "holder offset from its believed position (x, y), robot base frame [mm]",
        unit="mm",
        bounds=(-10.0, 10.0),
    )
