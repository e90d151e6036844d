"""The force guard: pre-emption within one control period, and the tree backs off."""

from __future__ import annotations

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from tendtree.behaviours import keys
from tendtree.behaviours.force_guard import ForceGuard
from tendtree.behaviours.insert_taught_pose import InsertTaughtPose
from tendtree.behaviours.insertion import InsertionConfig
from tendtree.sim.cell import SimCell
from tendtree.sim.config import BaseErrorConfig, CellConfig
from tendtree.sim.oracle import oracle_skill
from tendtree.sim.sim_robot import SimRobot
from tendtree.skills.errors import ConfigError
from tendtree.trees.runner import run_tree
from tendtree.trees.tending import tending_tree

NS = "/guard"


class _Wrist:
    """Just enough robot for the guard: a settable wrench and a clock."""

    def __init__(self) -> None:
        self.w = np.zeros(6)
        self.time = 0.0

    def wrench(self) -> np.ndarray:
        return self.w.copy()


class _Motion(py_trees.behaviour.Behaviour):
    """A running child that records how it was terminated."""

    def __init__(self) -> None:
        super().__init__(name="motion")
        self.terminated: list[Status] = []

    def update(self) -> Status:
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        self.terminated.append(new_status)


def test_guard_preempts_in_the_tick_the_force_exceeds_the_limit():
    child = _Motion()
    guard = ForceGuard(child, limit_n=50.0, namespace=NS)
    wrist = _Wrist()
    guard.setup(robot=wrist)
    for _ in range(3):
        guard.tick_once()
        assert guard.status is Status.RUNNING and child.status is Status.RUNNING
    wrist.w[:3] = [30.0, 30.0, 30.0]  # |F| = 52 N
    wrist.time = 0.006
    guard.tick_once()
    assert guard.status is Status.FAILURE
    assert child.status is Status.INVALID and child.terminated == [Status.INVALID]
    bb = py_trees.blackboard.Blackboard
    assert "52.0 N exceeds the 50 N limit" in bb.get(f"{NS}/{keys.GUARD_TRIPPED}")
    assert bb.get(f"{NS}/{keys.FAILURE_REASON}").startswith("Force guard:")
    assert guard.tripped_at == 0.006


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_guard_trips_on_a_wrist_force_that_is_not_finite(bad):
    child = _Motion()
    guard = ForceGuard(child, limit_n=50.0, namespace=NS)
    wrist = _Wrist()
    guard.setup(robot=wrist)
    guard.tick_once()
    assert guard.status is Status.RUNNING
    wrist.w[1] = bad
    guard.tick_once()
    assert guard.status is Status.FAILURE and child.terminated == [Status.INVALID]
    reason = py_trees.blackboard.Blackboard.get(f"{NS}/{keys.GUARD_TRIPPED}")
    assert "not finite" in reason


def test_guard_rejects_a_non_positive_limit():
    with pytest.raises(ConfigError):
        ForceGuard(_Motion(), limit_n=0.0)


def test_forced_collision_trips_the_guard_and_the_robot_backs_off():
    """Pressing with 150 N on the holder's top face (holder 8 mm off): the guard stops the
    insertion at 50 N within the period, then the tree backs off holding the part."""
    cfg = CellConfig()
    skill = oracle_skill(SimCell(cfg))
    cell = SimCell(cfg.replace(base_error=BaseErrorConfig(offset_mm=(0.0, 8.0))))
    robot = SimRobot(cell)
    leaf = InsertTaughtPose(InsertionConfig(time_budget_s=20.0), press_force_n=150.0, namespace=NS)
    root = tending_tree(skill, leaf, namespace=NS, guard_limit_n=50.0)
    log: list[tuple[float, float, Status, float]] = []

    def on_tick(tree, r) -> None:  # noqa: ANN001
        # the wrench the guard read this tick: no sync between the tick and this callback
        log.append((r.time, float(np.linalg.norm(r.wrench()[:3])), leaf.status, r.tcp_pose()[2, 3]))

    res = run_tree(root, robot, timeout_s=60.0, namespace=NS, post_tick=[on_tick])
    assert not res.success
    assert res.reason.startswith("Force guard: |F| =")
    assert res.blackboard[keys.GUARD_TRIPPED]
    ins = res.blackboard[keys.INSERTION]
    assert ins["success"] is False and ins["reason"] == "pre-empted"
    k = next(i for i, row in enumerate(log) if row[1] > 50.0)
    assert log[k - 1][2] is Status.RUNNING  # inserting until the period before
    assert log[k][2] is Status.INVALID  # pre-empted in the tick that saw the force
    assert 50.0 < log[k][1] < 55.0  # caught while crossing the limit
    assert max(row[1] for row in log[k:]) < 60.0  # and the force did not keep growing
    z_trip = log[k][3]
    assert robot.tcp_pose()[2, 3] > z_trip + 0.045  # backed off ~5 cm along the tool
    assert robot.suction_sealed()  # with the part
    assert robot.fault().value == "none"
