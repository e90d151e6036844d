"""The live view's tick side: frames never make a tick wait, the blackboard tap misses no write
whichever side of the episode logger it runs, and STOP pre-empts the tree as a time-out does."""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import py_trees
import pytest
from py_trees.common import Access, Status

from tendtree.episodes.reader import EpisodeLog
from tendtree.episodes.writer import EpisodeLogger
from tendtree.trees.runner import StopRequested, run_tree
from tendtree.view.capture import CaptureConfig, TickCapture, latest_camera_frame

NS = "/viewcap"
PERIOD = 0.002


class MovingRobot:
    """The parts of the Robot protocol the runner and the capture use; knows if it moves."""

    def __init__(self) -> None:
        self.time = 0.0
        self.period = PERIOD
        self.velocity = 0.0
        self.stops = 0

    def sync(self) -> None:
        self.time = round(self.time + PERIOD, 9)

    def stop(self) -> None:
        self.velocity = 0.0
        self.stops += 1

    def wrench(self) -> np.ndarray:
        return np.array([0.0, 0.0, 1.0 + self.time, 0.0, 0.0, 0.0])

    def tcp_pose(self) -> np.ndarray:
        return np.eye(4)

    def joint_positions(self) -> np.ndarray:
        return np.zeros(6)


class Move(py_trees.behaviour.Behaviour):
    """Starts a motion and runs forever; stops its motion in terminate (the leaf contract)."""

    def __init__(self) -> None:
        super().__init__(name="Move")
        self.bb = self.attach_blackboard_client(name="Move", namespace=NS)
        self.bb.register_key("count", access=Access.WRITE)
        self.bb.register_key("mode", access=Access.WRITE)
        self.bb.register_key("once", access=Access.WRITE)
        self.robot: MovingRobot | None = None
        self.terminated: list[Status] = []
        self.count = 0

    def setup(self, **kwargs: object) -> None:
        self.robot = kwargs["robot"]  # type: ignore[assignment]

    def initialise(self) -> None:
        assert self.robot is not None
        self.robot.velocity = 0.1
        self.count = 0

    def update(self) -> Status:
        self.count += 1
        self.bb.set("count", self.count)
        self.bb.set("mode", "moving" if self.count < 5 else "still moving")
        if self.count == 23:  # a write in a tick the view need not look at without a logger
            self.bb.set("once", "at tick 22")
        self.feedback_message = f"tick {self.count}"
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        self.terminated.append(new_status)
        if self.robot is not None:
            self.robot.velocity = 0.0


def tree() -> tuple[py_trees.behaviour.Behaviour, Move]:
    move = Move()
    root = py_trees.composites.Sequence(
        name="Root", memory=True, children=[py_trees.behaviours.Success(name="Ready"), move]
    )
    return root, move


class StepClock:
    """A wall clock that advances by ``step`` seconds each time it is read."""

    def __init__(self, step: float) -> None:
        self.now = 0.0
        self.step = step

    def __call__(self) -> float:
        self.now += self.step
        return self.now


def test_stop_pre_empts_the_tree_as_a_time_out_and_the_robot_stops() -> None:
    root, move = tree()
    robot = MovingRobot()
    cap = TickCapture()
    seen: list[int] = []

    def press_stop_at_tick_50(t: py_trees.trees.BehaviourTree, r: object) -> None:
        seen.append(cap.ticks)
        if cap.ticks == 50:
            threading.Thread(target=cap.request_stop, args=("test",)).start()

    res = run_tree(
        root, robot, timeout_s=10.0, namespace=NS, post_tick=[cap.on_tick, press_stop_at_tick_50]
    )
    assert res.status is Status.FAILURE
    assert res.reason == "stopped: test"
    assert 51 <= res.ticks <= 53  # the stop lands on the next tick or the one after
    assert move.terminated == [Status.INVALID]  # the running leaf stopped its motion
    assert robot.velocity == 0.0 and robot.stops == 1
    assert root.status is Status.INVALID
    assert seen[-1] == res.ticks  # the other hooks saw the stopping tick


