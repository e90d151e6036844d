"""An episode owns its blackboard namespace: no value, failure reason or record leaks from one
episode into the next, recovered failures are not the run's reason, and a leaf built with the
wrong namespace is refused when the tree is set up, before the robot moves."""

from __future__ import annotations

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from tendtree.behaviours import keys
from tendtree.behaviours.insert_spiral import InsertSpiral
from tendtree.behaviours.insert_taught_pose import InsertTaughtPose
from tendtree.behaviours.move_to_pose import MoveToPose
from tendtree.behaviours.namespace import tag_namespace, tree_namespace
from tendtree.behaviours.retreat import Retreat
from tendtree.behaviours.wiring import WiringError, key_uses
from tendtree.sim.cell import SimCell
from tendtree.sim.config import CellConfig
from tendtree.sim.oracle import oracle_skill
from tendtree.sim.sim_robot import SimRobot
from tendtree.skills.errors import TendtreeError
from tendtree.trees.runner import run_tree
from tendtree.trees.tending import tending_tree

NS = "/isolation"


@pytest.fixture(scope="module")
def skill():
    return oracle_skill(SimCell(CellConfig()))


@pytest.fixture
def robot():
    r = SimRobot(SimCell(CellConfig()))
    yield r
    r.close()


def _set(key: str, value) -> py_trees.behaviour.Behaviour:  # noqa: ANN001
    return py_trees.behaviours.SetBlackboardVariable(
        name=f"Set {key}", variable_name=f"{NS}/{key}", variable_value=value, overwrite=True
    )


def _far_insertion(robot: SimRobot, name: str = "Insert at taught pose") -> list:
    """An insertion whose pre-insertion pose is 10 cm away from the TCP: it fails at once."""
    far = robot.tcp_pose()
    far[2, 3] += 0.1
    return [
        _set(keys.PRE_INSERT, far),
        _set(keys.BASE_T_DFP, far),
        InsertTaughtPose(name=name, namespace=NS),
    ]


def _tree(name: str, children: list) -> py_trees.behaviour.Behaviour:
    return tag_namespace(py_trees.composites.Sequence(name, memory=True, children=children), NS)


def test_a_second_episode_in_the_same_namespace_sees_nothing_of_the_first(robot):
    first = run_tree(_tree("first", _far_insertion(robot)), robot, timeout_s=1.0)
    assert first.status is Status.FAILURE
    assert first.reason.startswith("Insert at taught pose: not at the pre-insertion pose")
    assert first.blackboard[keys.INSERTION]["leaf"] == "none"
    # the same namespace: a successful episode reports no reason and no insertion record
    second = run_tree(
        _tree("second", [Retreat(distance_m=0.01, namespace=NS)]), robot, timeout_s=5.0
    )
    assert second.success and second.reason == ""
    assert keys.INSERTION not in second.blackboard
    assert second.blackboard.get(keys.FAILURE_REASON, "") == ""
    # a failing third episode reports its own leaf, not the first one's
    third_leaf = MoveToPose(keys.BASE_T_DGP, name="Move to nowhere", namespace=NS)
    bad = np.eye(4)
    bad[:3, 3] = [5.0, 5.0, 5.0]  # out of reach
    third = run_tree(_tree("third", [_set(keys.BASE_T_DGP, bad), third_leaf]), robot, timeout_s=1.0)
    assert third.status is Status.FAILURE
    assert third.reason.startswith("Move to nowhere: target unreachable")
    assert keys.INSERTION not in third.blackboard


