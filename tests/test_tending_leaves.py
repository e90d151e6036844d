"""Tending leaves in the simulated cell: pick, replay (limits, end pose, Q_c), spiral geometry."""

from __future__ import annotations

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from tendtree.behaviours import keys
from tendtree.behaviours.insert_spiral import InsertSpiral
from tendtree.behaviours.insertion import InsertionConfig
from tendtree.behaviours.move_to_pose import MoveToPose
from tendtree.behaviours.pick import Pick, PickConfig
from tendtree.behaviours.replay_trajectory import ReplayConfig, ReplayTrajectory
from tendtree.sim.cell import SimCell
from tendtree.sim.config import CellConfig
from tendtree.sim.oracle import oracle_skill
from tendtree.sim.scenarios import carry_above_holder, grasp_part
from tendtree.sim.sim_robot import SimRobot
from tendtree.skills.spiral import SpiralConfig
from tendtree.skills.transforms import inv_T, make_T
from tendtree.trees.runner import run_tree

NS = "/test"


class RecordingRobot(SimRobot):
    """A SimRobot that logs every joint and TCP servo target with the robot time."""

    def __init__(self, cell: SimCell) -> None:
        super().__init__(cell)
        self.joint_log: list[tuple[float, np.ndarray]] = []
        self.tcp_log: list[tuple[float, np.ndarray]] = []

    def servo_joints(self, q: np.ndarray) -> np.ndarray:
        self.joint_log.append((self.time, np.array(q, float)))
        return super().servo_joints(q)

    def servo_tcp(self, base_T_tcp: np.ndarray) -> np.ndarray:
        self.tcp_log.append((self.time, np.array(base_T_tcp, float)))
        n = len(self.joint_log)
        sent = super().servo_tcp(base_T_tcp)
        del self.joint_log[n:]  # the IK's joint target is not a joint servo command
        return sent


@pytest.fixture(scope="module")
def skill():
    return oracle_skill(SimCell(CellConfig()))


def _seed(bb_values: dict) -> list[py_trees.behaviour.Behaviour]:
    return [
        py_trees.behaviours.SetBlackboardVariable(
            name=f"set {k}", variable_name=f"{NS}/{k}", variable_value=v, overwrite=True
        )
        for k, v in bb_values.items()
    ]


def _pick_and_replay(skill, replay: ReplayTrajectory) -> py_trees.behaviour.Behaviour:
    cfg = PickConfig()
    return py_trees.composites.Sequence(
        name="pick and replay",
        memory=True,
        children=[
            *_seed(
                {
                    keys.TAUGHT_SKILL: skill,
                    keys.BASE_T_DGP: skill.base_T_dgp,
                    keys.BASE_T_DFP: skill.base_T_dfp,
                }
            ),
            MoveToPose(keys.BASE_T_DGP, tool_offset=(0, 0, -cfg.standoff_m), namespace=NS),
            Pick(cfg, namespace=NS),
            replay,
        ],
    )


@pytest.fixture(scope="module")
def replayed(skill):
    """Pick and replay once with a recording robot; returns (robot, run result, replay leaf,
    robot times at which the replay leaf was ticked)."""
    py_trees.blackboard.Blackboard.clear()
    robot = RecordingRobot(SimCell(CellConfig()))
    leaf = ReplayTrajectory(ReplayConfig(), namespace=NS)
    root = _pick_and_replay(skill, leaf)
    ticks: list[float] = []

    def on_tick(tree, r) -> None:  # noqa: ANN001
        if leaf.status is not Status.INVALID:
            ticks.append(r.time)

    res = run_tree(root, robot, timeout_s=60.0, namespace=NS, post_tick=[on_tick])
    return robot, res, leaf, ticks


def test_replay_reaches_pre_insert_within_half_a_millimetre(replayed, skill):
    robot, res, _, _ = replayed
    assert res.success, res.reason
    pre = res.blackboard[keys.PRE_INSERT]
    expected = skill.base_T_dfp @ make_T(p=[0, 0, -ReplayConfig().pre_insert_m])
    np.testing.assert_allclose(pre, expected, atol=1e-12)
    err = np.linalg.norm(robot.tcp_pose()[:3, 3] - pre[:3, 3])
    assert err < 0.5e-3
    stats = res.blackboard[keys.REPLAY]
    assert stats["end_error_m"] < 0.5e-3
    assert robot.suction_sealed()  # the part came along


def test_replay_takes_at_most_half_the_demonstration(replayed):
    stats = replayed[1].blackboard[keys.REPLAY]
    assert stats["demo_duration_s"] > 10.0
    assert stats["ratio"] <= 0.5, stats
    assert 2 <= stats["n_waypoints"] < 30


