"""``--log DIR``, ``--video F.mp4`` and ``--viewer`` for the commands that run a tree.

One call wires all three into a command; they reach the episode as post-tick hooks::

    add_observe_args(parser)                                   # in register()
    with observe(args, teach_run_spec(cfg, ...), "teach") as obs:   # in run()
        res = teach_in_sim(cfg, post_tick=[progress_tick, *obs.hooks])
        obs.close(res.run, res.metrics)

Leaving the ``with`` block without :meth:`Observers.close` (an exception, Ctrl-C) still ends the
log (status ABORTED) and finishes the video. :func:`bench_trial_log` is the observer of one
bench trial (``tendtree bench --log DIR``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from tendtree.episodes.replay import policy_run_options, tend_run_spec
from tendtree.episodes.video import SCENE_CAMERAS, VideoRecorder, Viewer
from tendtree.episodes.writer import EpisodeLogger, new_episode_dir
from tendtree.experiments.bench import Task
from tendtree.trees.runner import TickHook


def add_observe_args(p: Any) -> None:
    """``--log DIR``, ``--video F``, ``--video-camera NAME`` and ``--viewer``."""
    p.add_argument(
        "--log",
        metavar="DIR",
        help="write an episode log into DIR (read it with 'tendtree log summary DIR')",
    )
    p.add_argument(
        "--video",
        metavar="F.mp4",
        help="record the episode offscreen: scene camera beside the eye-in-hand view",
    )
    p.add_argument(
        "--video-camera", choices=SCENE_CAMERAS, default="overview", help="scene camera of --video"
    )
    p.add_argument(
        "--viewer",
        action="store_true",
        help="watch in the interactive MuJoCo viewer (needs a display)",
    )


class Observers:
    """The episode log, video and viewer asked for on the command line (each optional).

    Args:
        run: the run specification for the log header (see :mod:`tendtree.episodes.replay`).
        label: the episode folder's label (``NNNN-<label>``).
        log_dir: folder for the episode log, or None.
        video: MP4 path, or None.
        viewer: open the MuJoCo viewer.
        camera: the scene camera of the video.
        namespace: the episode's blackboard namespace.
    """

    def __init__(
        self,
        run: dict[str, Any],
        label: str,
        *,
        log_dir: str | Path | None = None,
        video: str | Path | None = None,
        viewer: bool = False,
        camera: str = "overview",
        namespace: str = "/tendtree",
    ) -> None:
        self.viewer = Viewer() if viewer else None  # fails first: no display
        self.video = VideoRecorder(video, camera=camera) if video else None
        self.log: EpisodeLogger | None = None
        if log_dir:
            self.log = EpisodeLogger(
                new_episode_dir(log_dir, label), {"run": run}, namespace=namespace
            )
        #: The post-tick hooks of the observers asked for (log, video, viewer).
        self.hooks: list[TickHook] = [
            o.on_tick for o in (self.log, self.video, self.viewer) if o is not None
        ]
        self._closed = False

    @property
    def episode_dir(self) -> Path | None:
        return self.log.path if self.log else None

    def close(
        self, result: Any = None, metrics: dict[str, Any] | None = None, error: str | None = None
    ) -> None:
        """End the log with ``result`` (a RunResult), finish the video, close the viewer."""
        if self._closed:
            return
        self._closed = True
        if self.log is not None:
            self.log.close(result, metrics, error=error)
            print(f"episode log: {self.log.path}", file=sys.stderr)
        if self.video is not None:
            path = self.video.close()
            print(
                f"video: {path} ({self.video.frames} frames)"
                if path
                else "video: no frame recorded",
                file=sys.stderr,
            )
        if self.viewer is not None:
            self.viewer.close()

    def __enter__(self) -> Observers:
        return self

    def __exit__(self, exc_type: Any, exc: BaseException | None, tb: Any) -> None:
        self.close(None, error=f"{exc_type.__name__}: {exc}" if exc_type else "not closed")


def observe(
    args: argparse.Namespace, run: dict[str, Any], label: str, namespace: str = "/tendtree"
) -> Observers:
    """The observers of a command's ``--log/--video/--viewer`` arguments."""
    return Observers(
        run,
        label,
        log_dir=getattr(args, "log", None),
        video=getattr(args, "video", None),
        viewer=getattr(args, "viewer", False),
        camera=getattr(args, "video_camera", "overview"),
        namespace=namespace,
    )


def bench_trial_log(log_dir: str, task: Task, skill_dir: str) -> EpisodeLogger:
    """The episode log of one bench trial, ``log_dir/NNNN-<label>``, replayable by
    ``tendtree log replay`` (an observer factory of :func:`tendtree.experiments.bench.run_bench`,
    bound to ``log_dir`` with ``functools.partial``)."""
    spec = tend_run_spec(
        task.cell,
        skill_dir,
        insertion=task.insertion,
        timeout_s=task.timeout_s,
        namespace=task.namespace,
        **policy_run_options(task.policy),
    )
    return EpisodeLogger(
        new_episode_dir(log_dir, task.label),
        {
            "run": spec,
            "bench": {"teaching": task.teaching, "group": task.group, "index": task.index},
        },
        namespace=task.namespace,
    )