def test_a_stop_from_a_hook_lets_every_hook_see_that_tick() -> None:
    root, _ = tree()
    seen: list[str] = []

    def stopper(t: py_trees.trees.BehaviourTree, r: object) -> None:
        seen.append("stopper")
        raise StopRequested("enough")

    res = run_tree(
        root,
        MovingRobot(),
        timeout_s=10.0,
        namespace=NS,
        post_tick=[stopper, lambda t, r: seen.append("after")],
    )
    assert res.ticks == 1 and res.reason == "stopped: enough"
    assert seen == ["stopper", "after"]


def test_a_full_queue_drops_frames_and_never_a_tick() -> None:
    root, move = tree()
    cap = TickCapture(CaptureConfig(queue_size=3, frame_hz=10.0), clock=StepClock(1.0))
    res = run_tree(root, MovingRobot(), timeout_s=0.4, namespace=NS, post_tick=[cap.on_tick])
    assert res.ticks == 201 and cap.ticks == 201  # every tick ran: nobody read the frames
    assert move.count == 201  # Ready succeeds and Move runs in the first tick
    assert cap.frames.qsize() == 3
    assert cap.dropped == 21 - 3  # a frame due at every look at the wall clock (10th tick)
    first = cap.frames.get_nowait()
    assert first["i"] == 0 and first["status"] == "RSR"  # Root, Ready, Move


def test_frames_carry_the_whole_state_so_a_dropped_frame_loses_no_status() -> None:
    root, move = tree()
    clock = StepClock(1 / 16)  # read at every look: a frame every 4th look at 4 Hz
    cap = TickCapture(CaptureConfig(queue_size=1000, frame_hz=4.0), clock=clock)
    run_tree(root, MovingRobot(), timeout_s=0.2, namespace=NS, post_tick=[cap.on_tick])
    frames = [cap.frames.get_nowait() for _ in range(cap.frames.qsize())]
    assert [f["i"] for f in frames] == [0, 40, 80]
    last = frames[-1]
    assert last["status"] == "RSR"
    assert last["feedback"] == {"1": "success", "2": f"tick {last['i'] + 1}"}
    assert last["bb"][f"{NS}/count"]["value"] == last["i"] + 1
    assert last["bb"][f"{NS}/count"]["client"] == "Move"
    assert last["bb"][f"{NS}/mode"]["value"] == "still moving"
    assert last["bb"][f"{NS}/mode"]["i"] == last["i"]  # written again every tick
    wrench = [s for f in frames for s in f["samples"]["wrench"]]
    assert len(wrench) == 9  # 50 Hz of robot time up to the last frame (tick 80, 0.16 s)
    assert wrench[1][0] == pytest.approx(0.02) and wrench[1][3] == pytest.approx(1.02)


@pytest.mark.parametrize("view_first", [True, False])
def test_the_blackboard_tap_and_the_logger_both_see_every_write(
    tmp_path: Path, view_first: bool
) -> None:
    def run(hooks: list) -> None:
        root, _ = tree()
        run_tree(root, MovingRobot(), timeout_s=0.07, namespace=NS, post_tick=hooks)

    alone = EpisodeLogger(tmp_path / "alone", namespace=NS)
    run([alone.on_tick])
    alone.close()
    py_trees.blackboard.Blackboard.clear()
    logger = EpisodeLogger(tmp_path / "both", namespace=NS)
    cap = TickCapture(CaptureConfig(queue_size=1000), clock=StepClock(1.0))
    run([cap.on_tick, logger.on_tick] if view_first else [logger.on_tick, cap.on_tick])
    logger.close()

    def bb(path: Path) -> list[tuple]:
        return [(r["i"], r["key"], r["value"]) for r in EpisodeLog.open(path).of_type("bb")]

    assert bb(tmp_path / "both") == bb(tmp_path / "alone")
    frames = [cap.frames.get_nowait() for _ in range(cap.frames.qsize())]
    counts = [f["bb"][f"{NS}/count"]["value"] for f in frames if f"{NS}/count" in f["bb"]]
    assert counts == [1, 11, 21, 31]  # the write of each frame's own tick (every 10th)
    once = frames[-1]["bb"][f"{NS}/once"]
    assert (once["value"], once["i"], once["client"]) == ("at tick 22", 22, "Move")  # exact


