"""The Ray engine on a local Ray cluster (head started here on 127.0.0.1, stopped at the end):
the same rows as the local engine for the same seeds.

Slow: starting the head takes ~25 s and each Ray worker imports the simulator; the module took
116 s on this (shared, loaded) 2-core machine. Run with ``pytest -m slow tests/test_ray_engine.py``.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from _view_helpers import free_port

from tendtree.cli.main import main
from tendtree.sim.cell import SimCell
from tendtree.sim.config import CellConfig
from tendtree.sim.oracle import oracle_skill
from tendtree.skills.taught_skill import save

pytestmark = pytest.mark.slow


def ray_cli() -> str:
    exe = Path(sys.executable).with_name("ray")
    found = str(exe) if exe.is_file() else shutil.which("ray")
    assert found, "the ray command is not installed (pip install -e '.[dev]' installs it)"
    return found


@pytest.fixture(scope="module")
def ray_address(tmp_path_factory) -> Iterator[str]:
    """A one-node Ray cluster of 2 CPUs on 127.0.0.1 with its own auth token."""
    token = tmp_path_factory.mktemp("ray") / "auth_token"
    token.write_text(secrets.token_hex(32))
    saved = os.environ.get("RAY_AUTH_TOKEN_PATH")
    os.environ["RAY_AUTH_TOKEN_PATH"] = str(token)
    port = free_port()
    cmd = [
        ray_cli(),
        "start",
        "--head",
        "--node-ip-address",
        "127.0.0.1",
        "--port",
        str(port),
        "--num-cpus",
        "2",
        "--disable-usage-stats",
        "--include-dashboard=false",
    ]
    log = token.with_name("ray_start.log")
    # --block: the head's processes stay children of this one (not orphans), and stop with it
    with open(log, "w") as f:
        head = subprocess.Popen([*cmd, "--block"], stdout=f, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 300.0
        while "Ray runtime started" not in log.read_text():
            assert head.poll() is None, log.read_text()
            assert time.monotonic() < deadline, log.read_text()
            time.sleep(0.5)
        yield f"127.0.0.1:{port}"
    finally:
        with open(log, "a") as f:
            subprocess.run([ray_cli(), "stop", "--force"], stdout=f, stderr=f, timeout=120)
        head.terminate()
        try:
            head.wait(timeout=60)
        except subprocess.TimeoutExpired:
            head.kill()
            head.wait()
        if saved is None:
            os.environ.pop("RAY_AUTH_TOKEN_PATH", None)
        else:
            os.environ["RAY_AUTH_TOKEN_PATH"] = saved


@pytest.fixture(scope="module")
def skill_dir(tmp_path_factory) -> Path:
    skill = oracle_skill(SimCell(CellConfig()))
    img = np.full((skill.intrinsics.height, skill.intrinsics.width, 3), 128, np.uint8)
    return save(skill, tmp_path_factory.mktemp("skill") / "oracle", img, img)


def test_bench_on_ray_gives_the_rows_of_the_local_engine(ray_address, skill_dir, tmp_path):
    args = [
        "bench",
        "--skill",
        str(skill_dir),
        "--trials",
        "1",
        "--seed",
        "3",
        "--insertion",
        "none",
        "--groups",
        "perfect,uncertainty",
    ]
    assert main([*args, "--out", str(tmp_path / "local")]) == 0
    assert (
        main([*args, "--engine", "ray", "--address", ray_address, "--out", str(tmp_path / "ray")])
        == 0
    )
    for name in ("trials.csv", "trials.jsonl", "table.md"):
        assert (tmp_path / "ray" / name).read_text() == (tmp_path / "local" / name).read_text()
    assert len((tmp_path / "ray" / "trials.jsonl").read_text().splitlines()) == 2


def test_no_cluster_at_the_address_is_a_clear_error(skill_dir, tmp_path, capsys):
    addr = f"127.0.0.1:{free_port()}"
    out = tmp_path / "out"
    args = ["bench", "--skill", str(skill_dir), "--trials", "1", "--insertion", "none"]
    args += ["--groups", "perfect", "--out", str(out)]
    assert main([*args, "--engine", "ray", "--address", addr]) == 2
    assert f"no Ray cluster at {addr}" in capsys.readouterr().err
    assert not out.exists()  # refused before anything was written


def test_a_two_seed_training_sweep_on_ray_gives_the_rows_of_the_local_engine(ray_address, tmp_path):
    args = ["train", "--seeds", "0-1", "--episodes", "2", "--eval", "1"]
    assert main([*args, "--out", str(tmp_path / "local")]) == 0
    assert (
        main([*args, "--engine", "ray", "--address", ray_address, "--out", str(tmp_path / "ray")])
        == 0
    )
    local = json.loads((tmp_path / "local" / "sweep.json").read_text())
    ray = json.loads((tmp_path / "ray" / "sweep.json").read_text())
    assert [r["key"] for r in ray["rows"]] == ["default/seed=0", "default/seed=1"]
    assert ray["rows"] == local["rows"]
    assert ray["summary"] == local["summary"]
    for name in ("trials.jsonl", "curves.json", "summary.md"):
        assert (tmp_path / "ray" / name).read_text() == (tmp_path / "local" / name).read_text()


class DieOnce:
    """A trial whose Ray worker dies the first time (a marker file says it did)."""

    def prepare(self, context: dict) -> None:
        return None

    def __call__(self, prepared: None, spec: dict) -> dict:
        marker = Path(spec["marker"])
        if not marker.exists():
            marker.write_text("died")
            os._exit(3)
        return {"key": spec["key"], "pid": os.getpid()}


def test_a_ray_worker_that_dies_is_retried_and_one_that_keeps_dying_is_an_error_row(
    ray_address, tmp_path
):
    import ray.cloudpickle

    from tendtree.experiments.engine import run_trials
    from tendtree.experiments.ray_engine import RayEngine

    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])  # workers lack tests/
    try:
        once = [{"key": "a", "marker": str(tmp_path / "a")}]
        rows = dict(run_trials(DieOnce(), {}, once, RayEngine(ray_address)))
        assert rows[0]["key"] == "a" and (tmp_path / "a").read_text() == "died"
        never = [{"key": "b", "marker": str(tmp_path / "b")}]
        rows = dict(run_trials(DieOnce(), {}, never, RayEngine(ray_address), attempts=1))
    finally:
        ray.cloudpickle.unregister_pickle_by_value(sys.modules[__name__])
    assert rows[0]["key"] == "b"
    assert rows[0]["error"].startswith("failed 1 time(s); last: ")
    assert "Worker" in rows[0]["error"] or "died" in rows[0]["error"]
