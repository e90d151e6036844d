"""RRRLInsert in a tree on the simulated cell, with the shipped policy."""

from __future__ import annotations

import numpy as np
import py_trees
import pytest
from _rrrl_helpers import start_above_dfp
from py_trees.common import Status

from tendtree.behaviours import keys
from tendtree.behaviours.rrrl_insert import FORCE_LIMIT_N, RRRLInsert
from tendtree.behaviours.wiring import WiringError
from tendtree.sim.insertion_env import InsertionEnv
from tendtree.skills.errors import ConfigError
from tendtree.skills.rrrl.insertion import RRRLConfig
from tendtree.skills.rrrl.shipped import default_policy_file
from tendtree.trees.runner import run_tree

NS = "/test_rrrl"


def _start(offset_m: tuple[float, float]) -> InsertionEnv:
    """The robot holding the part above the believed DFP, the bore δP away; keys set."""
    return start_above_dfp(offset_m, NS)


def _tree() -> tuple[py_trees.composites.Sequence, RRRLInsert]:
    leaf = RRRLInsert(namespace=NS)
    root = py_trees.composites.Sequence("tend", memory=True, children=[leaf])
    return root, leaf


def test_shipped_policy_seats_the_part_from_3_mm():
    assert default_policy_file().is_file()
    env = _start((0.003 * np.cos(2.0), 0.003 * np.sin(2.0)))
    root, _ = _tree()
    result = run_tree(root, env.robot, timeout_s=8.0, namespace=NS)
    assert result.success, result.reason
    ins = result.blackboard[keys.INSERTION]
    assert ins["success"] and ins["reason"] == "" and ins["leaf"] == "rrrl"
    assert ins["depth_m"] >= 0.8 * 0.020
    assert env.robot.cell.seated_depth() > 0.012  # the part itself is deep in the bore
    assert env.robot.cell.max_holder_force <= FORCE_LIMIT_N + 1.0  # the leaf's force ceiling
    assert ins["capped_decisions"] <= ins["decisions"]
    # the breakers' counts: relief and tabu act on RL decisions, a turn follows each exit
    assert 0 <= ins["relieved_decisions"] <= ins["rl_decisions"] <= ins["decisions"]
    assert 0 <= ins["tabu_overrides"] <= ins["rl_decisions"]
    assert 0 <= ins["exit_turns"] <= ins["decisions"] - ins["rl_decisions"]
    log = result.blackboard[keys.STEP_LOG]
    assert 1 <= len(log) == ins["decisions"] <= 50
    assert {"state", "action", "alpha", "wrench", "time_s"} <= set(log[0])
    assert log[0]["alpha"] == 1 and 0.0 < log[0]["time_s"] < 0.5  # after the approach
    assert [r["k"] for r in log] == list(range(1, len(log) + 1))
    times = np.array([r["time_s"] for r in log])
    np.testing.assert_allclose(np.diff(times), 0.1, atol=1e-9)  # 10 Hz on the robot clock
    assert ins["time_s"] <= log[0]["time_s"] + len(log) * 0.1 + 1e-9  # approach + decisions


def test_preemption_stops_force_mode_and_records_the_result():
    env = _start((0.003, 0.0))
    robot = env.robot
    root, leaf = _tree()
    tree = py_trees.trees.BehaviourTree(root)
    tree.setup(robot=robot)
    for _ in range(1000):  # the approach, then until the second action (force mode) runs
        tree.tick()
        robot.sync()
        if len(leaf.bb.get(keys.STEP_LOG)) == 2:
            break
    assert leaf.status is Status.RUNNING
    assert len(leaf.bb.get(keys.STEP_LOG)) == 2 and leaf.bb.get(keys.STEP_LOG)[1]["alpha"] == 1
    root.stop(Status.INVALID)
    z0 = robot.tcp_pose()[:3, 3]
    for _ in range(150):
        robot.sync()
    # in force mode the TCP would keep moving at up to 20 mm/s: it holds still instead
    assert np.linalg.norm(robot.tcp_pose()[:3, 3] - z0) < 2e-4
    ins = leaf.bb.get(keys.INSERTION)
    assert not ins["success"] and ins["reason"] == "pre-empted"


def test_a_config_that_does_not_match_the_policy_is_refused_at_setup():
    env = _start((0.0, 0.0))
    leaf = RRRLInsert(namespace=NS, rrrl=RRRLConfig(radius_d_m=0.008))
    with pytest.raises(ConfigError, match="radius_d_m"):
        leaf.setup(robot=env.robot)


def test_missing_keys_are_refused_at_set_up_naming_the_key():
    env = InsertionEnv()
    env.reset(seed=0)
    env.controller.stop(env.robot)
    root, _ = _tree()
    t0 = env.robot.time
    with pytest.raises(WiringError, match=f"reads {NS}/base_T_pre_insert, which nothing writes"):
        run_tree(root, env.robot, timeout_s=1.0, namespace=NS)
    assert env.robot.time == t0  # refused before the first tick
