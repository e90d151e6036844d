"""Cells with several stations and trays: configuration, TOML, the floor-plan checks, and the
physics of a second holder (its own bore, contacts and holder-side sensor)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from tendtree.sim.cell import SimCell
from tendtree.sim.config import CellConfig, CupConfig, HolderConfig, PartConfig, PickConfig
from tendtree.sim.layout import footprints, slot_poses, station
from tendtree.sim.stations import StationConfig, TrayConfig
from tendtree.skills.errors import ConfigError

TWO_STATIONS = """
[holder]
box = false

[[station]]
name = "B"
position_m = [0.45, 0.0, 0.0]
yaw_deg = 30.0
depth_mm = 15.0
clearance_mm = 0.6
offset_mm = [2.0, -1.0]

[input_tray]
position_m = [0.3, -0.3, 0.0]
slots_mm = [[-30.0, 0.0], [30.0, 0.0]]

[output_tray]
position_m = [0.55, -0.3, 0.0]
slots_mm = [[0.0, 0.0]]
"""


def _load(tmp_path: Path, text: str) -> CellConfig:
    p = tmp_path / "cell.toml"
    p.write_text(text)
    return CellConfig.load(p)


def test_stations_and_trays_load_from_toml_and_round_trip(tmp_path):
    cfg = _load(tmp_path, TWO_STATIONS)
    assert [s.name for s in cfg.station] == ["B"]
    b = station(cfg, "B")
    assert b.bore_depth == pytest.approx(0.015)
    assert b.bore_radius == pytest.approx((20.0 + 0.6) / 2e3)
    np.testing.assert_allclose(b.base_T_true[:3, 3] - b.base_T_believed[:3, 3], [0.002, -0.001, 0])
    assert np.degrees(np.arctan2(b.base_T_true[1, 0], b.base_T_true[0, 0])) == pytest.approx(30.0)
    again = _load(tmp_path, cfg.to_toml())
    assert again == cfg
    assert "[[station]]" in cfg.to_toml()


def test_an_old_cell_without_stations_loads_unchanged(tmp_path):
    cfg = _load(tmp_path, "[holder]\nyaw_deg = 10.0\n")
    assert cfg.station == () and not cfg.input_tray.enabled and not cfg.output_tray.enabled
    assert [s.name for s in SimCell(cfg).geometry.stations] == ["A"]


def test_the_part_starts_in_the_first_input_slot(tmp_path):
    cell = SimCell(_load(tmp_path, TWO_STATIONS))
    slot = slot_poses(cell.cfg.input_tray)[0]
    np.testing.assert_allclose(cell.part_pose()[:3, 3], slot[:3, 3], atol=5e-4)
    assert slot[2, 3] == pytest.approx(0.010)  # on the 10 mm plate


def test_a_holder_on_the_pick_place_is_refused_naming_both():
    with pytest.raises(ConfigError) as e:
        CellConfig(
            holder=HolderConfig(box=False, position_m=(0.45, -0.13, 0.0)),
            pick=PickConfig(position_m=(0.45, -0.15, 0.0)),
        )
    msg = str(e.value)
    assert msg.startswith("pick.position_m")
    assert "pick place overlaps the holder" in msg


def test_a_station_on_a_tray_is_refused_naming_both():
    with pytest.raises(
        ConfigError, match=r"input_tray.position_m .*input tray overlaps the station B"
    ):
        CellConfig(
            holder=HolderConfig(box=False),
            station=(StationConfig(name="B", position_m=(0.3, -0.3, 0.0)),),
            input_tray=TrayConfig(position_m=(0.3, -0.3, 0.0), slots_mm=((0.0, 0.0),)),
        )


def test_two_stations_with_one_name_are_refused():
    with pytest.raises(ConfigError, match=r"station\[0\].name = 'A' is taken"):
        CellConfig(station=(StationConfig(name="A"),), holder=HolderConfig(box=False))


def test_a_cup_wider_than_the_part_is_refused():
    with pytest.raises(ConfigError, match="cup.diameter_mm = 18.0 does not fit on the part"):
        CellConfig(part=PartConfig(diameter_mm=16.0, marker_mm=11.0), cup=CupConfig())


def test_a_slot_off_its_tray_is_refused():
    with pytest.raises(ConfigError, match=r"tray.slots_mm \[1\]"):
        TrayConfig(size_mm=(100.0, 60.0), slots_mm=((0.0, 0.0), (70.0, 0.0)))


def test_the_default_cell_has_two_footprints():
    assert [f[0] for f in footprints(CellConfig())] == ["holder (its box)", "pick place"]


def test_a_part_dropped_into_the_second_station_seats_there_and_weighs_on_its_sensor(tmp_path):
    cell = SimCell(_load(tmp_path, TWO_STATIONS))
    b = cell.station("B")
    seat = b.seated_part_pose()
    above = seat.copy()
    above[:3, 3] += seat[:3, 2] * (b.bore_depth + 0.005)  # 5 mm above the mouth, on the axis
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, above[:3, :3].reshape(-1))
    adr = cell._part_qpos
    cell.data.qpos[adr : adr + 3] = above[:3, 3]
    cell.data.qpos[adr + 3 : adr + 7] = q
    cell.data.qvel[:] = 0.0
    for _ in range(1000):  # 2 s
        cell.step()
    assert cell.seated_depth("B") == pytest.approx(b.bore_depth, abs=3e-4)
    assert cell.part_offset_from_bore("B") < 0.35e-3  # within the radial clearance
    weight = cell.cfg.part.mass_kg * 9.81
    assert cell.holder_force("B") == pytest.approx(weight, rel=0.2)
    assert cell.max_station_force["B"] >= weight
    assert cell.holder_force("A") < 0.1  # the first holder felt nothing
    assert cell.part_offset_from_bore("A") > 0.2  # nowhere near its bore
    with pytest.raises(ConfigError, match="no station 'C'"):
        cell.seated_depth("C")


@pytest.mark.parametrize("command", ["doctor", "cell"])
def test_doctor_and_cell_refuse_an_overlap_naming_both_parts(tmp_path, capsys, command):
    from tendtree.cli.main import main

    p = tmp_path / "bad.toml"
    p.write_text("[holder]\nbox = false\nposition_m = [0.45, -0.14, 0.0]\n")
    assert main([command, "--cell", str(p)]) == 2
    err = capsys.readouterr().err
    assert "pick.position_m" in err and "pick place overlaps the holder" in err


def test_tendtree_cell_prints_stations_and_trays_that_load_back(tmp_path, capsys):
    from tendtree.cli.main import main

    p = tmp_path / "two.toml"
    p.write_text(TWO_STATIONS)
    assert main(["cell", "--cell", str(p)]) == 0
    out = capsys.readouterr().out
    assert "[[station]]" in out and 'name = "B"' in out and "[output_tray]" in out
    (tmp_path / "again.toml").write_text(out)
    assert CellConfig.load(tmp_path / "again.toml") == CellConfig.load(p)


@pytest.mark.slow
def test_ibvs_teaching_at_the_second_station_records_it_and_seats_the_part_there(tmp_path):
    from tendtree.experiments.teach_sim import teach_in_sim
    from tendtree.sim.config import CameraConfig

    cfg = _load(tmp_path, TWO_STATIONS).replace(camera=CameraConfig(width=320, height=240))
    res = teach_in_sim(cfg, station="B")
    assert res.success, res.run.reason
    assert res.skill.metadata["station"] == "B"
    b = SimCell(cfg).station("B")
    # the DFP is over B's bore (where the part was seated), far from A's
    dfp = res.skill.base_T_dfp[:3, 3]
    assert np.hypot(*(dfp[:2] - b.base_T_true[:2, 3])) < 2e-3
    assert res.metrics["dfp_error_mm"] < 0.5