def test_without_a_logger_the_view_looks_at_every_10th_tick_and_misses_no_write() -> None:
    root, _ = tree()
    cap = TickCapture(CaptureConfig(queue_size=1000), clock=StepClock(1.0))
    run_tree(root, MovingRobot(), timeout_s=2.0, namespace=NS, post_tick=[cap.on_tick])
    stream = py_trees.blackboard.Blackboard.activity_stream
    assert stream is not None and len(stream.data) < 5000  # 1000 ticks of reads and writes
    frames = [cap.frames.get_nowait() for _ in range(cap.frames.qsize())]
    assert [f["i"] for f in frames] == list(range(0, 1001, 10))
    once = next(f["bb"][f"{NS}/once"] for f in frames if f"{NS}/once" in f["bb"])
    assert (once["value"], once["i"]) == ("at tick 22", 30)  # seen at the next look


def test_latest_camera_frame_never_takes_a_new_image() -> None:
    class Camera:
        calls = 0

        def camera_image(self) -> np.ndarray:
            self.calls += 1
            return np.zeros((4, 4, 3), np.uint8)

    class SimLike(Camera):
        cell = object()

    ur = Camera()
    assert latest_camera_frame(ur) is not None and ur.calls == 1  # a camera thread's newest
    sim = SimLike()
    assert latest_camera_frame(sim) is None and sim.calls == 0  # rendering would change the run


def test_one_capture_follows_one_run_after_another() -> None:
    cap = TickCapture(CaptureConfig(queue_size=1000), clock=StepClock(1.0))
    root, _ = tree()
    run_tree(root, MovingRobot(), timeout_s=0.01, namespace=NS, post_tick=[cap.on_tick])
    assert [n["name"] for n in cap.nodes] == ["Root", "Ready", "Move"]
    cap.tree_changed.clear()
    other = py_trees.composites.Selector(
        name="Other", memory=False, children=[py_trees.behaviours.Failure(name="Nope")]
    )
    run_tree(other, MovingRobot(), timeout_s=0.01, namespace=NS, post_tick=[cap.on_tick])
    assert cap.tree_changed.is_set()
    assert [n["name"] for n in cap.nodes] == ["Other", "Nope"]
    frames = [cap.frames.get_nowait() for _ in range(cap.frames.qsize())]
    assert [f["i"] for f in frames] == [0, 6]  # the first run's first tick, the next run's
    assert frames[-1]["status"] == "FF" and frames[-1]["bb"] == {}  # the new run's own state
    assert frames[-1]["samples"]["wrench"][0][0] == 0.0  # its robot clock starts again


def test_the_view_leaves_the_activity_stream_as_it_found_it() -> None:
    from tendtree.view.live import LiveView

    bb = py_trees.blackboard.Blackboard
    off = LiveView("off", enabled=False)
    assert off.hooks == [] and bb.activity_stream is None  # no --view: nothing recorded
    view = LiveView("on", port=0, quiet=True)
    assert bb.activity_stream is not None
    root, _ = tree()
    run_tree(root, MovingRobot(), timeout_s=0.05, namespace=NS, post_tick=view.hooks)
    view.close()
    assert bb.activity_stream is None  # later runs keep no record of every access
    bb.enable_activity_stream(100)  # someone else's (an episode logger's): left on
    view = LiveView("on", port=0, quiet=True)
    view.close()
    assert bb.activity_stream is not None
