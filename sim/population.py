"""Populations of simulated cells: the one place where the cell-to-cell ranges are documented.

A user's cell is never the default cell. Benches (``tendtree bench --population N``) and
domain-randomised training (``tendtree train --randomise``) draw cells from the ranges below,
each a closed interval on one key of :class:`~tendtree.sim.config.CellConfig` (its TOML path),
drawn uniformly and independently. Every range lies inside the bounds the config itself
declares (a test checks it), so a drawn cell is always a valid cell.

Derived, not drawn: the suction cup's lip follows the part (``cup.diameter_mm`` = part
diameter − 2 mm, the default cell's ratio) and so does the marker (``part.marker_mm`` = 0.65 ×
the part diameter, a 13 mm marker on the default 20 mm part); each cell gets its own seed (its
sensor noise, bias direction, human grasp error).

The ranges, and why:

========================  ===============  ==================================================
key                       range            why
========================  ===============  ==================================================
cup.axial_stiffness       1 500-6 000 N/m  bellows of soft to stiff suction cups
cup.bending_stiffness     10-40 N·m/rad    the same cups bending; the stiff end resists the
                                           bore's centring moment most
cup.axial_damping         5-20 N·s/m       rubber bellows, half to twice the default
cup.bending_damping       0.05-0.2 N·m·s   the same
cup.friction              0.3-1.0          rubber lip on a machined or a cast part
hole.friction             0.3-1.0          part on bore: lubricated steel to dry aluminium
hole.clearance_mm         0.2-0.8 mm       H7/g6-like fits to a loose fit
hole.chamfer_mm           0-1 mm           no chamfer to a generous one
part.chamfer_mm           0-1 mm           the same on the part's bottom edge
part.diameter_mm          12-40 mm         small pins to large bushings (cup and marker
                                           follow)
ft.noise_n                0-1 N            a quiet to a noisy wrist sensor (per sample)
ft.bias_n                 0-3 N            its bias before the tare (1 sigma per axis)
ft.drift_n_per_s          0-0.1 N/s        thermal drift after the tare
ft.latency_ms             0-8 ms           F/T reading age at the controller (RTDE-like)
control.latency_ms        0-8 ms           command to servo delay (one to four periods)
holder.position_m         x 0.40-0.50 m,   the holder where a cell's layout put it (reach
                          y 0.20-0.30 m    0.45-0.58 m)
holder.yaw_deg            -30-30 deg       the holder turned about the vertical
========================  ===============  ==================================================
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from tendtree.sim.config import CellConfig
from tendtree.skills.config_io import from_dict
from tendtree.skills.errors import ConfigError

#: Uniform ranges [lo, hi] of the drawn keys (TOML key path → range; units as in the key's
#: config field). ``holder.position_m`` is drawn per element (x, y; the table height stays).
RANGES: dict[str, tuple[float, float] | tuple[tuple[float, float], ...]] = {
    "cup.axial_stiffness": (1500.0, 6000.0),
    "cup.bending_stiffness": (10.0, 40.0),
    "cup.axial_damping": (5.0, 20.0),
    "cup.bending_damping": (0.05, 0.2),
    "cup.friction": (0.3, 1.0),
    "hole.friction": (0.3, 1.0),
    "hole.clearance_mm": (0.2, 0.8),
    "hole.chamfer_mm": (0.0, 1.0),
    "part.chamfer_mm": (0.0, 1.0),
    "part.diameter_mm": (12.0, 40.0),
    "ft.noise_n": (0.0, 1.0),
    "ft.bias_n": (0.0, 3.0),
    "ft.drift_n_per_s": (0.0, 0.1),
    "ft.latency_ms": (0.0, 8.0),
    "control.latency_ms": (0.0, 8.0),
    "holder.position_m": ((0.40, 0.50), (0.20, 0.30), (0.0, 0.0)),
    "holder.yaw_deg": (-30.0, 30.0),
}

#: The cup's lip is this much narrower than the part [mm]; the marker this fraction of it.
CUP_UNDER_PART_MM = 2.0
MARKER_FRACTION = 0.65

#: Mixed into every population seed so that a population never shares a stream with a bench
#: or a training run given the same number.
_STREAM = 0x9E3779B1


def _set(tree: dict[str, Any], key: str, value: Any) -> None:
    *path, leaf = key.split(".")
    for p in path:
        tree = tree.setdefault(p, {})
    tree[leaf] = value


def _get(tree: Mapping[str, Any], key: str) -> Any:
    for p in key.split("."):
        tree = tree[p]
    return tree


def draw_values(rng: np.random.Generator) -> dict[str, Any]:
    """One cell's drawn values (key → value), in :data:`RANGES` order, plus the derived keys."""
    values: dict[str, Any] = {}
    for key, rng_range in RANGES.items():
        if isinstance(rng_range[0], tuple):
            values[key] = tuple(float(rng.uniform(lo, hi)) for lo, hi in rng_range)
        else:
            lo, hi = rng_range
            values[key] = float(rng.uniform(lo, hi))
    d = values["part.diameter_mm"]
    values["cup.diameter_mm"] = d - CUP_UNDER_PART_MM
    values["part.marker_mm"] = MARKER_FRACTION * d
    return values


def apply_values(base: CellConfig, values: Mapping[str, Any], seed: int) -> CellConfig:
    """``base`` with ``values`` (TOML key path → value) and ``seed``, validated.

    Raises:
        ConfigError: a value outside its field's bounds, named by its key path.
    """
    tree = base.to_dict()
    for key, value in values.items():
        _set(tree, key, list(value) if isinstance(value, tuple) else value)
    tree["seed"] = int(seed)
    return from_dict(CellConfig, tree)


def draw_cells(n: int, seed: int, base: CellConfig | None = None) -> list[CellConfig]:
    """``n`` cells drawn from :data:`RANGES` with ``seed`` (the same cells for the same seed).

    Every key not in :data:`RANGES` keeps ``base``'s value (default: the default cell).

    Raises:
        ConfigError: ``n`` < 1 or a negative seed.
    """
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ConfigError(f"a population needs at least one cell, got {n!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"population seed must be an integer >= 0, got {seed!r}")
    base = base if base is not None else CellConfig()
    rng = np.random.default_rng([_STREAM, seed])
    cells = []
    for _ in range(n):
        values = draw_values(rng)
        cells.append(apply_values(base, values, int(rng.integers(0, 2**31 - 1))))
    return cells


def cell_parameters(cfg: CellConfig) -> dict[str, Any]:
    """The population's keys of ``cfg`` (drawn and derived) and its seed, as plain data."""
    tree = cfg.to_dict()
    keys = [*RANGES, "cup.diameter_mm", "part.marker_mm"]
    out: dict[str, Any] = {"seed": int(cfg.seed)}
    for key in keys:
        v = _get(tree, key)
        out[key] = [float(x) for x in v] if isinstance(v, (list, tuple)) else v
    return out


def ranges_summary() -> dict[str, Any]:
    """The ranges as plain data (for checkpoints and reports)."""
    return {
        k: [list(r) for r in v] if isinstance(v[0], tuple) else list(v) for k, v in RANGES.items()
    } | {
        "cup.diameter_mm": f"part.diameter_mm - {CUP_UNDER_PART_MM:g}",
        "part.marker_mm": f"{MARKER_FRACTION:g} * part.diameter_mm",
    }
