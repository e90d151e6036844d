"""Watch a simulated episode: an offscreen MP4 (scene camera beside the eye-in-hand view) or the
interactive MuJoCo viewer.

Both are post-tick hooks ``on_tick(tree, robot)`` for :func:`~tendtree.trees.runner.run_tree`.
They only read the simulation (their own renderer, no camera noise drawn from the robot's
generator), so a recorded episode is the same as an unrecorded one. Frames are taken on the
robot clock.

    video = VideoRecorder("teach.mp4")
    run_tree(root, robot, timeout_s=60.0, post_tick=[video.on_tick])
    video.close()
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from tendtree.skills.errors import ConfigError

#: Scene cameras of the simulated cell.
SCENE_CAMERAS = ("overview", "side")
WRIST_CAMERA = "wrist_cam"


def _cell_of(robot: Any) -> Any:
    cell = getattr(robot, "cell", None)
    if cell is None or not hasattr(cell, "model"):
        raise ConfigError(
            f"--video and --viewer need the simulated cell (a SimRobot); got {type(robot).__name__}"
        )
    return cell


class VideoRecorder:
    """Writes an MP4 (OpenCV ``mp4v``): the scene camera on the left, the wrist camera on the
    right, with the robot time, the running leaf and the wrist force written on the frame.

    Args:
        path: the ``.mp4`` file.
        fps: frames per second of robot time (the video plays in real time).
        camera: the scene camera, one of :data:`SCENE_CAMERAS`.
        height: height of each view [px] (the width follows the camera's 4:3 aspect); at most
            480 (MuJoCo's default offscreen buffer).
    """

    def __init__(
        self, path: str | Path, *, fps: float = 30.0, camera: str = "overview", height: int = 360
    ) -> None:
        if camera not in SCENE_CAMERAS:
            raise ConfigError(f"--camera must be one of {', '.join(SCENE_CAMERAS)}, got {camera!r}")
        if not 48 <= height <= 480:
            raise ConfigError(f"video height must be in [48, 480] px, got {height}")
        if fps <= 0:
            raise ConfigError(f"video fps must be > 0, got {fps}")
        self.path = Path(path)
        self.fps = float(fps)
        self.camera = camera
        self.height = int(height) // 2 * 2
        self.width = int(round(self.height * 4 / 3)) // 2 * 2
        self.frames = 0
        self._writer: Any = None
        self._renderer: Any = None
        self._next_t: float | None = None
        self._tmp = self.path.with_name(self.path.stem + ".partial" + self.path.suffix)

    def on_tick(self, tree: Any, robot: Any) -> None:
        t = float(robot.time)
        if self._next_t is not None and t < self._next_t - 1e-9:
            return
        self._next_t = (self._next_t if self._next_t is not None else t) + 1.0 / self.fps
        self.write_frame(robot, running_leaves(tree))

    def write_frame(self, robot: Any, caption: str = "") -> None:
        """Render and append one frame now."""
        import cv2
        import mujoco

        cell = _cell_of(robot)
        if self._renderer is None:
            self._renderer = mujoco.Renderer(cell.model, self.height, self.width)
            self.path.parent.mkdir(parents=True, exist_ok=True)
            fourcc = cv2.VideoWriter.fourcc(*"mp4v")
            self._writer = cv2.VideoWriter(
                str(self._tmp), fourcc, self.fps, (2 * self.width, self.height)
            )
            if not self._writer.isOpened():
                raise ConfigError(f"cannot write {self.path} (OpenCV VideoWriter, mp4v)")
        views = []
        for cam in (self.camera, WRIST_CAMERA):
            self._renderer.update_scene(cell.data, camera=cam)
            views.append(self._renderer.render())
        frame = cv2.cvtColor(np.concatenate(views, axis=1), cv2.COLOR_RGB2BGR)
        f = float(np.linalg.norm(robot.wrench()[:3]))
        lines = [f"t = {robot.time:6.2f} s   |F| = {f:5.1f} N", caption[:56]]
        for k, line in enumerate(lines):
            _text(frame, line, 10, 22 + 22 * k)
        _text(frame, "eye-in-hand", self.width + 10, 22)
        self._writer.write(frame)
        self.frames += 1

    def close(self) -> Path | None:
        """Finish the file (renamed into place); returns its path, None if no frame was taken."""
        if self._writer is not None:
            self._writer.release()
            self._writer = None
            os.replace(self._tmp, self.path)
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        return self.path if self.frames else None


def running_leaves(tree: Any) -> str:
    """The names of the leaves running now, joined by " + " (a parallel runs several)."""
    if tree is None:
        return ""
    from py_trees.common import Status

    names = [n.name for n in tree.root.iterate() if not n.children and n.status is Status.RUNNING]
    return " + ".join(names)


def _text(frame: np.ndarray, line: str, x: int, y: int) -> None:
    import cv2

    cv2.putText(frame, line, (x, y), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(
        frame, line, (x, y), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (255, 255, 255), 1, cv2.LINE_AA
    )


def display_available() -> bool:
    """Whether a window can be opened (X11 or Wayland)."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


class Viewer:
    """The interactive MuJoCo viewer (``mujoco.viewer.launch_passive``) following the episode.

    The viewer shows the simulation at ``realtime`` times real time (pacing uses the wall clock;
    it is a display, outside the trees). Closing the window does not stop the episode.

    Raises:
        ConfigError: no display (DISPLAY and WAYLAND_DISPLAY unset), with what to use instead.
    """

    def __init__(self, *, realtime: float = 1.0, fps: float = 60.0) -> None:
        if not display_available():
            raise ConfigError(
                "--viewer needs a display, and none is available here (DISPLAY and "
                "WAYLAND_DISPLAY are unset); record the episode offscreen with "
                "--video F.mp4 instead"
            )
        self.realtime = realtime
        self.fps = fps
        self._handle: Any = None
        self._next_t: float | None = None
        self._wall0 = 0.0
        self._t0 = 0.0

    def on_tick(self, tree: Any, robot: Any) -> None:
        t = float(robot.time)
        if self._next_t is not None and t < self._next_t:
            return
        self._next_t = t + 1.0 / self.fps
        cell = _cell_of(robot)
        if self._handle is None:
            import mujoco.viewer

            self._handle = mujoco.viewer.launch_passive(cell.model, cell.data)
            self._wall0, self._t0 = time.monotonic(), t
        if not self._handle.is_running():
            return
        self._handle.sync()
        if self.realtime > 0:
            lag = (t - self._t0) / self.realtime - (time.monotonic() - self._wall0)
            if lag > 0:
                time.sleep(lag)

    def close(self) -> None:
        if self._handle is not None:
            self._handle.close()
            self._handle = None
