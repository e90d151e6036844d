"""The RRRL controller: the α guard of eq. (8), π_H, the force actions; the env's reward."""

from __future__ import annotations

import numpy as np
import pytest

from tendtree.sim.insertion_env import InsertionEnv, InsertionEnvConfig
from tendtree.skills.errors import ConfigError
from tendtree.skills.robot import Fault, ForceModeCommand
from tendtree.skills.rrrl.actions import PAPER_4, ActionSet, register_action_set
from tendtree.skills.rrrl.insertion import SELECTION_FORCE_XYZ, RRRLConfig, RRRLInsertion
from tendtree.skills.transforms import make_T, rot_x


class KinematicRobot:
    """A point TCP that goes exactly where it is servoed; records force-mode commands."""

    def __init__(self, base_T_tcp: np.ndarray) -> None:
        self.T = base_T_tcp.copy()
        self.time = 0.0
        self.period = 0.002
        self.fm: ForceModeCommand | None = None
        self.tared = 0
        self.servo_targets: list[np.ndarray] = []

    def sync(self) -> None:
        self.time += self.period

    def tcp_pose(self) -> np.ndarray:
        return self.T.copy()

    def wrench(self) -> np.ndarray:
        return np.array([1.0, -2.0, 3.0, 0.01, -0.02, 0.0])

    def zero_ft(self) -> None:
        self.tared += 1

    def force_mode(self, command: ForceModeCommand) -> None:
        self.fm = command

    def force_mode_stop(self) -> None:
        self.fm = None

    def servo_tcp(self, base_T_tcp: np.ndarray) -> np.ndarray:
        assert self.fm is None, "servo while in force mode"
        self.T = np.array(base_T_tcp, float)
        self.servo_targets.append(self.T.copy())
        return np.zeros(6)

    def fault(self) -> Fault:
        return Fault.NONE

    def fault_reason(self) -> str:
        return ""


DFP = make_T(rot_x(np.pi), [0.45, 0.25, 0.06])  # tool z points down, into the hole


def _robot_at(lateral_xy: tuple[float, float], height: float = 0.023) -> KinematicRobot:
    T = DFP.copy()
    T[:3, 3] += [lateral_xy[0], lateral_xy[1], height]
    return KinematicRobot(T)


def test_alpha_uses_the_distance_in_the_tool_plane():
    ctrl = RRRLInsertion(RRRLConfig(radius_d_m=0.005), DFP)
    above = DFP.copy()
    above[2, 3] += 0.023  # 23 mm above the DFP, on its axis: inside the region
    assert ctrl.alpha_of(above) == 1
    inside, outside = above.copy(), above.copy()
    inside[:2, 3] += [0.003, -0.003]  # 4.24 mm
    outside[:2, 3] += [0.004, -0.004]  # 5.66 mm
    assert ctrl.alpha_of(inside) == 1
    assert ctrl.alpha_of(outside) == 0
    assert ctrl.depth_of(above) == pytest.approx(-0.003)  # 3 mm above the bore's mouth
    assert ctrl.depth_of(DFP) == pytest.approx(0.020)


def test_inside_the_region_the_rl_action_runs_in_force_mode():
    cfg = RRRLConfig()
    robot = _robot_at((0.002, 0.0))
    ctrl = RRRLInsertion(cfg, DFP)
    ctrl.start(robot)
    assert robot.tared == 1
    # the approach: +Fz only until contact (the fake robot reads Fz = 3 N: contact at once)
    np.testing.assert_allclose(robot.fm.wrench, [0, 0, 10.0, 0, 0, 0])
    assert ctrl.approaching and not ctrl.decision_due(robot)
    ctrl.control(robot)
    assert not ctrl.approaching and ctrl.decision_due(robot)
    d = ctrl.decide(robot, 2)
    assert d.alpha == 1 and d.action == 2 and d.k == 1
    assert robot.fm is not None
    np.testing.assert_array_equal(robot.fm.selection, SELECTION_FORCE_XYZ)
    np.testing.assert_allclose(robot.fm.wrench, [-10.0, 10.0, 10.0, 0, 0, 0])
    np.testing.assert_allclose(robot.fm.task_frame, robot.T)  # the TCP frame at the start
    np.testing.assert_allclose(robot.fm.limits[:3], [0.01, 0.01, 0.02])
    assert (robot.fm.damping, robot.fm.gain_scaling) == (0.025, 0.5)
    np.testing.assert_allclose(d.state, robot.wrench())
    # the next decision comes after 100 ms of robot time, not earlier
    for _ in range(49):
        robot.sync()
        assert not ctrl.decision_due(robot)
    robot.sync()
    assert ctrl.decision_due(robot)


