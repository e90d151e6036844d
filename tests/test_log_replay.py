"""A logged simulated episode replays exactly; a tampered log does not; the video and viewer
hooks only watch."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tendtree.cli.main import main
from tendtree.episodes.format import EVENTS_FILE
from tendtree.episodes.reader import EpisodeLog
from tendtree.episodes.replay import replay_episode, teach_run_spec
from tendtree.episodes.video import VideoRecorder, Viewer
from tendtree.episodes.writer import EpisodeLogger, new_episode_dir
from tendtree.experiments.teach_sim import teach_in_sim
from tendtree.sim.cell import SimCell
from tendtree.sim.config import CameraConfig, CellConfig
from tendtree.sim.sim_robot import SimRobot
from tendtree.skills.errors import ConfigError

OCCLUDE = (2.0, 10.0)  # the marker hides 2 s into the demonstration: teaching fails ~3 s later


def small_cell(**kw: object) -> CellConfig:
    return CellConfig(camera=CameraConfig(width=320, height=240), **kw)  # type: ignore[arg-type]


def log_teach(log_dir: Path, cfg: CellConfig, occlude: tuple[float, float] | None) -> Path:
    spec = teach_run_spec(cfg, timeout_s=60.0, occlude=occlude)
    log = EpisodeLogger(new_episode_dir(log_dir, "teach"), {"run": spec})
    with log:
        res = teach_in_sim(cfg, timeout_s=60.0, occlude=occlude, post_tick=[log.on_tick])
        log.close(res.run, res.metrics)
    return log.path


@pytest.fixture(scope="module")
def failed_teach(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return log_teach(tmp_path_factory.mktemp("logs"), small_cell(seed=4), OCCLUDE)


def test_failed_teaching_log_states_the_reason(
    failed_teach: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ep = EpisodeLog.open(failed_teach)
    assert ep.outcome == "FAILURE" and ep.run["seed"] == 4
    assert ep.reason.startswith("IBVS follow: features lost")
    (fail,) = ep.failures
    assert ep.node_path(fail["node"]) == "Teach > Follow and record > IBVS follow"
    assert main(["log", "summary", str(failed_teach.parent)]) == 0
    out = capsys.readouterr().out
    assert "outcome    FAILURE" in out
    assert "failed     Teach > Follow and record > IBVS follow at t=" in out
    assert "reason     IBVS follow: features lost: marker 7 not seen" in out
    # what the paper plots was logged: wrench, TCP path and IBVS error
    assert len(ep.streams["wrench"].t) == pytest.approx(ep.duration_s * 50, abs=2)
    assert len(ep.streams["ibvs_error_px"].t) > 30
    assert ep.bb_values("base_T_dvsp") and ep.bb_values("rf1")


def test_logging_does_not_change_the_run(failed_teach: Path) -> None:
    ep = EpisodeLog.open(failed_teach)
    res = teach_in_sim(small_cell(seed=4), timeout_s=60.0, occlude=OCCLUDE)
    assert (res.run.ticks, res.run.reason, res.run.status.name) == (ep.ticks, ep.reason, ep.outcome)


def test_replay_reproduces_exactly(failed_teach: Path, tmp_path: Path) -> None:
    rep = replay_episode(failed_teach, out_dir=tmp_path / "replay")
    assert rep.reproduced, rep.text()
    assert rep.differences == [] and rep.transitions >= 12
    assert rep.recorded.transitions() == rep.replayed.transitions()
    assert set(rep.stream_deviation) >= {"wrench", "tcp", "q", "ibvs_error_px", "holder_wrench"}
    assert all(v == 0.0 for v in rep.stream_deviation.values()), rep.stream_deviation
    assert EpisodeLog.open(tmp_path / "replay").header["replay_of"] == str(failed_teach)


def _tamper(src: Path, dst: Path) -> Path:
    """Move the failure one tick later in a copy of the log."""
    shutil.copytree(src, dst)
    f = dst / EVENTS_FILE
    lines = [json.loads(x) for x in f.read_text().splitlines()]
    for rec in lines:
        if rec["type"] in ("status", "failure") and "FAILURE" in json.dumps(rec):
            rec["i"] += 1
    f.write_text("".join(json.dumps(r) + "\n" for r in lines))
    return dst


def test_tampered_log_does_not_reproduce(
    failed_teach: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = _tamper(failed_teach, tmp_path / "tampered")
    assert main(["log", "replay", str(bad), "--json", str(tmp_path / "r.json")]) == 1
    out = capsys.readouterr().out
    assert out.startswith("NOT REPRODUCED")
    m = re.search(
        r"differs: status change #\d+: recorded Teach -> FAILURE at tick (\d+), "
        r"replayed Teach -> FAILURE at tick (\d+)",
        out,
    )
    assert m and int(m[1]) == int(m[2]) + 1, out
    verdict = json.loads((tmp_path / "r.json").read_text())
    assert verdict["reproduced"] is False and verdict["episodes"][0]["differences"]


def test_replay_needs_a_run(tmp_path: Path) -> None:
    EpisodeLogger(tmp_path / "ep", {"run": {}}).close()
    from tendtree.skills.errors import ArtefactError

    with pytest.raises(ArtefactError, match="does not say how to rebuild"):
        replay_episode(tmp_path / "ep")


def test_video_shows_scene_and_wrist_camera(tmp_path: Path) -> None:
    import cv2

    robot = SimRobot(SimCell(small_cell()))
    video = VideoRecorder(tmp_path / "v.mp4", fps=30.0, height=120)
    q_before = robot.joint_positions()
    for _ in range(100):  # 0.2 s of robot time: frames at 0, 1/30, ..., 6/30 s
        video.on_tick(None, robot)
        robot.sync()
    assert video.close() == tmp_path / "v.mp4" and video.frames == 6
    cap = cv2.VideoCapture(str(tmp_path / "v.mp4"))
    frames = []
    while True:
        ok, f = cap.read()
        if not ok:
            break
        frames.append(f)
    assert len(frames) == 6 and frames[0].shape == (120, 320, 3)
    left, right = frames[0][:, :160].astype(float), frames[0][:, 160:].astype(float)
    assert left.std() > 5 and right.std() > 5 and np.abs(left - right).mean() > 5
    # the recorder renders with its own renderer: the robot's own camera stream is untouched
    assert robot._frame_index == -1 and np.allclose(robot.joint_positions(), q_before, atol=1e-3)
    robot.close()


def test_viewer_says_when_there_is_no_display(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(ConfigError, match="--viewer needs a display.*--video F.mp4 instead"):
        Viewer()
    assert main(["teach", "--out", str(tmp_path / "s"), "--viewer"]) == 2
    assert "needs a display" in capsys.readouterr().err


@pytest.mark.slow
def test_successful_teaching_replays(tmp_path: Path) -> None:
    path = log_teach(tmp_path / "logs", small_cell(seed=1), None)
    ep = EpisodeLog.open(path)
    assert ep.outcome == "SUCCESS" and ep.bb_values("base_T_dfp")
    rep = replay_episode(path)
    assert rep.reproduced, rep.text()
    assert all(v == 0.0 for v in rep.stream_deviation.values())


def _log_with(streams: dict[str, tuple[list[float], list[list[float]]]]) -> Any:
    from types import SimpleNamespace

    return SimpleNamespace(
        end=object(),
        streams={
            k: SimpleNamespace(t=np.asarray(t, float), v=np.asarray(v, float))
            for k, (t, v) in streams.items()
        },
    )


def test_every_stream_is_compared_or_reported() -> None:
    from tendtree.episodes.replay import _compare_streams

    rec = _log_with(
        {
            "wrench": ([0.0, 0.1], [[1.0, 2.0], [3.0, 4.0]]),
            "ibvs": ([0.0], [[np.nan]]),
            "gone": ([0.0], [[1.0]]),
            "wide": ([0.0], [[1.0, 2.0]]),
            "empty": ([], np.zeros((0, 1))),
        }
    )
    rep = _log_with(
        {
            "wrench": ([0.0, 0.1], [[1.0, 2.0], [3.0, 4.5]]),
            "ibvs": ([0.0], [[0.0]]),
            "wide": ([0.0], [[1.0, 2.0, 3.0]]),
            "empty": ([], np.zeros((0, 1))),
        }
    )
    diffs: list[str] = []
    notes: list[str] = []
    dev = _compare_streams(rec, rep, 0.1, diffs, notes)
    assert dev == {"wrench": 0.5}
    assert "stream wrench: deviates by 0.5 > 0.1" in diffs
    assert "stream ibvs: non-finite samples differ (first at sample 0)" in diffs
    assert "stream gone: missing in the replay" in diffs
    assert "stream wide: 2 columns recorded, 3 replayed" in diffs
    assert notes == ["stream empty: not compared (no samples)"]
    for bad in (float("nan"), -1.0, float("inf")):
        with pytest.raises(ConfigError, match="stream_tol must be a finite number"):
            _compare_streams(rec, rep, bad, [], [])
