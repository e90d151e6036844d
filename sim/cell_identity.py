"""Which cell a taught skill belongs to: a hash of the cell's known geometry, and the check that
a skill is used in its own cell.

A skill is taught at one station of one cell: its grasp and final poses are where that cell's
pick place and bore are. Used in another cell it fails late and misleadingly (a demonstration
"closer than the safety margin to an obstacle"). The hash covers what the robot knows of the
cell, the geometry it plans against: the part, the bores, the holders' believed poses, the pick
place, the cup, the stations and the trays. It leaves out what varies from episode to episode
or from one copy of the cell to another without moving anything the skill refers to: the seed,
the base errors (``base_error``, each station's ``offset_mm``), the sensors' noise and the
transfer parameters (friction, damping, latency).
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

from tendtree.sim.config import CellConfig
from tendtree.skills.errors import ConfigError

#: The fields of each section the hash covers (all of a section listed with None).
KNOWN_GEOMETRY: dict[str, tuple[str, ...] | None] = {
    "hole": ("clearance_mm", "depth_mm", "chamfer_mm", "segments"),
    "part": ("diameter_mm", "height_mm", "chamfer_mm", "marker_mm", "marker_id"),
    "holder": ("position_m", "yaw_deg", "height_mm", "box", "box_inner_mm", "box_height_mm"),
    "pick": ("position_m", "yaw_deg"),
    "cup": ("diameter_mm", "length_mm"),
    "input_tray": None,
    "output_tray": None,
}
_STATION_FIELDS = ("name", "position_m", "yaw_deg", "height_mm", "clearance_mm", "depth_mm",
                   "chamfer_mm")  # fmt: skip


def known_geometry(cfg: CellConfig) -> dict[str, Any]:
    """The part of ``cfg`` the hash covers, as plain data."""
    d = cfg.to_dict()
    out: dict[str, Any] = {}
    for section, fields in KNOWN_GEOMETRY.items():
        sec = d.get(section, {})
        out[section] = dict(sec) if fields is None else {f: sec[f] for f in fields if f in sec}
    out["station"] = [{f: s[f] for f in _STATION_FIELDS} for s in d.get("station", [])]
    return out


def cell_hash(cfg: CellConfig) -> str:
    """A short hash (16 hex digits) of the cell's known geometry."""
    text = json.dumps(known_geometry(cfg), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def skill_metadata(cfg: CellConfig, station: str) -> dict[str, Any]:
    """What a skill taught at ``station`` of ``cfg`` records: ``cell`` (the configuration),
    ``cell_hash`` and ``station``."""
    return {"cell": cfg.to_dict(), "cell_hash": cell_hash(cfg), "station": station}


def skill_cell(metadata: dict[str, Any]) -> CellConfig | None:
    """The cell a skill's metadata records (``metadata["cell"]``, a CellConfig dict), or None
    for a skill that records none."""
    cell = metadata.get("cell")
    if not isinstance(cell, dict) or "hole" not in cell:
        return None
    try:
        return CellConfig.from_dict(cell)
    except ConfigError as e:
        raise ConfigError(f"the skill's recorded cell does not load: {e}") from e


def differences(a: CellConfig, b: CellConfig) -> list[str]:
    """The dotted keys of the known geometry where ``a`` and ``b`` differ."""
    ga, gb = known_geometry(a), known_geometry(b)
    out = []
    for section in sorted(set(ga) | set(gb)):
        va, vb = ga.get(section), gb.get(section)
        if isinstance(va, dict) and isinstance(vb, dict):
            out += [f"{section}.{k}" for k in sorted(set(va) | set(vb)) if va.get(k) != vb.get(k)]
        elif va != vb:
            out.append(section)
    return out


def cell_for_skill(
    metadata: dict[str, Any], cell_cfg: CellConfig | None, *, where: str = "the skill"
) -> CellConfig:
    """The cell to use a skill in: its own by default (``cell_cfg`` None), or ``cell_cfg`` if
    it is the same cell.

    Raises:
        ConfigError: ``cell_cfg`` is another cell than the skill's (the message names the keys
            that differ), or neither is known.
    """
    own = skill_cell(metadata)
    if cell_cfg is None:
        if own is None:
            return CellConfig()  # a skill that records no cell: the default one, as before
        return own
    if own is None:
        return cell_cfg
    recorded = str(metadata.get("cell_hash") or cell_hash(own))
    if cell_hash(cell_cfg) != recorded:
        diff = differences(own, cell_cfg)
        raise ConfigError(
            f"{where} was taught in another cell (its hash {recorded}, --cell "
            f"{cell_hash(cell_cfg)}): {', '.join(diff) or 'the geometry'} differ; leave --cell "
            "out to use the skill's own cell, or teach the skill in this one"
        )
    return cell_cfg
