"""The cell's floor plan: its stations' frames, the trays' slots, where the part starts, and the
check that nothing stands on anything else.

Each station, the pick place and each tray takes a disc of the table (its footprint): a holder
block its outer radius (the boxed first holder the box's half-diagonal), the pick place the
part plus 10 mm for the cup's descent, a tray its plate's half-diagonal. Two footprints that
overlap (at the stations' true positions: the physical blocks) are refused when the cell is
configured, naming both, instead of failing later with a generic message.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from tendtree.sim.config import HOLDER_WALL_MM, REACH_M
from tendtree.sim.stations import PRIMARY_STATION, TrayConfig
from tendtree.skills.errors import ConfigError
from tendtree.skills.transforms import make_T, rot_z

if TYPE_CHECKING:
    from tendtree.sim.config import CellConfig

#: Room the pick place keeps around the part for the cup's descent [mm].
PICK_MARGIN_MM = 10.0


@dataclass(frozen=True)
class Station:
    """One holder of a cell, resolved from the config (base frame, SI units).

    Attributes:
        name: the station's name (:data:`PRIMARY_STATION` for the ``[holder]``).
        base_T_believed: where the robot believes the holder is (4, 4): origin on the bore
            axis at the table, z up.
        base_T_true: where it is (the base error applied).
        bore_radius: [m]. bore_depth: [m]. top_z: holder top above the table [m].
        chamfer: chamfer width at the mouth [m]. segments: boxes of the bore wall.
        boxed: the holder stands in a box (only the first).
    """

    name: str
    base_T_believed: np.ndarray
    base_T_true: np.ndarray
    bore_radius: float
    bore_depth: float
    top_z: float
    chamfer: float
    segments: int
    boxed: bool

    @property
    def body(self) -> str:
        """The MuJoCo body of its holder (``holder`` for the first, ``holder_<name>``)."""
        return "holder" if self.name == PRIMARY_STATION else f"holder_{self.name}"

    @property
    def prefix(self) -> str:
        """Prefix of its geoms, sites and sensors ("" for the first, ``<name>_``)."""
        return "" if self.name == PRIMARY_STATION else f"{self.name}_"

    @property
    def outer_radius(self) -> float:
        """Radius of the holder block [m]."""
        return self.bore_radius + HOLDER_WALL_MM / 1e3

    def seated_part_pose(self, true: bool = True) -> np.ndarray:
        """base_T_part of a part fully seated in this bore (bottom on the floor, on the axis),
        at the true holder (or the believed one)."""
        T = self.base_T_true if true else self.base_T_believed
        return T @ make_T(p=[0.0, 0.0, self.top_z - self.bore_depth])


def stations(cfg: CellConfig) -> tuple[Station, ...]:
    """The cell's stations: the ``[holder]`` first, then every ``[[station]]``."""
    R = rot_z(np.radians(cfg.holder.yaw_deg))
    believed = make_T(R, np.asarray(cfg.holder.position_m, float))
    true = believed.copy()
    true[:2, 3] += np.asarray(cfg.base_error.offset_mm, float) * 1e-3
    out = [
        Station(
            PRIMARY_STATION,
            believed,
            true,
            (cfg.part.diameter_mm + cfg.hole.clearance_mm) / 2e3,
            cfg.hole.depth_mm / 1e3,
            cfg.holder.height_mm / 1e3,
            min(cfg.hole.chamfer_mm, cfg.hole.depth_mm / 2) / 1e3,
            cfg.hole.segments,
            cfg.holder.box,
        )
    ]
    for s in cfg.station:
        b = make_T(rot_z(np.radians(s.yaw_deg)), np.asarray(s.position_m, float))
        t = b.copy()
        t[:2, 3] += np.asarray(s.offset_mm, float) * 1e-3
        out.append(
            Station(
                s.name,
                b,
                t,
                (cfg.part.diameter_mm + s.clearance_mm) / 2e3,
                s.depth_mm / 1e3,
                s.height_mm / 1e3,
                min(s.chamfer_mm, s.depth_mm / 2) / 1e3,
                cfg.hole.segments,
                False,
            )
        )
    return tuple(out)


def station(cfg: CellConfig, name: str) -> Station:
    """The station called ``name``; a ConfigError lists the cell's stations otherwise."""
    found = {s.name: s for s in stations(cfg)}
    if name not in found:
        raise ConfigError(f"the cell has no station {name!r} (stations: {', '.join(found)})")
    return found[name]


