"""A skill records its cell (configuration, hash, station); tend and bench use that cell by
default and refuse another one with a message naming what differs."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pytest

from tendtree.cli.common import load_cell_for_skill
from tendtree.cli.main import main
from tendtree.sim.cell import SimCell
from tendtree.sim.cell_identity import cell_for_skill, cell_hash, skill_metadata
from tendtree.sim.config import BaseErrorConfig, CellConfig, FTConfig, HolderConfig, HoleConfig
from tendtree.sim.oracle import oracle_skill
from tendtree.sim.stations import StationConfig
from tendtree.skills import taught_skill
from tendtree.skills.errors import ConfigError


def test_the_hash_covers_the_geometry_and_not_what_varies_between_episodes():
    base = CellConfig(holder=HolderConfig(box=False))
    h = cell_hash(base)
    assert len(h) == 16
    same = [
        base.replace(seed=7),
        base.replace(base_error=BaseErrorConfig(offset_mm=(3.0, -2.0))),
        base.replace(ft=FTConfig(noise_n=1.0)),
    ]
    assert all(cell_hash(c) == h for c in same)
    other = [
        base.replace(holder=HolderConfig(box=False, position_m=(0.5, 0.25, 0.0))),
        base.replace(hole=HoleConfig(depth_mm=15.0)),
        base.replace(station=(StationConfig(name="B", position_m=(0.45, 0.0, 0.0)),)),
    ]
    assert len({cell_hash(c) for c in other} | {h}) == 4
    moved = base.replace(station=(StationConfig(name="B", position_m=(0.45, 0.0, 0.0)),))
    off = moved.replace(station=(StationConfig(name="B", position_m=(0.45, 0.0, 0.0),
                                               offset_mm=(2.0, 2.0)),))  # fmt: skip
    assert cell_hash(off) == cell_hash(moved)


def test_a_skill_is_used_in_its_own_cell_and_another_is_refused_naming_the_keys():
    own = CellConfig(holder=HolderConfig(position_m=(0.4, 0.3, 0.0), yaw_deg=20.0))
    meta = skill_metadata(own, "A")
    assert meta["station"] == "A" and meta["cell_hash"] == cell_hash(own)
    assert cell_for_skill(meta, None) == own
    assert cell_for_skill(meta, own.replace(seed=3)).seed == 3
    with pytest.raises(ConfigError) as e:
        cell_for_skill(meta, CellConfig(), where="the skill s")
    msg = str(e.value)
    assert msg.startswith("the skill s was taught in another cell")
    assert "holder.position_m, holder.yaw_deg differ" in msg
    assert cell_for_skill({}, None) == CellConfig()  # a skill that records no cell


def test_tend_refuses_a_cell_that_is_not_the_skills(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    cfg = CellConfig(holder=HolderConfig(position_m=(0.4, 0.3, 0.0)))
    skill = oracle_skill(SimCell(cfg))
    assert skill.metadata["station"] == "A" and skill.metadata["cell_hash"] == cell_hash(cfg)
    blank = np.zeros((skill.intrinsics.height, skill.intrinsics.width, 3), np.uint8)
    taught_skill.save(skill, tmp_path / "skill", blank, blank)
    loaded, _, _ = taught_skill.load(tmp_path / "skill")
    args = argparse.Namespace(cell=None, seed=5)
    assert load_cell_for_skill(args, loaded.metadata, "s") == cfg.replace(seed=5)
    (tmp_path / "other.toml").write_text("[hole]\ndepth_mm = 15.0\n")
    code = main(
        ["tend", "--skill", str(tmp_path / "skill"), "--cell", str(tmp_path / "other.toml")]
    )
    assert code == 2
    err = capsys.readouterr().err
    assert "was taught in another cell" in err and "hole.depth_mm" in err
