"""``tendtree run FACTORY --ur F``: a user's tree driven through the real ur_rtde client against
the simulated controller; the robot ends where the tree put it and at rest, on success and on
failure."""

from __future__ import annotations

import json
import textwrap
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from _ursim_helpers import small_cell, ur_config

from tendtree.cli.main import main

pytest.importorskip("rtde_control")

FACTORIES = """
import py_trees
from tendtree.behaviours.namespace import tag_namespace
from tendtree.behaviours.retreat import Retreat


def lift(distance_mm: float) -> py_trees.behaviour.Behaviour:
    tree = py_trees.composites.Sequence(name="Lift", memory=True, children=[
        Retreat(distance_m=distance_mm / 1e3, namespace="/ur_user")])
    return tag_namespace(tree, "/ur_user")


def lift_then_fail() -> py_trees.behaviour.Behaviour:
    tree = py_trees.composites.Sequence(name="Lift then fail", memory=True, children=[
        Retreat(distance_m=0.01, namespace="/ur_user"),
        py_trees.behaviours.Failure(name="Give up")])
    return tag_namespace(tree, "/ur_user")
"""


@pytest.fixture(scope="module")
def ur_cell(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Path, object]]:
    from tendtree.sim.ursim.process import UrsimProcess

    tmp = tmp_path_factory.mktemp("run_ur")
    cfg, path = small_cell(tmp)
    (tmp / "user_ur_trees.py").write_text(textwrap.dedent(FACTORIES))
    with UrsimProcess(["--cell", str(path)]) as sim:
        ur = tmp / "ur.toml"
        ur.write_text(ur_config(cfg, sim.info, camera=False).to_toml())
        yield ur, sim


def _tcp_and_speed(ur: Path) -> tuple[np.ndarray, float]:
    from tendtree.skills.ur.config import URConfig
    from tendtree.skills.ur.robot import URRobot

    with URRobot(URConfig.load(ur)) as robot:
        return robot.tcp_pose(), float(np.abs(robot.joint_velocities()).max())


def test_run_ur_drives_a_users_tree_and_leaves_the_robot_still_where_it_put_it(
    ur_cell: tuple[Path, object], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    ur, _ = ur_cell
    monkeypatch.syspath_prepend(str(ur.parent))
    before, _ = _tcp_and_speed(ur)
    js = tmp_path / "run.json"
    argv = ["run", "user_ur_trees:lift", "--arg", "distance_mm=20", "--ur", str(ur)]
    assert main([*argv, "--json", str(js)]) == 0
    data = json.loads(js.read_text())
    assert data["success"] and data["status"] == "SUCCESS" and data["reason"] == ""
    assert data["ground_truth"] == {}  # a real robot has no simulator to judge by
    after, speed = _tcp_and_speed(ur)
    moved = after[:3, 3] - before[:3, 3]
    # Retreat backs the TCP off along its tool axis: 20 mm against the tool's z
    assert float(moved @ -before[:3, 2]) == pytest.approx(0.020, abs=1e-3)
    assert np.linalg.norm(moved + 0.020 * before[:3, 2]) < 1e-3
    assert speed < 1e-3


def test_run_ur_reports_a_failing_tree_and_the_robot_is_left_still(
    ur_cell: tuple[Path, object],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    ur, _ = ur_cell
    monkeypatch.syspath_prepend(str(ur.parent))
    before, _ = _tcp_and_speed(ur)
    assert main(["run", "user_ur_trees:lift_then_fail", "--ur", str(ur)]) == 1
    assert "FAILURE: Give up: failure" in capsys.readouterr().out
    after, speed = _tcp_and_speed(ur)
    assert float((after[:3, 3] - before[:3, 3]) @ -before[:3, 2]) == pytest.approx(0.010, abs=1e-3)
    assert speed < 1e-3
