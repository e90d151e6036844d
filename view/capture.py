"""The tick side of the live web view: a post-tick hook that turns ticks into frames for the page.

:class:`TickCapture` is a ``hook(tree, robot)`` for :func:`tendtree.trees.runner.run_tree`. It
must never make a tick wait for the page, so it only reads (the tree's statuses, the blackboard
writes, the robot's sensors), keeps the cheap per-tick work cheap, and hands a frame to a
bounded queue at most ``frame_hz`` times per wall-clock second. When the queue is full (a slow
or vanished browser) the frame is dropped and counted; the tick goes on. Each frame carries the
whole current state (every node's status, the blackboard as summarised so far), so a dropped
frame loses only stream samples, never the picture of the tree.

Serialising frames (JSON, JPEG) is the server's work, on its own thread.

The STOP button reaches the tree only through :meth:`TickCapture.request_stop`: the next tick's
hook raises :class:`~tendtree.trees.runner.StopRequested`, and the runner pre-empts the tree as
on a time-out (every running leaf stops its motion, then ``robot.stop()``). Nothing else here
commands the robot.
"""

from __future__ import annotations

import dataclasses
import queue
import threading
import time
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import py_trees
from py_trees.common import Status

from tendtree.behaviours import keys
from tendtree.episodes.values import summarise
from tendtree.skills.config_io import Config, field
from tendtree.trees.runner import StopRequested
from tendtree.trees.structure import tree_structure, walk
from tendtree.view.bb_tap import ActivityTap

#: Ticks between two looks of the view when nobody else drains the activity stream.
STRIDE = 10
#: One letter per status in a frame's status string.
STATUS_LETTER = {
    Status.INVALID: "I",
    Status.RUNNING: "R",
    Status.SUCCESS: "S",
    Status.FAILURE: "F",
}


@dataclass(frozen=True)
class CaptureConfig(Config):
    """How often the live view samples a run (display only: the run itself is unaffected)."""

    SECTION: ClassVar[str] = "view"

    frame_hz: float = field(
        15.0, "frames handed to the page per wall-clock second [Hz]", unit="Hz", bounds=(0.5, 60)
    )
    stream_hz: float = field(
        50.0, "sampling rate of wrench and holder force [Hz] (robot clock)", unit="Hz",
        bounds=(1.0, 500.0),
    )  # fmt: skip
    camera_hz: float = field(
        4.0, "eye-in-hand frames per wall-clock second [Hz] (0: none)", unit="Hz",
        bounds=(0.0, 30.0),
    )  # fmt: skip
    queue_size: int = field(32, "frames waiting for the server before one is dropped",
                            bounds=(1, 4096))  # fmt: skip