def test_outside_the_region_pi_h_moves_back_toward_the_dfp():
    cfg = RRRLConfig(radius_d_m=0.005, home_speed_m_s=0.02)
    robot = _robot_at((0.006, 0.003))  # 6.7 mm off: outside D
    start = robot.tcp_pose()
    ctrl = RRRLInsertion(cfg, DFP)
    ctrl.start(robot)
    d = ctrl.decide(robot, 0)
    assert d.alpha == 0 and d.action is None and d.proposed == 0
    assert robot.fm is None  # π_H is a position move
    assert d.lateral_error_m == pytest.approx(np.hypot(0.006, 0.003))
    for _ in range(50):
        ctrl.control(robot)
        robot.sync()
    moved = start[:3, 3] - robot.T[:3, 3]
    # 100 ms at 20 mm/s = 2 mm, straight toward the DFP's axis, height and orientation held
    assert np.linalg.norm(moved) == pytest.approx(0.002, rel=1e-6)
    np.testing.assert_allclose(
        moved[:2] / np.linalg.norm(moved[:2]),
        np.array([0.006, 0.003]) / np.hypot(0.006, 0.003),
        atol=1e-9,
    )
    assert robot.T[2, 3] == pytest.approx(start[2, 3])
    np.testing.assert_allclose(robot.T[:3, :3], start[:3, :3])
    # decisions continue with π_H until the TCP is back inside D, then the RL policy acts
    alphas = [0]
    while alphas[-1] == 0:
        alphas.append(ctrl.decide(robot, 3).alpha)
        for _ in range(50):
            ctrl.control(robot)
            robot.sync()
    assert alphas == [0, 1]  # 6.7 → 4.7 mm after one move: back in the region
    assert robot.fm is not None and robot.fm.wrench[0] == -10.0


def test_decisions_stop_at_k_max_and_config_is_validated():
    robot = _robot_at((0.0, 0.0))
    ctrl = RRRLInsertion(RRRLConfig(k_max=2), DFP)
    ctrl.start(robot)
    ctrl.decide(robot, 0)
    ctrl.decide(robot, 1)
    assert ctrl.exhausted
    with pytest.raises(ConfigError, match="k_max"):
        ctrl.decide(robot, 0)
    with pytest.raises(ConfigError, match="action set"):
        RRRLConfig(action_set="nope")
    with pytest.raises(ConfigError, match="radius_d_m"):
        RRRLConfig(radius_d_m=0.0)
    with pytest.raises(ConfigError, match="k_max"):
        RRRLConfig(k_max=0)


def test_an_execution_budget_beyond_k_max_lets_the_search_go_on_but_not_training():
    robot = _robot_at((0.0, 0.0))
    ctrl = RRRLInsertion(RRRLConfig(k_max=2, max_decisions=4), DFP)
    ctrl.start(robot)
    for k in range(4):
        assert not ctrl.exhausted
        ctrl.decide(robot, k % 4)
    assert ctrl.exhausted and ctrl.k == 4
    with pytest.raises(ConfigError, match="all 4 decisions"):
        ctrl.decide(robot, 0)
    assert RRRLConfig(k_max=7).decision_budget == 7  # 0: the trained length
    with pytest.raises(ConfigError, match="max_decisions"):
        RRRLConfig(max_decisions=-1)
    with pytest.raises(ConfigError, match="max_decisions"):
        RRRLConfig(max_decisions=1001)
    # training scores a search by 1 - k/k_max: its episodes stay k_max long
    with pytest.raises(ConfigError, match="max_decisions"):
        InsertionEnv(rrrl=RRRLConfig(max_decisions=100))
    RRRLConfig(max_decisions=50).check_training_length("x")  # = k_max: the same search


# --- through the simulated cell -------------------------------------------------------------


@pytest.fixture(scope="module")
def env():
    e = InsertionEnv()
    e.reset(seed=0)
    return e


def test_pi_h_brings_an_out_of_region_part_back_inside_d(env):
    """Push the part 8 mm off the DFP in free air; π_H returns it and the RL policy takes over."""
    from tendtree.skills.scripted import move_tcp_linear

    env.reset(options={"offset_m": (0.0, 0.0)})
    robot, ctrl = env.robot, env.controller
    ctrl.stop(robot)  # the part rests on the holder after the approach: lift it, move it off
    T = env.base_T_pre_insert.copy()
    T[:3, 3] += [0.008, 0.0, -0.001]  # 8 mm off in x, 2 mm above the holder
    move_tcp_linear(robot, T, 0.4, settle=0.1)
    ctrl.start(robot)
    alphas, errors = [], []
    for _ in range(6):
        _, _, terminated, truncated, info = env.step(3)
        alphas.append(info["alpha"])
        errors.append(info["lateral_error_m"])
        if info["alpha"] == 1:
            break
    assert alphas[0] == 0 and alphas[-1] == 1
    # each π_H decision brought the TCP 2 mm closer (20 mm/s for 100 ms), to inside D
    assert errors[0] == pytest.approx(0.006, abs=5e-4)
    assert errors[-2] < env.rrrl.radius_d_m
    assert robot.suction_sealed()


