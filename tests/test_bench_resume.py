"""``tendtree bench`` interrupted by SIGINT mid-run and finished with ``--resume``: the same rows
as a run that was never interrupted, and no worker process left behind."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tendtree.cli.main import main
from tendtree.sim.cell import SimCell
from tendtree.sim.config import CellConfig
from tendtree.sim.oracle import oracle_skill
from tendtree.skills.taught_skill import save

TRIALS = 3


@pytest.fixture(scope="module")
def skill_dir(tmp_path_factory):
    skill = oracle_skill(SimCell(CellConfig()))
    img = np.full((skill.intrinsics.height, skill.intrinsics.width, 3), 128, np.uint8)
    return save(skill, tmp_path_factory.mktemp("skill") / "oracle", img, img)


def bench_args(skill_dir: Path, workers: int = 2) -> list[str]:
    return [
        "bench",
        "--skill",
        str(skill_dir),
        "--trials",
        str(TRIALS),
        "--insertion",
        "none",
        "--groups",
        "perfect",
        "--workers",
        str(workers),
    ]


def tendtree(*args: str, **kw) -> subprocess.Popen:
    env = dict(os.environ, MUJOCO_GL="egl")
    cmd = [sys.executable, "-m", "tendtree.cli.main", *args]
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, **kw)


def descendants(pid: int) -> set[int]:
    """Every process below ``pid`` (Linux /proc)."""
    out: set[int] = set()
    todo = [pid]
    while todo:
        p = todo.pop()
        try:
            kids = Path(f"/proc/{p}/task/{p}/children").read_text().split()
        except OSError:
            continue
        for k in map(int, kids):
            out.add(k)
            todo.append(k)
    return out


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def rows(out: Path) -> list[dict[str, str]]:
    with open(out / "trials.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_sigint_mid_bench_then_resume_gives_the_rows_of_an_uninterrupted_run(skill_dir, tmp_path):
    full, cut = tmp_path / "full", tmp_path / "cut"
    whole = tendtree(*bench_args(skill_dir, workers=1), "--out", str(full))

    part = tendtree(*bench_args(skill_dir), "--out", str(cut))
    jsonl = cut / "trials.jsonl"
    workers: set[int] = set()
    deadline = time.monotonic() + 300.0
    while time.monotonic() < deadline and part.poll() is None:
        workers |= descendants(part.pid)
        if jsonl.is_file() and jsonl.read_text().count("\n") >= 1:
            break
        time.sleep(0.05)
    assert part.poll() is None, part.communicate()
    workers |= descendants(part.pid)
    part.send_signal(signal.SIGINT)
    _, err = part.communicate(timeout=60)
    assert part.returncode == 130, err.decode()
    assert "interrupted" in err.decode()
    assert len(workers) >= 2  # the two workers (and multiprocessing's tracker) ran
    end = time.monotonic() + 15.0
    while any(alive(p) for p in workers) and time.monotonic() < end:
        time.sleep(0.1)
    assert not [p for p in workers if alive(p)], "a worker outlived the interrupted bench"
    finished = jsonl.read_text().splitlines()
    assert 1 <= len(finished) < TRIALS
    streamed = rows(cut)  # trials.csv grew with the rows too
    assert len(streamed) == len(finished)

    resumed = tendtree(*bench_args(skill_dir, workers=1), "--resume", str(cut))
    _, err = resumed.communicate(timeout=600)
    assert resumed.returncode == 0, err.decode()
    assert f"{len(finished)}/{TRIALS} trials finished before" in err.decode()
    _, err = whole.communicate(timeout=600)
    assert whole.returncode == 0, err.decode()

    assert rows(cut) == rows(full)
    assert (cut / "trials.jsonl").read_text() == (full / "trials.jsonl").read_text()
    assert (
        json.loads((cut / "bench.json").read_text())["rows"]
        == (json.loads((full / "bench.json").read_text())["rows"])
    )
    assert len(rows(full)) == TRIALS
    # the finished rows of the interrupted run were kept, not run again
    assert json.loads((cut / "bench.json").read_text())["finished_before"] == len(finished)
    assert json.loads((full / "bench.json").read_text())["finished_before"] == 0


def test_resume_with_other_options_is_refused_naming_them(skill_dir, tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "run.json").write_text(
        json.dumps({"format": "tendtree.trials", "command": "bench", "options": {"trials": 9}})
    )
    args = bench_args(skill_dir, workers=1)
    assert main([*args, "--resume", str(out)]) == 2
    err = capsys.readouterr().err
    assert "the run there was started with other options: trials 9 (now 3)" in err
    assert not (out / "trials.jsonl").exists()  # nothing was run or written