class TickCapture:
    """Post-tick hook of the live view; frames go to :attr:`frames` (a bounded queue).

    Args:
        config: sampling rates and queue size.
        clock: the wall clock used to pace frames [s] (``time.monotonic``).
    """

    def __init__(self, config: CaptureConfig | None = None, clock: Any = time.monotonic) -> None:
        self.config = config or CaptureConfig()
        self.frames: queue.Queue[dict[str, Any]] = queue.Queue(self.config.queue_size)
        self.nodes: list[dict[str, Any]] = []
        #: Frames dropped because the queue was full, and ticks seen.
        self.dropped = 0
        self.ticks = 0
        self._clock = clock
        self._stop_flag = False
        self._every_tick = True
        self._first_tick = 0
        self._stop_reason = ""
        self._root: py_trees.behaviour.Behaviour | None = None
        self._behaviours: list[py_trees.behaviour.Behaviour] = []
        self._tap = ActivityTap()
        self._pending: dict[str, tuple[str, str, Any, int, float]] = {}
        self._bb: dict[str, dict[str, Any]] = {}
        self._samples: dict[str, list[list[float]]] = {}
        self._next_sample_t: float | None = None
        self._next_frame = 0.0
        self._next_camera = 0.0
        self._steps_seen = 0
        self._step_key = ""
        self.tree_changed = threading.Event()
        #: Called (on the tick thread) after a frame was queued or the tree changed: the
        #: server's wake-up, so that it sleeps while there is nothing to send.
        self.on_frame: Any = None
        self._robot: Any = None

    # --- the hook ------------------------------------------------------------------------------
    def on_tick(self, tree: py_trees.trees.BehaviourTree, robot: Any) -> None:
        """Record the tick that has just run; hand a frame over when one is due.

        Most ticks return at once: the view looks at every :data:`STRIDE`-th tick (20 ms of
        robot time at 500 Hz: the wrench at 50 Hz, frames at most 50 per second), at a new
        tree's first 16 ticks, at once when STOP was pressed, and at every tick when someone
        else drains the blackboard's activity stream (the episode logger swaps its list each
        tick, so each list must be read before it is gone). A write is stamped with the tick the
        view saw it at: exact with a logger, else up to ``STRIDE - 1`` ticks late (the episode
        log has the exact tick).
        """
        i = self.ticks
        self.ticks = i + 1
        if i % STRIDE and not (self._every_tick or self._stop_flag) and tree.root is self._root:
            return
        t = float(robot.time)
        self._robot = robot
        if tree.root is not self._root:  # the first tick, or the next run through this view
            self.attach(tree.root)
        if i - self._first_tick < 16:
            self._every_tick = True  # until the tap knows whether a logger drains the stream
        elif self._every_tick and not self._tap.swapped:
            self._every_tick = False
        if self._tap.has_new():
            self._take_writes(i, t)
        if self._next_sample_t is None or t >= self._next_sample_t - 1e-9:
            self._next_sample_t = t + 1.0 / self.config.stream_hz
            self._sample(robot, t)
        if not i % STRIDE or self._stop_flag or i == self._first_tick:
            now = self._clock()
            if now >= self._next_frame:
                self._next_frame = now + 1.0 / self.config.frame_hz
                self.push(self._frame(robot, i, t, now))
        if self._stop_flag:
            raise StopRequested(self._stop_reason)

    def _take_writes(self, i: int, t: float) -> None:
        for w in self._tap.read():
            if w.key.endswith("/" + keys.IBVS_ERROR_PX) and isinstance(w.value, (int, float)):
                self._add_sample("ibvs_error_px", t, [float(w.value)])
            else:
                self._pending[w.key] = (w.op, w.client, w.value, i, t)

    def attach(self, root: py_trees.behaviour.Behaviour) -> None:
        """Take the tree's structure (done at a tree's first tick if not called before)."""
        self._root = root
        self._first_tick = self.ticks - 1 if self.ticks else 0
        self._behaviours = [n for _, _, n in walk(root)]
        self._bb = {}
        self._pending = {}
        self._samples = {}
        self._next_sample_t = None
        self._next_frame = 0.0  # the new tree's first tick is shown
        self._steps_seen = 0
        self._step_key = ""
        self.nodes = tree_structure(root)
        self.tree_changed.set()
        self._notify()

    def _notify(self) -> None:
        if self.on_frame is not None:
            self.on_frame()

    def close(self) -> None:
        """The run is over: stop following the blackboard (see :meth:`ActivityTap.close`)."""
        self._tap.close()

    # --- stop ----------------------------------------------------------------------------------
    def request_stop(self, reason: str = "STOP pressed in the web view") -> None:
        """Ask the runner to pre-empt the tree after the next tick (any thread)."""
        self._stop_reason = reason
        self._stop_flag = True  # read by the tick thread; a bool store is atomic

    @property
    def stop_requested(self) -> bool:
        return self._stop_flag

    def final_frame(self) -> dict[str, Any] | None:
        """A frame of the last tick, for the end of a run that finished by itself; None when the
        tree was pre-empted (its statuses are INVALID now: the last frame sent stands)."""
        if self._robot is None or not self._behaviours:
            return None
        if self._behaviours[0].status is Status.INVALID:
            return None
        return self._frame(self._robot, self.ticks - 1, float(self._robot.time), self._clock())

    # --- frames --------------------------------------------------------------------------------
    def push(self, frame: dict[str, Any]) -> bool:
        """Queue a frame without waiting; False (and counted) when the queue is full."""
        try:
            self.frames.put_nowait(frame)
        except queue.Full:
            self.dropped += 1
            return False
        self._notify()
        return True

    def push_final(self, frame: dict[str, Any]) -> None:
        """Queue a frame that must arrive (the end of the run): make room by dropping the oldest."""
        while True:
            try:
                self.frames.put_nowait(frame)
                self._notify()
                return
            except queue.Full:
                try:
                    self.frames.get_nowait()
                    self.dropped += 1
                except queue.Empty:
                    pass

    def _frame(self, robot: Any, i: int, t: float, now: float) -> dict[str, Any]:
        for key, (op, client, value, wi, wt) in self._pending.items():
            self._bb[key] = {
                "op": op,
                "client": client,
                "i": wi,
                "t": wt,
                "value": None if op == "UNSET" else summarise(value),
            }
        self._pending = {}
        self._read_steps(t)
        statuses = "".join(STATUS_LETTER[n.status] for n in self._behaviours)
        feedback = {
            str(k): str(n.feedback_message)
            for k, n in enumerate(self._behaviours)
            if n.feedback_message and n.status is not Status.INVALID
        }
        samples, self._samples = self._samples, {}
        frame: dict[str, Any] = {
            "type": "tick",
            "i": i,
            "t": t,
            "status": statuses,
            "feedback": feedback,
            "bb": dict(self._bb),
            "samples": samples,
            "dropped": self.dropped,
        }
        if self.config.camera_hz > 0 and now >= self._next_camera:
            self._next_camera = now + 1.0 / self.config.camera_hz
            image = latest_camera_frame(robot)
            if image is not None:
                frame["camera"] = image
        return frame

    def _sample(self, robot: Any, t: float) -> None:
        self._add_sample("wrench", t, np.asarray(robot.wrench(), float).tolist())
        cell = getattr(robot, "cell", None)
        holder = getattr(cell, "holder_wrench_filtered", None)
        if holder is not None:
            self._add_sample("holder_wrench", t, np.asarray(holder, float).tolist())

    def _add_sample(self, name: str, t: float, values: list[float]) -> None:
        self._samples.setdefault(name, []).append([t, *values])

    def _read_steps(self, t: float) -> None:
        """New decisions of a learned leaf (the blackboard's ``step_log``): state, action, α."""
        bb = py_trees.blackboard.Blackboard
        steps = bb.get(self._step_key) if self._step_key and bb.exists(self._step_key) else None
        if steps is None:
            suffix = "/" + keys.STEP_LOG
            self._step_key = next(
                (k for k in sorted(bb.keys()) if k.endswith(suffix) and bb.exists(k)), ""
            )
            steps = bb.get(self._step_key) if self._step_key else None
        if not isinstance(steps, (list, tuple)):
            return
        if len(steps) < self._steps_seen:  # a new list: a new episode of the leaf
            self._steps_seen = 0
        for rec in steps[self._steps_seen :]:
            self._samples.setdefault("step", []).append([t, summarise(_plain(rec))])
        self._steps_seen = len(steps)


def _plain(rec: Any) -> Any:
    if dataclasses.is_dataclass(rec) and not isinstance(rec, type):
        return dataclasses.asdict(rec)
    return rec


def latest_camera_frame(robot: Any) -> np.ndarray | None:
    """The eye-in-hand image the tree last took, without taking a new one.

    A simulated robot renders (and draws pixel noise) when asked for an image, so the view only
    reads the frame the tree itself took (``latest_camera_frame()``); a robot without that method
    (the UR backend, whose camera thread keeps the newest frame) is asked for ``camera_image()``,
    and a robot with no camera gives None.
    """
    latest = getattr(robot, "latest_camera_frame", None)
    if callable(latest):
        image = latest()
        return None if image is None else np.asarray(image)
    if not hasattr(robot, "cell") and callable(getattr(robot, "camera_image", None)):
        try:
            return np.asarray(robot.camera_image())
        except Exception:  # noqa: BLE001 - no camera, no frame yet: the page shows none
            return None
    return None
