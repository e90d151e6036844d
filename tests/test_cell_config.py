"""Cell configuration: validation errors name the key, TOML round trips, ``tendtree cell``."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from tendtree.cli.main import main
from tendtree.sim.config import (
    BaseErrorConfig,
    CameraConfig,
    CellConfig,
    CupConfig,
    HolderConfig,
    HoleConfig,
    PartConfig,
)
from tendtree.skills.errors import ConfigError


def _non_default() -> CellConfig:
    """A config that differs from the default in every section type (floats, ints, bools,
    tuples, the top-level seed)."""
    return CellConfig(
        seed=12345,
        hole=HoleConfig(clearance_mm=0.3, depth_mm=18.0, chamfer_mm=0.0, segments=40),
        part=PartConfig(diameter_mm=16.0, height_mm=35.0, marker_mm=11.0, marker_id=3),
        holder=HolderConfig(position_m=(0.4, 0.3, 0.01), yaw_deg=-30.0, box=False),
        base_error=BaseErrorConfig(offset_mm=(2.5, -1.25)),
        camera=CameraConfig(width=320, height=240, noise_px=0.0),
        cup=CupConfig(bending_stiffness=35.5, diameter_mm=14.0),
    )


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "cell.toml"
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ("[hole]\nclearance_mm = 0.1\n", "hole.clearance_mm"),  # below 0.2 mm
        ("[part]\ndiameter_mm = 80.0\n", "part.diameter_mm"),  # above 60 mm
        ("seed = -1\n", "seed"),
        ("[base_error]\noffset_mm = [0.0, 12.0]\n", "base_error.offset_mm[1]"),
        ("[holder]\nposition_m = [0.9, 0.0, 0.0]\n", "holder.position_m"),  # out of reach
        ("[part]\ndiameter_mm = 12.0\n", "part.marker_mm"),  # 13 mm marker no longer fits
        ("[cup]\ndiameter_mm = 21.0\n", "cup.diameter_mm"),  # wider than the 20 mm part
        ("[camera]\nnoise_px = nan\n", "camera.noise_px"),
    ],
)
def test_out_of_range_names_the_key(tmp_path, text, key):
    with pytest.raises(ConfigError) as e:
        CellConfig.load(_write(tmp_path, text))
    assert key in str(e.value)


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ("[hole]\nclearence_mm = 0.5\n", "hole.clearence_mm"),
        ("[hole]\n[hole.extra]\nx = 1\n", "hole.extra"),
        ("colour = 'red'\n", "colour"),
        ("[gripper]\nforce = 3\n", "gripper"),
    ],
)
def test_unknown_key_is_named_with_the_known_ones(tmp_path, text, key):
    with pytest.raises(ConfigError) as e:
        CellConfig.load(_write(tmp_path, text))
    msg = str(e.value)
    assert f"unknown key '{key}'" in msg
    assert "known:" in msg


@pytest.mark.parametrize(
    ("text", "key", "what"),
    [
        ('[part]\ndiameter_mm = "20"\n', "part.diameter_mm", "number"),
        ("[hole]\nsegments = 32.0\n", "hole.segments", "integer"),
        ("[holder]\nbox = 1\n", "holder.box", "true or false"),
        ("[camera]\nwidth = true\n", "camera.width", "integer"),
        ("[holder]\nposition_m = [0.45, 0.25]\n", "holder.position_m", "list of 3"),
        ('[holder]\nposition_m = [0.45, "a", 0.0]\n', "holder.position_m[1]", "number"),
        ("hole = 3\n", "[hole]", "table"),
    ],
)
def test_wrong_type_names_the_key(tmp_path, text, key, what):
    with pytest.raises(ConfigError) as e:
        CellConfig.load(_write(tmp_path, text))
    assert key in str(e.value)
    assert what in str(e.value)


def test_malformed_toml_names_the_file(tmp_path):
    p = _write(tmp_path, "[hole\nclearance_mm = 0.5\n")
    with pytest.raises(ConfigError) as e:
        CellConfig.load(p)
    assert str(p) in str(e.value)
    assert "not valid TOML" in str(e.value)


def test_missing_file_names_the_file(tmp_path):
    p = tmp_path / "nowhere" / "cell.toml"
    with pytest.raises(ConfigError) as e:
        CellConfig.load(p)
    assert str(p) in str(e.value)


def test_constructor_validates_too():
    with pytest.raises(ConfigError, match=r"hole\.depth_mm = 70\.0 is outside \[5\.0, 60\.0\] mm"):
        HoleConfig(depth_mm=70.0)
    with pytest.raises(ConfigError, match=r"holder\.yaw_deg"):
        HolderConfig(yaw_deg=200.0)


def test_config_rejects_a_bore_deeper_than_the_holder_allows():
    # refused when the cell is configured (tendtree cell, doctor), not later by the scene
    with pytest.raises(ConfigError, match=r"hole\.depth_mm = 40\.0.*holder\.height_mm = 42\.0"):
        CellConfig(hole=HoleConfig(depth_mm=40.0), holder=HolderConfig(height_mm=42.0))


def test_config_rejects_a_holder_that_does_not_fit_its_box():
    big = {"part": {"diameter_mm": 40.0}, "cup": {"diameter_mm": 40.0}}
    with pytest.raises(ConfigError, match=r"holder\.box_inner_mm = 120\.0 leaves no room"):
        CellConfig.from_dict({**big, "holder": {"box_inner_mm": 120.0}})
    CellConfig.from_dict({**big, "holder": {"box": False, "box_inner_mm": 120.0}})  # no box


def test_default_is_in_range_and_differs_from_the_variant():
    assert CellConfig() == CellConfig.from_dict({})
    assert _non_default() != CellConfig()


@pytest.mark.parametrize("cfg", [CellConfig(), _non_default()], ids=["default", "variant"])
def test_toml_round_trip(tmp_path, cfg):
    text = cfg.to_toml()
    data = tomllib.loads(text)  # valid TOML with every section as a table
    assert set(data) == {f for f in cfg.to_dict()}
    p = _write(tmp_path, text)
    back = CellConfig.load(p)
    assert back == cfg
    assert back.holder.position_m == cfg.holder.position_m  # tuples, not lists
    assert isinstance(back.holder.position_m, tuple)
    assert CellConfig.from_dict(cfg.to_dict()) == cfg


def test_toml_documents_fields_with_units():
    text = CellConfig().to_toml()
    assert "clearance_mm = 0.5  # diametral clearance between part and bore [mm]" in text
    assert "[base_error]" in text and "offset_mm = [0.0, 0.0]" in text


def test_cell_command_prints_toml_that_loads_back(tmp_path, capsys):
    assert main(["cell"]) == 0
    out = capsys.readouterr().out
    assert CellConfig.load(_write(tmp_path, out)) == CellConfig()

    cfg = _non_default()
    src = tmp_path / "variant.toml"
    src.write_text(cfg.to_toml())
    assert main(["cell", "--cell", str(src), "--seed", "77"]) == 0
    out = capsys.readouterr().out
    back = CellConfig.load(_write(tmp_path, out))
    assert back == cfg.replace(seed=77)


def test_cell_command_reports_a_bad_file(tmp_path, capsys):
    p = _write(tmp_path, "[hole]\nclearance_mm = 9.0\n")
    assert main(["cell", "--cell", str(p)]) == 2
    err = capsys.readouterr().err
    assert "tendtree cell: error:" in err and "hole.clearance_mm = 9.0" in err


def test_cell_command_prints_a_population_cell(tmp_path, capsys):
    from tendtree.sim.population import cell_parameters, draw_cells

    drawn = draw_cells(12, 4242)
    assert main(["cell", "--population-cell", "7", "--population-seed", "4242"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("# cell 7 of the population drawn with population seed 4242")
    back = CellConfig.load(_write(tmp_path, out))
    assert back == drawn[7] and back != drawn[6]
    assert cell_parameters(back) == cell_parameters(drawn[7])

    cfg = _non_default()
    src = tmp_path / "base.toml"
    src.write_text(cfg.to_toml())
    args = ["cell", "--cell", str(src), "--population-cell", "3", "--population-seed", "9"]
    assert main([*args, "--seed", "5"]) == 0
    back = CellConfig.load(_write(tmp_path, capsys.readouterr().out))
    assert back == draw_cells(4, 9, cfg)[3].replace(seed=5)


def test_cell_command_refuses_a_negative_population_cell(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["cell", "--population-cell", "-1"])
    assert stop.value.code == 2
    assert "--population-cell: -1 is outside" in capsys.readouterr().err
