"""Episode logs: the format round trip, crash tolerance, version checks, value summaries."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import py_trees
import pytest
from py_trees.common import Access, Status

from tendtree.behaviours import keys
from tendtree.episodes.format import EVENTS_FILE, FORMAT_VERSION
from tendtree.episodes.reader import EpisodeLog, find_episodes
from tendtree.episodes.values import summarise
from tendtree.episodes.writer import EpisodeLogger, new_episode_dir
from tendtree.skills.errors import ArtefactError
from tendtree.trees.runner import run_tree

NS = "/eplog"
PERIOD = 0.002


class FakeRobot:
    """The parts of the Robot protocol the runner and the logger use; a known wrench signal."""

    def __init__(self) -> None:
        self.time = 0.0
        self.period = PERIOD

    def sync(self) -> None:
        self.time = round(self.time + PERIOD, 9)

    def stop(self) -> None:
        pass

    def wrench(self) -> np.ndarray:
        return np.array([1.0, 2.0, 3.0 + self.time, 0.1, 0.2, 0.3])

    def tcp_pose(self) -> np.ndarray:
        T = np.eye(4)
        T[:3, 3] = [0.4, 0.1, 0.3 - 0.01 * self.time]
        return T

    def joint_positions(self) -> np.ndarray:
        return np.full(6, self.time)


class Writer(py_trees.behaviour.Behaviour):
    """Runs ``n`` ticks writing a pose, a big array, a repeated value, IBVS errors and decisions."""

    def __init__(self, name: str, n: int) -> None:
        super().__init__(name=name)
        self.n = n
        self.bb = self.attach_blackboard_client(name=name, namespace=NS)
        for k in (keys.BASE_T_DFP, "big", "mode", keys.IBVS_ERROR_PX, keys.STEP_LOG):
            self.bb.register_key(k, access=Access.WRITE)
        self.count = 0

    def initialise(self) -> None:
        self.count = 0
        self.bb.set(keys.STEP_LOG, [])

    def update(self) -> Status:
        self.count += 1
        self.bb.set("mode", "searching")  # the same value every tick: counted, not written
        self.bb.set(keys.IBVS_ERROR_PX, 10.0 / self.count)
        if self.count % 10 == 0:
            steps = self.bb.get(keys.STEP_LOG)
            steps.append(
                {"t": 0.0, "state": np.arange(6.0), "action": self.count // 10 % 4, "alpha": 1.0}
            )
        if self.count == self.n:
            T = np.eye(4)
            T[:3, 3] = [0.45, 0.25, 0.06]
            self.bb.set(keys.BASE_T_DFP, T)
            self.bb.set("big", np.zeros((100, 3)))
            return Status.SUCCESS
        return Status.RUNNING


class Fails(py_trees.behaviour.Behaviour):
    def __init__(self) -> None:
        super().__init__(name="Fails")
        self.bb = self.attach_blackboard_client(name="Fails", namespace=NS)
        self.bb.register_key(keys.FAILURE_REASON, access=Access.WRITE)

    def update(self) -> Status:
        self.feedback_message = "nothing to grip"
        self.bb.set(keys.FAILURE_REASON, "Fails: nothing to grip")
        return Status.FAILURE


def make_tree(fail: bool = True) -> py_trees.behaviour.Behaviour:
    children = [Writer("Work", n=300)] + ([Fails()] if fail else [])
    return py_trees.composites.Sequence(name="Root", memory=True, children=children)


def record(tmp_path: Path, fail: bool = True, close: bool = True) -> tuple[Path, object]:
    path = tmp_path / "ep"
    log = EpisodeLogger(path, {"run": {"command": "unit", "seed": 3}}, namespace=NS, chunk_s=0.2)
    res = run_tree(
        make_tree(fail), FakeRobot(), timeout_s=5.0, namespace=NS, post_tick=[log.on_tick]
    )
    if close:
        log.close(res, metrics={"max_force_n": 3.5, "nan": float("nan")})
    return path, res


def test_round_trip(tmp_path: Path) -> None:
    path, res = record(tmp_path)
    ep = EpisodeLog.open(path)
    assert ep.header["version"] == FORMAT_VERSION and ep.run == {"command": "unit", "seed": 3}
    assert [n["name"] for n in ep.nodes] == ["Root", "Work", "Fails"]
    assert ep.nodes[1]["parent"] == 0 and ep.nodes[0]["memory"] is True
    # statuses: Root and Work start at tick 0, Work succeeds at tick 299 where Fails fails
    assert ep.transitions() == [
        (0, 0, "RUNNING"),
        (0, 1, "RUNNING"),
        (299, 0, "FAILURE"),
        (299, 1, "SUCCESS"),
        (299, 2, "FAILURE"),
    ]
    assert ep.outcome == "FAILURE" and ep.reason == "Fails: nothing to grip" == res.reason
    assert ep.ticks == 300 == res.ticks
    assert ep.duration_s == pytest.approx(299 * PERIOD)
    assert ep.failures == [
        {
            "type": "failure",
            "i": 299,
            "t": pytest.approx(299 * PERIOD),
            "node": 2,
            "name": "Fails",
            "message": "nothing to grip",
        }
    ]
    assert ep.end["metrics"] == {"max_force_n": 3.5, "nan": None}
    # blackboard: small arrays in full, big ones by shape, repeats counted
    (dfp,) = ep.bb_values(keys.BASE_T_DFP)
    assert dfp["client"] == "Work" and dfp["i"] == 299
    assert np.allclose(np.array(dfp["value"]["values"])[:3, 3], [0.45, 0.25, 0.06])
    (big,) = ep.bb_values("big")
    assert big["value"] == {"array": [100, 3], "dtype": "float64", "min": 0.0, "max": 0.0}
    assert len(ep.bb_values("mode")) == 1 and ep.end["bb_repeats"][f"{NS}/mode"] == 299
    # learned-leaf decisions, one per 10 ticks, state in full
    assert len(ep.steps) == 30
    assert ep.steps[0]["i"] == 9 and ep.steps[0]["record"]["state"] == [0, 1, 2, 3, 4, 5]
    assert [s["record"]["action"] for s in ep.steps[:4]] == [1, 2, 3, 0]
    # streams at 50 Hz on the robot clock (0.6 s: samples at 0, 0.02, ..., 0.58)
    w = ep.streams["wrench"]
    assert w.v.shape == (30, 6) and w.columns == ("fx", "fy", "fz", "tx", "ty", "tz")
    assert np.allclose(np.diff(w.t), 0.02)
    assert np.allclose(w.v[:, 2], 3.0 + w.t)
    assert np.allclose(ep.streams["tcp"].v[:, 2], 0.3 - 0.01 * ep.streams["tcp"].t)
    ibvs = ep.streams["ibvs_error_px"]
    assert len(ibvs.t) == 300 and ibvs.v[0, 0] == 10.0 and ibvs.v[-1, 0] == pytest.approx(10 / 300)
    assert len(ep.of_type("chunk")) >= 3 and not ep.truncated


def test_phases(tmp_path: Path) -> None:
    ep = EpisodeLog.open(record(tmp_path)[0])
    assert ep.intervals(0) == [
        ("Work", 0.0, pytest.approx(299 * PERIOD), "SUCCESS"),
        ("Fails", pytest.approx(299 * PERIOD), pytest.approx(299 * PERIOD), "FAILURE"),
    ]
    assert ep.node_path(2) == "Root > Fails"


def test_every_line_is_json_and_flushed_before_close(tmp_path: Path) -> None:
    """A run that dies before close leaves a readable, incomplete log (the crash case)."""
    path, _ = record(tmp_path, close=False)
    ep = EpisodeLog.open(path)
    assert ep.end is None and ep.outcome == "INCOMPLETE"
    assert ep.transitions()[-1] == (299, 2, "FAILURE")
    assert ep.ticks == 300
    # the chunks written so far hold the samples up to the last chunk boundary
    assert 0 < len(ep.streams["wrench"].t) < 30


def test_truncated_last_line_is_ignored(tmp_path: Path) -> None:
    path, _ = record(tmp_path)
    f = path / EVENTS_FILE
    data = f.read_bytes()
    cut = data[: data.rstrip(b"\n").rfind(b"\n") + 25]  # 24 bytes into the end record
    f.write_bytes(cut)
    ep = EpisodeLog.open(path)
    assert ep.truncated and ep.end is None and ep.outcome == "INCOMPLETE"
    assert ep.transitions()[-1] == (299, 2, "FAILURE")
    assert ep.reason == "Fails: nothing to grip"  # from the blackboard record


def test_corrupt_middle_line_is_refused(tmp_path: Path) -> None:
    path, _ = record(tmp_path)
    f = path / EVENTS_FILE
    lines = f.read_text().splitlines(keepends=True)
    lines[3] = lines[3][:10] + "\n"
    f.write_text("".join(lines))
    with pytest.raises(ArtefactError, match=r"episode.jsonl:4: corrupt record"):
        EpisodeLog.open(path)


def _with_header(path: Path, **changes: object) -> None:
    f = path / EVENTS_FILE
    lines = f.read_text().splitlines(keepends=True)
    header = json.loads(lines[0]) | changes
    lines[0] = json.dumps(header) + "\n"
    f.write_text("".join(lines))


def test_other_major_version_is_refused(tmp_path: Path) -> None:
    path, _ = record(tmp_path)
    _with_header(path, version="2.0")
    with pytest.raises(
        ArtefactError,
        match=r"version '2.0' is not supported; this tendtree "
        r"reads version 1.x",
    ):
        EpisodeLog.open(path)


def test_newer_minor_version_is_read(tmp_path: Path) -> None:
    path, _ = record(tmp_path)
    _with_header(path, version="1.7", new_field={"x": 1})
    with (path / EVENTS_FILE).open("a") as f:
        f.write(json.dumps({"type": "new_kind", "i": 3}) + "\n")
    ep = EpisodeLog.open(path)
    assert ep.outcome == "FAILURE" and ep.of_type("new_kind") == [{"type": "new_kind", "i": 3}]


def test_not_a_log_is_refused(tmp_path: Path) -> None:
    path, _ = record(tmp_path)
    _with_header(path, format="something.else")
    with pytest.raises(ArtefactError, match="not a tendtree episode log"):
        EpisodeLog.open(path)
    with pytest.raises(ArtefactError, match="no episode.jsonl"):
        EpisodeLog.open(tmp_path / "nowhere")


def test_chunks_hold_no_objects(tmp_path: Path) -> None:
    path, _ = record(tmp_path)
    for f in sorted(path.glob("streams-*.npz")):
        with np.load(f, allow_pickle=False) as z:
            assert all(z[k].dtype == np.float64 for k in z.files)


def test_episode_folders(tmp_path: Path) -> None:
    a = new_episode_dir(tmp_path / "log", "teach")
    b = new_episode_dir(tmp_path / "log", "tend")
    assert (a.name, b.name) == ("0000-teach", "0001-tend")
    for p in (a, b):
        EpisodeLogger(p, {"run": {}}).close()
    assert find_episodes(tmp_path / "log") == [a, b]
    assert find_episodes(b) == [b] and find_episodes(b / EVENTS_FILE) == [b]
    with pytest.raises(ArtefactError, match="no episode log here"):
        find_episodes(tmp_path)


@dataclass
class Photo:
    image: np.ndarray
    time: float


def test_summarise() -> None:
    assert summarise(np.float32(1.5)) == 1.5 and summarise(float("inf")) is None
    assert summarise(np.array([1, 2, 3])) == [1, 2, 3]
    assert summarise(Photo(np.zeros((4, 5, 3), np.uint8), 2.0)) == {
        "type": "Photo",
        "fields": {
            "image": {"array": [4, 5, 3], "dtype": "uint8", "min": 0.0, "max": 0.0},
            "time": 2.0,
        },
    }
    assert summarise(list(range(100))) == {"list": 100, "last": 99}
    assert summarise("x" * 1000).endswith("…") and len(summarise("x" * 1000)) == 301
    assert summarise(Status.SUCCESS) == "SUCCESS"


def test_post_tick_hooks_run_in_order_after_every_tick() -> None:
    seen: list[tuple[int, int]] = []
    root = py_trees.behaviours.TickCounter(
        name="three ticks", duration=2, completion_status=Status.SUCCESS
    )
    res = run_tree(
        root,
        FakeRobot(),
        timeout_s=1.0,
        namespace=NS,
        post_tick=[
            lambda t, r: seen.append((1, t.count)),
            lambda t, r: seen.append((2, t.count)),
        ],
    )
    assert res.success and res.ticks == 3
    assert seen == [(1, 0), (2, 0), (1, 1), (2, 1), (1, 2), (2, 2)]
