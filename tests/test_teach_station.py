"""``tendtree teach --station NAME``: teaching at one station of a multi-station cell from the
command line; the log's replay spec carries the station."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tendtree.cli.main import main
from tendtree.episodes.replay import REPLAYERS, teach_run_spec
from tendtree.sim.config import CellConfig
from tendtree.skills.errors import ArtefactError

TWO_STATIONS = """
[holder]
box = false

[camera]
width = 320
height = 240

[[station]]
name = "B"
position_m = [0.45, 0.0, 0.0]
yaw_deg = 30.0

[input_tray]
position_m = [0.3, -0.3, 0.0]
slots_mm = [[-30.0, 0.0], [30.0, 0.0]]
"""


@pytest.fixture
def two_stations(tmp_path: Path) -> Path:
    p = tmp_path / "two.toml"
    p.write_text(TWO_STATIONS)
    return p


def test_an_unknown_station_is_refused_naming_the_cells_stations_and_nothing_is_written(
    two_stations: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out, log = tmp_path / "skill", tmp_path / "log"
    argv = ["teach", "--cell", str(two_stations), "--out", str(out), "--log", str(log)]
    assert main([*argv, "--station", "C"]) == 2
    err = capsys.readouterr().err
    assert "no station 'C'" in err and "stations: A, B" in err
    assert not out.exists() and not log.exists()


def test_the_default_cell_has_only_station_a(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["teach", "--out", str(tmp_path / "s"), "--station", "B"]) == 2
    assert "stations: A)" in capsys.readouterr().err


def test_the_replay_spec_records_the_station_only_when_given() -> None:
    cfg = CellConfig()
    assert teach_run_spec(cfg, station="B")["options"]["station"] == "B"
    assert "station" not in teach_run_spec(cfg)["options"]  # older logs read the same


@pytest.mark.parametrize("bad", ["", "../B", 3, None])
def test_a_tampered_station_in_a_log_is_refused_before_anything_runs(bad: object) -> None:
    run = teach_run_spec(CellConfig(), station="B")
    run["options"]["station"] = bad

    def never(*_: object) -> None:
        raise AssertionError("the replay ran")

    with pytest.raises(ArtefactError, match=r"run\.options\.station must be a station name"):
        REPLAYERS["teach"](run, never)


@pytest.mark.slow
def test_teach_station_b_records_it_in_the_skill_the_json_and_the_log(
    two_stations: Path, tmp_path: Path
) -> None:
    from tendtree.episodes.reader import EpisodeLog, find_episodes
    from tendtree.episodes.replay import replay_episode
    from tendtree.sim.cell import SimCell
    from tendtree.skills import taught_skill

    out, log, js = tmp_path / "skill", tmp_path / "log", tmp_path / "t.json"
    argv = ["teach", "--cell", str(two_stations), "--out", str(out), "--log", str(log)]
    assert main([*argv, "--json", str(js), "--station", "B"]) == 0
    skill, _, _ = taught_skill.load(out)
    assert skill.metadata["station"] == "B"
    assert json.loads(js.read_text())["station"] == "B"
    b = SimCell(CellConfig.load(two_stations)).station("B")
    assert float(((skill.base_T_dfp[:2, 3] - b.base_T_true[:2, 3]) ** 2).sum() ** 0.5) < 2e-3
    (episode,) = find_episodes(log)
    assert EpisodeLog.open(episode).run["options"]["station"] == "B"
    report = replay_episode(episode)
    assert report.reproduced, report.text()