def test_reward_on_a_plain_step_is_minus_the_distance_to_the_true_dfp_in_mm(env):
    env.reset(options={"offset_m": (0.003, 0.0)})
    _, r, terminated, truncated, info = env.step(0)
    true = env._true_dfp[:3, 3]
    assert not info["success"]
    distance_mm = 1000.0 * np.linalg.norm(env.robot.tcp_pose()[:3, 3] - true)
    if terminated:  # the part was lost: charged failure_reward_scale times the distance
        assert info["reason"].startswith("seal lost")
        assert r == pytest.approx(-env.env_config.failure_reward_scale * distance_mm)
    else:
        assert r == pytest.approx(-distance_mm)
    assert 15.0 < distance_mm < 30.0  # ~20 mm above and a few mm beside the seated pose


def test_reward_on_success_is_one_minus_k_over_k_max():
    push = ActionSet("test_push_only", np.array([[0, 0, 1, 0, 0, 0], [0, 0, -1, 0, 0, 0]]))
    register_action_set(push)
    e = InsertionEnv(
        rrrl=RRRLConfig(action_set=push.name), env=InsertionEnvConfig(offset_mm=(0.0, 0.0))
    )
    e.reset(seed=1)
    rewards, infos = [], []
    while True:
        _, r, terminated, truncated, info = e.step(0)  # straight down, perfectly aligned
        rewards.append(r)
        infos.append(info)
        if terminated or truncated:
            break
    k = len(rewards)
    assert terminated and info["success"] and info["reason"] == "inserted"
    assert rewards[-1] == pytest.approx(1.0 - k / e.rrrl.k_max)
    assert all(r < 0 for r in rewards[:-1])
    assert info["true_depth_m"] > 0.8 * 0.020 - 0.0035  # cup compression: TCP leads the part
    assert info["max_holder_force_n"] < 15.0


def test_env_spaces_and_same_seed_same_observations():
    a, b = InsertionEnv(), InsertionEnv()
    assert a.observation_space.shape == (6,) and a.action_space.n == PAPER_4.n_actions
    obs_a, _ = a.reset(seed=7)
    obs_b, _ = b.reset(seed=7)
    seq_a, seq_b = [obs_a], [obs_b]
    for action in (0, 3, 1, 2, 0):
        seq_a.append(a.step(action)[0])
        seq_b.append(b.step(action)[0])
    np.testing.assert_array_equal(np.array(seq_a), np.array(seq_b))
    assert all(a.observation_space.contains(o) for o in seq_a)
    # a returned observation is a copy: changing it changes nothing in the env
    seq_a[-1][:] = 1e6
    assert not np.allclose(a._observe(), 1e6)
    # another seed: another δP, other observations
    obs_c, info_c = b.reset(seed=8)
    _, info_a = a.reset(seed=7)
    assert not np.allclose(info_c["offset_m"], info_a["offset_m"])


def test_lateral_state_is_the_tcp_displacement_since_the_start_in_the_hole_frame():
    """From the TCP pose alone (what a UR reports): the same on every robot."""
    cfg = RRRLConfig(state_layout="wrench+lateral", radius_d_m=0.007)
    robot = _robot_at((0.001, -0.002))
    ctrl = RRRLInsertion(cfg, DFP)
    ctrl.start(robot)
    np.testing.assert_allclose(ctrl.state(robot), np.r_[robot.wrench(), 0.0, 0.0])
    robot.T[:3, 3] += [0.003, 0.004, -0.005]  # base frame; the DFP's y axis is the base's -y
    s = ctrl.state(robot)
    assert s.shape == (8,) == (cfg.state_size,)
    np.testing.assert_allclose(s[:6], robot.wrench())
    np.testing.assert_allclose(s[6:], [0.003, -0.004], atol=1e-12)  # the axial move is not in it
    np.testing.assert_allclose(cfg.normaliser(s)[6:], [3 / 7, -4 / 7], rtol=1e-6)  # by D
    decision = ctrl.decide(robot, 0)
    np.testing.assert_allclose(decision.state[6:], [0.003, -0.004], atol=1e-12)
    assert len(decision.to_dict()["state"]) == 8
    robot.T[:3, 3] += [0.05, 0.0, 0.0]  # far beyond D: clipped at state_clip
    assert cfg.normaliser(ctrl.state(robot))[6] == pytest.approx(cfg.state_clip)
    wrench_only = RRRLInsertion(RRRLConfig(), DFP)
    wrench_only.start(robot)
    np.testing.assert_array_equal(wrench_only.state(robot), robot.wrench())
    with pytest.raises(ConfigError, match="state_layout"):
        RRRLConfig(state_layout="wrench+history")