def tray_frame(tray: TrayConfig) -> np.ndarray:
    """base_T_tray (4, 4): the plate's centre on its top face, z up."""
    p = np.asarray(tray.position_m, float) + np.array([0.0, 0.0, tray.height_mm / 1e3])
    return make_T(rot_z(np.radians(tray.yaw_deg)), p)


def slot_poses(tray: TrayConfig) -> list[np.ndarray]:
    """base_T_part of a part standing in each slot (bottom centre on the plate, z up)."""
    T = tray_frame(tray)
    return [T @ make_T(p=[x / 1e3, y / 1e3, 0.0]) for x, y in tray.slots_mm]


def part_start_pose(cfg: CellConfig) -> np.ndarray:
    """Where the part starts: slot 0 of the input tray if it has slots, else the pick place
    (yaw ``pick.yaw_deg`` either way)."""
    R = rot_z(np.radians(cfg.pick.yaw_deg))
    if cfg.input_tray.enabled:
        T = slot_poses(cfg.input_tray)[0]
        return make_T(R, T[:3, 3])
    return make_T(R, np.asarray(cfg.pick.position_m, float))


def footprints(cfg: CellConfig) -> list[tuple[str, str, np.ndarray, float]]:
    """(what, its config key, centre (x, y) [m], radius [m]) of everything on the table."""
    out: list[tuple[str, str, np.ndarray, float]] = []
    for i, s in enumerate(stations(cfg)):
        if s.name == PRIMARY_STATION:
            what, key = "holder", "holder.position_m"
        else:
            what, key = f"station {s.name}", f"station[{i - 1}].position_m"
        r = s.outer_radius
        if s.boxed:
            half = cfg.holder.box_inner_mm / 2e3 + 0.01
            what, r = f"{what} (its box)", half * math.sqrt(2.0)
        out.append((what, key, s.base_T_true[:2, 3].copy(), r))
    if not cfg.input_tray.enabled:
        r = cfg.part.diameter_mm / 2e3 + PICK_MARGIN_MM / 1e3
        out.append(("pick place", "pick.position_m", np.asarray(cfg.pick.position_m[:2]), r))
    for key, tray in (("input_tray", cfg.input_tray), ("output_tray", cfg.output_tray)):
        if tray.enabled:
            r = math.hypot(*tray.size_mm) / 2e3
            c = np.asarray(tray.position_m[:2], float)
            out.append((key.replace("_", " "), f"{key}.position_m", c, r))
    return out


def _check_reach(cfg: CellConfig, key: str, xy: tuple[float, ...]) -> None:
    r = math.hypot(xy[0], xy[1])
    lo, hi = REACH_M
    if not lo <= r <= hi:
        raise cfg.error(
            key, f"= {list(xy)!r} is {r:.3f} m from the base axis, outside [{lo}, {hi}] m"
        )


def check_layout(cfg: CellConfig) -> None:
    """Refuse a cell whose stations share a name, lie out of reach, or stand on each other, the
    pick place or a tray (see the module docstring); the message names both parts."""
    names = [PRIMARY_STATION]
    for i, s in enumerate(cfg.station):
        if s.name in names:
            raise cfg.error(
                f"station[{i}].name", f"= {s.name!r} is taken (stations: {', '.join(names)})"
            )
        names.append(s.name)
        _check_reach(cfg, f"station[{i}].position_m", s.position_m)
    for key, tray in (("input_tray", cfg.input_tray), ("output_tray", cfg.output_tray)):
        for j, T in enumerate(slot_poses(tray)):
            _check_reach(cfg, f"{key}.slots_mm[{j}]", tuple(T[:2, 3]))
    fp = footprints(cfg)
    for i, (a, _, ca, ra) in enumerate(fp):
        for b, key, cb, rb in fp[i + 1 :]:
            d = float(np.linalg.norm(ca - cb))
            if d < ra + rb:
                raise cfg.error(
                    key,
                    f"= {np.round(cb, 3).tolist()}: the {b} overlaps the {a} at "
                    f"{np.round(ca, 3).tolist()} m ({d * 1e3:.0f} mm apart, their footprints "
                    f"need {(ra + rb) * 1e3:.0f} mm): move one of them",
                )
