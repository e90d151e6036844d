"""Cell populations: ranges inside the configs' bounds, seeded draws, Wilson intervals."""

from __future__ import annotations

import typing

import pytest

from tendtree.experiments.stats import wilson_interval
from tendtree.sim.config import CellConfig, CupConfig, FTConfig, HolderConfig, HoleConfig
from tendtree.sim.population import (
    CUP_UNDER_PART_MM,
    MARKER_FRACTION,
    RANGES,
    apply_values,
    cell_parameters,
    draw_cells,
)
from tendtree.skills.config_io import field_bounds
from tendtree.skills.errors import ConfigError


def _section_bounds(key: str):
    section, name = key.split(".")
    return field_bounds(typing.get_type_hints(CellConfig)[section])[name]


@pytest.mark.parametrize("key", list(RANGES))
def test_every_range_lies_inside_its_fields_bounds(key):
    bounds = _section_bounds(key)
    rng = RANGES[key]
    pairs = list(zip(rng, bounds, strict=True)) if isinstance(rng[0], tuple) else [(rng, bounds)]
    for (lo, hi), b in pairs:
        assert lo <= hi
        if b is None:
            continue
        blo, bhi = b
        assert blo is None or blo <= lo, key
        assert bhi is None or hi <= bhi, key


def test_draws_are_seeded_valid_and_inside_the_ranges():
    a = draw_cells(30, 7)
    assert a == draw_cells(30, 7)
    assert a != draw_cells(30, 8)
    assert len({c.seed for c in a}) == 30
    for cell in a:
        p = cell_parameters(cell)
        for key, rng in RANGES.items():
            if isinstance(rng[0], tuple):
                for v, (lo, hi) in zip(p[key], rng, strict=True):
                    assert lo <= v <= hi
            else:
                assert rng[0] <= p[key] <= rng[1]
        assert p["cup.diameter_mm"] == pytest.approx(p["part.diameter_mm"] - CUP_UNDER_PART_MM)
        assert p["part.marker_mm"] == pytest.approx(MARKER_FRACTION * p["part.diameter_mm"])
    # the draws spread over the ranges (30 uniform draws: min and max within 15 % of the ends)
    bend = [c.cup.bending_stiffness for c in a]
    assert min(bend) < 14.5 and max(bend) > 35.5


def test_keys_outside_the_ranges_keep_the_base_cells_values():
    base = CellConfig().replace(hole=HoleConfig(depth_mm=25.0), holder=HolderConfig(height_mm=50))
    for cell in draw_cells(5, 1, base):
        assert cell.hole.depth_mm == 25.0 and cell.holder.height_mm == 50
        assert cell.cup.length_mm == base.cup.length_mm


def test_a_value_outside_its_bounds_is_refused_by_key():
    with pytest.raises(ConfigError, match=r"cup\.bending_stiffness"):
        apply_values(CellConfig(), {"cup.bending_stiffness": 900.0}, 0)
    with pytest.raises(ConfigError, match="at least one cell"):
        draw_cells(0, 1)


def test_new_transfer_fields_are_bounded():
    with pytest.raises(ConfigError, match="hole.friction"):
        HoleConfig(friction=3.0)
    with pytest.raises(ConfigError, match="ft.latency_ms"):
        FTConfig(latency_ms=50.0)
    with pytest.raises(ConfigError, match="cup.bending_damping"):
        CupConfig(bending_damping=-1.0)


@pytest.mark.parametrize(
    ("k", "n", "lo", "hi"),
    [(20, 20, 0.8389, 1.0), (0, 10, 0.0, 0.2775), (5, 10, 0.2366, 0.7634), (500, 500, 0.9924, 1.0)],
)
def test_wilson_interval_golden_values(k, n, lo, hi):
    got = wilson_interval(k, n)
    assert got == pytest.approx((lo, hi), abs=1e-4)


def test_wilson_interval_refuses_impossible_counts():
    with pytest.raises(ValueError):
        wilson_interval(3, 2)
