"""``tendtree bench --view-trial LABEL``: the chosen trial is served live (and only it), with
the episode logs of every trial kept when ``--log`` is given too."""

from __future__ import annotations

import functools
import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from _view_helpers import free_port, read_frames

pytest.importorskip("websockets.sync.client")


def test_the_chosen_bench_trial_is_served_live(tmp_path: Path) -> None:
    from tendtree.episodes.reader import find_episodes
    from tendtree.experiments.bench import run_bench
    from tendtree.sim.cell import SimCell
    from tendtree.sim.config import CameraConfig, CellConfig
    from tendtree.sim.oracle import oracle_skill
    from tendtree.skills import taught_skill
    from tendtree.view.bench_view import bench_trial_view

    cfg = CellConfig(camera=CameraConfig(width=160, height=120))
    skill = oracle_skill(SimCell(cfg))
    img = np.zeros((skill.intrinsics.height, skill.intrinsics.width, 3), np.uint8)
    skill_dir = taught_skill.save(skill, tmp_path / "skill", img, img)
    port = free_port()
    frames: list[dict[str, Any]] = []

    reader = threading.Thread(target=read_frames, args=(port, frames, 120.0), daemon=True)
    reader.start()
    results = [
        r
        for _, r in run_bench(
            str(skill_dir),
            cfg,
            insertions=["none"],
            groups=["perfect"],
            trials=1,
            workers=1,
            observe=functools.partial(
                bench_trial_view, "none-perfect-000", "127.0.0.1", port, str(tmp_path / "logs")
            ),
        )
    ]
    reader.join(30)
    assert [r.success for r in results] == [True]
    hello = next(m for m in frames if m["type"] == "hello" and m["nodes"])
    assert hello["title"] == "bench none-perfect-000"
    end = frames[-1]
    assert end["type"] == "end" and end["status"] == "SUCCESS"
    assert end["ticks"] == results[0].ticks  # the view saw every tick of the trial
    assert [p.name for p in find_episodes(tmp_path / "logs")] == ["0000-none-perfect-000"]


def test_the_other_trials_get_no_view(tmp_path: Path) -> None:
    from tendtree.experiments.bench import Task
    from tendtree.sim.config import CellConfig
    from tendtree.view.bench_view import bench_trial_view

    task = Task("none", "perfect", 3, CellConfig(), 10.0, "skill", "none-perfect-003")
    watch = bench_trial_view("none-perfect-000", "127.0.0.1", 0, None, task, "")
    assert watch.view is None and watch.log is None
    with bench_trial_view("none-perfect-000", "127.0.0.1", 0, str(tmp_path), task, "") as w:
        assert w.view is None and w.log is not None
    assert w.log.closed