def test_a_recovered_failure_is_listed_apart_and_is_not_the_reason(robot):
    retry = py_trees.composites.Selector(
        "Insert or carry on",
        memory=True,
        children=[
            py_trees.composites.Sequence(
                "Try the taught pose", memory=True, children=_far_insertion(robot)
            ),
            py_trees.behaviours.Success(name="Carry on"),
        ],
    )
    res = run_tree(_tree("Recover", [retry]), robot, timeout_s=1.0)
    assert res.success and res.reason == ""
    assert len(res.recovered) == 1
    path, why = res.recovered[0]
    assert path == "Recover / Insert or carry on / Try the taught pose / Insert at taught pose"
    assert why.startswith("not at the pre-insertion pose")
    # a failure after the recovery is the run's reason; the recovered one stays listed apart
    later = MoveToPose(keys.BASE_T_DGP, name="Move to nowhere", namespace=NS)
    bad = np.eye(4)
    bad[:3, 3] = [5.0, 5.0, 5.0]
    retry2 = py_trees.composites.Selector(
        "Insert or carry on",
        memory=True,
        children=[
            py_trees.composites.Sequence(
                "Try the taught pose", memory=True, children=_far_insertion(robot)
            ),
            py_trees.behaviours.Success(name="Carry on"),
        ],
    )
    res2 = run_tree(
        _tree("Recover then fail", [retry2, _set(keys.BASE_T_DGP, bad), later]),
        robot,
        timeout_s=1.0,
    )
    assert res2.status is Status.FAILURE
    assert res2.reason.startswith("Move to nowhere: target unreachable")
    assert [p.rsplit(" / ", 1)[-1] for p, _ in res2.recovered] == ["Insert at taught pose"]


def test_a_leaf_built_without_the_trees_namespace_is_refused_before_the_robot_moves(skill, robot):
    tree = tending_tree(skill, InsertSpiral(), namespace="/cell1")  # the leaf: default namespace
    t0, q0 = robot.time, robot.joint_positions()
    with pytest.raises(TendtreeError, match="Insert with spiral search") as err:
        run_tree(tree, robot, timeout_s=60.0)
    assert "namespace='/cell1'" in str(err.value)
    assert robot.time == t0
    np.testing.assert_array_equal(robot.joint_positions(), q0)


def test_the_tree_carries_its_namespace_and_a_different_one_is_refused(skill, robot):
    tree = tending_tree(skill, "none", namespace="/cell1")
    assert tree_namespace(tree) == "/cell1"
    with pytest.raises(TendtreeError, match="leave namespace out"):
        run_tree(tree, robot, timeout_s=1.0, namespace="/other")


def test_a_key_nobody_writes_is_refused_at_set_up_naming_key_reader_and_writer(robot):
    # the writer exists under another namespace: the message names it and the fix
    writer = py_trees.behaviours.SetBlackboardVariable(
        name="Set grasp",
        variable_name="/elsewhere/base_T_dgp",
        variable_value=np.eye(4),
        overwrite=True,
    )
    reader = MoveToPose(keys.BASE_T_DGP, name="Approach", namespace=NS)
    tree = _tree("Wired wrong", [writer, reader])
    with pytest.raises(WiringError) as err:
        run_tree(tree, robot, timeout_s=1.0)
    msg = str(err.value)
    assert f"'Wired wrong / Approach' reads {NS}/base_T_dgp" in msg
    assert "'Set grasp' writes it as /elsewhere/base_T_dgp" in msg
    uses = {u.key: u for u in key_uses(tree)}
    assert uses[f"{NS}/base_T_dgp"].readers == ("Approach",)


def test_an_input_the_caller_set_is_kept_and_accepted(robot):
    py_trees.blackboard.Blackboard.set(f"{NS}/{keys.BASE_T_DGP}", robot.tcp_pose())
    tree = _tree("Caller input", [MoveToPose(keys.BASE_T_DGP, name="Stay", namespace=NS)])
    res = run_tree(tree, robot, timeout_s=2.0)
    assert res.success, res.reason
    assert keys.BASE_T_DGP in res.blackboard


def test_a_namespace_in_use_by_a_running_episode_is_refused(robot):
    inner_errors: list[str] = []

    def nested(_tree, r) -> None:  # noqa: ANN001
        try:
            run_tree(_tree_inner(), r, timeout_s=0.01)
        except TendtreeError as e:
            inner_errors.append(str(e))

    def _tree_inner() -> py_trees.behaviour.Behaviour:
        return tag_namespace(py_trees.behaviours.Success(name="inner"), NS + "/sub")

    outer = _tree("outer", [Retreat(distance_m=0.002, namespace=NS)])
    res = run_tree(outer, robot, timeout_s=2.0, post_tick=[nested])
    assert res.success
    assert inner_errors and "in use by another episode (/isolation)" in inner_errors[0]