def test_replay_respects_velocity_acceleration_jerk_limits_every_step(replayed):
    robot, _, leaf, ticks = replayed
    lim = leaf.cfg.limits
    t0, t1 = ticks[0], ticks[-1]
    # the replay leaf is the only joint-servo user in its ticks (pick and approach before it
    # end in the first one: keep one command per period, the last)
    per_tick = {t: q for t, q in robot.joint_log if t0 <= t <= t1}
    q = np.array(list(per_tick.values()))  # (K, 6)
    dt = robot.period
    assert len(q) > 1000
    v = np.diff(q, axis=0) / dt
    a = np.diff(q, 2, axis=0) / dt**2
    j = np.diff(q, 3, axis=0) / dt**3
    # divided differences are weighted means of the derivative: bounded by the same limits
    assert np.all(np.abs(v) <= lim.velocity * (1 + 1e-9) + 1e-9)
    assert np.all(np.abs(a) <= lim.acceleration * (1 + 1e-6) + 1e-6)
    assert np.all(np.abs(j) <= lim.jerk * (1 + 1e-3) + 1e-3)
    assert np.max(np.abs(v)) > 0.2  # it moved [rad/s], not crawled
    assert np.max(np.abs(a)) > 0.5 * np.max(lim.acceleration)  # near time-optimal
    assert np.all(q >= np.asarray(lim.q_min)) and np.all(q <= np.asarray(lim.q_max))


def test_replay_never_enters_the_obstacle_set(replayed):
    robot, _, _, ticks = replayed
    kin = robot.kinematics
    t0, t1 = ticks[0], ticks[-1]
    q = [q for t, q in robot.joint_log if t0 <= t <= t1]
    d = min(kin.min_distance(qi)[0] for qi in q[::2])
    assert d >= kin.safety_margin, d


def test_pick_fails_clearly_without_a_seal(skill):
    robot = SimRobot(SimCell(CellConfig()))
    dgp = skill.base_T_dgp @ make_T(p=[0.04, 0.0, 0.0])  # 4 cm beside the part: nothing there
    root = py_trees.composites.Sequence(
        name="pick nothing",
        memory=True,
        children=[
            *_seed({keys.BASE_T_DGP: dgp}),
            MoveToPose(keys.BASE_T_DGP, tool_offset=(0, 0, -0.01), namespace=NS),
            Pick(PickConfig(seal_timeout_s=0.3), namespace=NS),
        ],
    )
    res = run_tree(root, robot, timeout_s=20.0, namespace=NS)
    assert not res.success
    assert "Pick: no seal within 0.30 s" in res.reason
    assert not robot.suction_on() and not robot.suction_sealed()
    for _ in range(50):
        robot.sync()
    assert np.max(np.abs(robot.joint_velocities())) < 1e-3  # left still


def _held_above(offset_xy: tuple[float, float]) -> tuple[RecordingRobot, np.ndarray, np.ndarray]:
    """A robot holding the part 3 mm above the bore, displaced by offset_xy [m]; returns the
    robot, the pre-insertion pose and the DFP that belongs to it."""
    robot = RecordingRobot(SimCell(CellConfig()))
    part_T_tcp = grasp_part(robot)
    pre = carry_above_holder(robot, part_T_tcp, offset_xy, clearance=0.003)
    dfp = pre @ make_T(p=[0.0, 0.0, robot.cell.geometry.bore_depth + 0.003])
    return robot, pre, dfp


def test_spiral_follows_the_archimedean_spiral_on_the_robot_clock():
    robot, pre, dfp = _held_above((0.0, 0.008))  # on the holder's flat top: no bore in reach
    sp = SpiralConfig(max_radius=1.5e-3, max_time=10.0)
    leaf = InsertSpiral(InsertionConfig(), spiral=sp, namespace=NS)
    root = py_trees.composites.Sequence(
        name="spiral",
        memory=True,
        children=[*_seed({keys.PRE_INSERT: pre, keys.BASE_T_DFP: dfp}), leaf],
    )
    robot.tcp_log.clear()
    actual: list[tuple[float, np.ndarray]] = []
    res = run_tree(
        root,
        robot,
        timeout_s=30.0,
        namespace=NS,
        post_tick=[lambda tree, r: actual.append((r.time, r.tcp_pose()))],
    )
    assert not res.success
    assert "maximum radius 1.5 mm" in res.reason
    spiral = leaf.spiral
    assert spiral is not None
    ins = res.blackboard[keys.INSERTION]
    assert ins["success"] is False and ins["spiral_radius_m"] == pytest.approx(1.5e-3)
    # the search ran for the spiral's own duration, measured on the robot clock
    assert ins["search_time_s"] == pytest.approx(spiral.time_to_max_radius, abs=3 * robot.period)
    # every set point is exactly PRE_INSERT displaced by the spiral's offset at that robot time
    assert len(robot.tcp_log) > 100
    for t, T in robot.tcp_log:
        dx, dy = spiral.offset(t)
        np.testing.assert_allclose(T, pre @ make_T(p=[dx, dy, 0.0]), atol=1e-12)
    # and the pressing TCP follows them in the plane within half a millimetre
    errs = []
    for t, T in actual:
        if t < spiral.t_start + 0.2 or t > spiral.t_start + spiral.duration:
            continue
        rel = inv_T(pre) @ T
        dx, dy = spiral.offset(t)
        errs.append(np.hypot(rel[0, 3] - dx, rel[1, 3] - dy))
    assert max(errs) < 0.5e-3, max(errs)
    assert robot.suction_sealed()
    for _ in range(100):
        robot.sync()
    assert np.max(np.abs(robot.joint_velocities())) < 2e-3  # force mode stopped, robot still
