"""The limit-cycle breakers (tendtree.skills.rrrl.breakers): stall relief and exit tabu, alone,
in the controller, and on the drawn cell whose searches jam (MuJoCo contacts)."""

from __future__ import annotations

import numpy as np
import pytest

from tendtree.behaviours.rrrl_insert import (
    CYCLE_PERIOD,
    EXIT_ROTATION,
    HOME_RETURN_M,
    MAX_DECISIONS,
    PUSH_RELIEFS,
    STALL_WINDOW,
    TABU_DECISIONS,
    RRRLInsert,
    leaf_search_config,
)
from tendtree.sim.insertion_env import InsertionEnv, InsertionEnvConfig
from tendtree.sim.population import draw_cells
from tendtree.skills.errors import ConfigError
from tendtree.skills.robot import Fault, ForceModeCommand
from tendtree.skills.rrrl.actions import PAPER_4, ActionSet
from tendtree.skills.rrrl.breakers import (
    CYCLE_MIN_DECISIONS,
    CycleDetector,
    ExitRotation,
    ExitTabu,
    StallRelief,
)
from tendtree.skills.rrrl.insertion import RRRLConfig, RRRLInsertion
from tendtree.skills.rrrl.shipped import load_default_policy
from tendtree.skills.transforms import make_T, rot_x


def test_stall_relief_scales_after_a_still_window_for_its_length():
    relief = StallRelief(window=3, move_m=0.0005, fraction=0.3, decisions=2)
    still = [relief.update(np.zeros(3), 0.001) for _ in range(7)]
    # judged once 3 earlier decisions are known; 2 decisions relieved; judged again, relieved
    assert still == [1.0, 1.0, 1.0, 0.3, 0.3, 0.3, 0.3]
    assert relief.reliefs == 2


def test_stall_relief_leaves_moving_or_deepening_searches_alone():
    lateral = StallRelief(window=3, move_m=0.0005, fraction=0.3, decisions=2)
    assert {lateral.update(np.array([3e-4 * k, 0.0, 0.0]), 0.0) for k in range(10)} == {1.0}
    deeper = StallRelief(window=3, move_m=0.0005, fraction=0.3, decisions=2)
    assert {deeper.update(np.zeros(3), 3e-4 * k) for k in range(10)} == {1.0}
    off = StallRelief(window=0, move_m=0.0005, fraction=0.3, decisions=2)
    assert {off.update(np.zeros(3), 0.0) for _ in range(10)} == {1.0}


def test_stall_relief_catches_a_two_cycle():
    relief = StallRelief(window=5, move_m=0.0005, fraction=0.3, decisions=2)
    swing = [np.array([0.0, 0.0008 * (k % 2), 0.0]) for k in range(8)]  # 0.8 mm back and forth
    assert [relief.update(p, 0.0) for p in swing][5:] == [0.3, 0.3, 0.3]


def test_exit_rotation_turns_the_policy_view_a_quarter_turn_per_exit():
    rot = ExitRotation(True, PAPER_4.wrenches)
    state = np.array([1.0, 0.0, 5.0, 0.0, 0.2, 0.0])
    q = np.array([0.0, 1.0, 2.0, 3.0])
    np.testing.assert_allclose(rot.view(state), state)  # no exit yet: the identity
    np.testing.assert_allclose(rot.to_task(q), q)
    for alpha in (1, 0, 0):  # one exit: RL, then pi_H (twice)
        rot.observe(alpha)
    assert rot.turns == 1
    # the task frame's +x force is the view's -y; +y torque the view's +x
    np.testing.assert_allclose(rot.view(state), [0.0, -1.0, 5.0, 0.2, 0.0, 0.0], atol=1e-12)
    # the view's action (+1, +1) is the task's (-1, +1): Q-values land on the turned actions
    task_q = rot.to_task(q)
    for a in range(4):
        turned = PAPER_4.wrenches[a].copy()
        turned[:2] = [-turned[1], turned[0]]
        b = int(np.flatnonzero(np.all(PAPER_4.wrenches == turned, axis=1))[0])
        assert task_q[b] == q[a]
    for alpha in (1, 0, 1, 0, 1, 0):
        rot.observe(alpha)
    assert rot.turns == 4
    np.testing.assert_allclose(rot.to_task(q), q)  # a full turn
    off = ExitRotation(False, PAPER_4.wrenches)
    for alpha in (1, 0):
        off.observe(alpha)
    assert off.turns == 0
    one_axis = ActionSet("x_only", np.array([[1, 0, 1, 0, 0, 0], [-1, 0, 1, 0, 0, 0]]))
    with pytest.raises(ConfigError, match="quarter turn"):
        ExitRotation(True, one_axis.wrenches)


def test_exit_tabu_bars_the_action_that_left_the_region():
    tabu = ExitTabu(decisions=3, n_actions=4)
    q = np.array([-2.0, -1.0, -3.0, -4.0])  # greedy: 1, next best: 0
    assert tabu.choose(1, 1, q, 1) == 1
    assert tabu.choose(2, 0, q, 1) == 1  # π_H acts: action 1 barred until decision 5
    assert [tabu.choose(k, 1, q, 1) for k in (3, 4)] == [0, 0]
    assert tabu.choose(5, 1, q, 1) == 1
    assert tabu.overrides == 2
    assert tabu.choose(6, 0, q, 1) == 1
    assert tabu.choose(7, 1, None, 1) == 1  # without Q-values the policy's pick stands
    assert ExitTabu(decisions=0, n_actions=4).choose(3, 1, q, 1) == 1


def _patterns(detector: CycleDetector, actions: list[int | None]) -> list[tuple[int, ...] | None]:
    out = []
    for a in actions:
        out.append(detector.pattern())
        detector.record(a)
    return out


def test_cycle_detector_finds_a_period_four_dither_after_two_periods():
    found = _patterns(CycleDetector(4), [0, 2, 1, 1, 2, 2, 1, 1, 2, 2, 1, 1])
    # eight actions repeating with period 4 from the 2nd on: found before the 10th (its pattern
    # the last period, oldest first), the history then cleared
    assert found[:9] == [None] * 9
    assert found[9] == (2, 1, 1, 2)
    assert found[10:] == [None, None]


def test_cycle_detector_needs_min_decisions_for_a_two_cycle_and_skips_pushes_and_pi_h():
    found = _patterns(CycleDetector(4), [1, 2] * 4)
    assert found.index((1, 2)) == CYCLE_MIN_DECISIONS  # not after 4 decisions
    # one action repeated is a push (stall relief's case), not a dither
    assert set(_patterns(CycleDetector(4), [3] * 12)) == {None}
    # pi_H acting ends any pattern; a search that varies forms none
    assert set(_patterns(CycleDetector(4), [1, 2, 1, None, 2, 1, 2, None, 1, 2, 1])) == {None}
    assert set(_patterns(CycleDetector(4), [0, 1, 2, 3, 0, 2, 1, 3, 3, 0, 1, 2, 2])) == {None}
    assert set(_patterns(CycleDetector(0), [1, 2] * 6)) == {None}  # off
    with pytest.raises(ConfigError, match="period"):
        CycleDetector(1)


def test_a_period_longer_than_the_limit_is_not_broken():
    period_5 = [0, 1, 2, 3, 3] * 3
    assert set(_patterns(CycleDetector(4), period_5)) == {None}
    assert (0, 1, 2, 3, 3) in _patterns(CycleDetector(5), period_5)


def test_the_controller_bars_a_dithers_actions_for_cycle_decisions():
    cfg = RRRLConfig(cycle_period=4, cycle_decisions=3)
    q = np.array([-3.0, -1.0, -1.0, -2.0])  # greedy among 1 and 2, then 3, then 0
    ctrl, robot = _started(cfg)
    executed = []
    for k in range(12):
        proposed = 1 if k % 2 == 0 else 2  # a policy that dithers between opposite laterals
        d = ctrl.decide(robot, proposed, q_values=q)
        executed.append(d.action)
    assert executed[:6] == [1, 2, 1, 2, 1, 2]
    assert executed[6:9] == [3, 3, 3]  # 1 and 2 barred: the next-best Q-value's action
    assert executed[9:] == [2, 1, 2]  # then the policy's own picks again
    assert ctrl.cycles_broken == 1 and ctrl.tabu_overrides == 3
    # without Q-values (training) or with the tabu off, the policy's picks stand
    for other, qv in ((cfg, None), (RRRLConfig(), q)):
        ctrl, robot = _started(other)
        picks = [ctrl.decide(robot, 1 + k % 2, q_values=qv).action for k in range(12)]
        assert picks == [1 + k % 2 for k in range(12)] and ctrl.cycles_broken == 0
    with pytest.raises(ConfigError, match="cycle_period"):
        RRRLConfig(cycle_period=1)


class StuckRobot:
    """A TCP that force mode does not move (a jammed part); records force-mode commands."""

    def __init__(self, base_T_tcp: np.ndarray) -> None:
        self.T = base_T_tcp.copy()
        self.time = 0.0
        self.period = 0.002
        self.fm: ForceModeCommand | None = None

    def sync(self) -> None:
        self.time += self.period

    def tcp_pose(self) -> np.ndarray:
        return self.T.copy()

    def wrench(self) -> np.ndarray:
        return np.array([2.0, -2.0, 4.0, 0.0, 0.0, 0.0])

    def zero_ft(self) -> None:
        pass

    def force_mode(self, command: ForceModeCommand) -> None:
        self.fm = command

    def force_mode_stop(self) -> None:
        self.fm = None

    def servo_tcp(self, base_T_tcp: np.ndarray) -> np.ndarray:
        self.T = np.array(base_T_tcp, float)
        return np.zeros(6)

    def fault(self) -> Fault:
        return Fault.NONE

    def fault_reason(self) -> str:
        return ""


def _started(cfg: RRRLConfig) -> tuple[RRRLInsertion, StuckRobot]:
    dfp = make_T(rot_x(np.pi), [0.45, 0.25, 0.06])
    start = dfp.copy()
    start[:3, 3] += [0.002, 0.0, 0.023]
    robot = StuckRobot(start)
    ctrl = RRRLInsertion(cfg, dfp)
    ctrl.start(robot)
    ctrl.control(robot)  # contact at once (Fz = 4 N)
    return ctrl, robot


def _decide_n(cfg: RRRLConfig, n: int, action: int = 2) -> tuple[RRRLInsertion, list[np.ndarray]]:
    ctrl, robot = _started(cfg)
    sent = []
    for _ in range(n):
        ctrl.decide(robot, action)
        assert robot.fm is not None
        sent.append(robot.fm.wrench.copy())
    return ctrl, sent


def test_the_controller_relieves_the_lateral_force_of_a_stalled_search_only():
    ctrl, sent = _decide_n(RRRLConfig(stall_window=3, relief_decisions=2), 6)
    full, relieved = [-10.0, 10.0, 10.0, 0, 0, 0], [-3.0, 3.0, 10.0, 0, 0, 0]
    for w, expect in zip(sent, [full, full, full, relieved, relieved, relieved], strict=True):
        np.testing.assert_allclose(w, expect)
    assert ctrl.relieved_decisions == 3
    _, plain = _decide_n(RRRLConfig(), 6)  # off by default: the trained law
    assert all(np.allclose(w, full) for w in plain)


def _pushed(push_reliefs: int) -> tuple[RRRLInsertion, list[int | None]]:
    cfg = RRRLConfig(
        stall_window=3, relief_decisions=2, push_reliefs=push_reliefs, tabu_decisions=3
    )
    ctrl, robot = _started(cfg)  # the TCP never moves: every judgement finds a stall
    q = np.array([-3.0, -1.0, 0.0, -2.0])  # greedy 2, then 1
    return ctrl, [ctrl.decide(robot, 2, q_values=q).action for _ in range(14)]


def test_the_push_tabu_bars_an_action_pushed_through_a_stall_its_relief_does_not_end():
    ctrl, executed = _pushed(2)
    # stalls judged at decisions 4 and 6, action 2 all along: barred for decisions 6-8 (1, the
    # next-best, instead); the streak then builds up anew
    assert executed[:9] == [2, 2, 2, 2, 2, 1, 1, 1, 2]
    assert ctrl.pushes_broken >= 1 and ctrl.relieved_decisions > 0
    off, plain = _pushed(0)
    assert plain == [2] * 14 and off.pushes_broken == 0
    with pytest.raises(ConfigError, match="push_reliefs"):
        RRRLConfig(push_reliefs=-1)


def _alphas_from(offset_m: float, cfg: RRRLConfig) -> list[int]:
    dfp = make_T(rot_x(np.pi), [0.45, 0.25, 0.06])
    start = dfp.copy()
    start[:3, 3] += [offset_m, 0.0, 0.023]
    robot = StuckRobot(start)
    ctrl = RRRLInsertion(cfg, dfp)
    ctrl.start(robot)
    ctrl.control(robot)
    alphas: list[int] = []
    while not alphas or alphas[-1] == 0:
        alphas.append(ctrl.decide(robot, 0).alpha)
        for _ in range(50):  # 100 ms: pi_H moves 2 mm
            ctrl.control(robot)
            robot.sync()
    return alphas


def test_home_return_keeps_pi_h_on_until_the_tcp_is_near_the_dfp_axis():
    cfg = RRRLConfig(radius_d_m=0.005)
    assert _alphas_from(0.0061, cfg) == [0, 1]  # eq. (8): back inside D after 2 mm
    returning = cfg.replace(home_return_m=0.0005)
    assert _alphas_from(0.0061, returning) == [0, 0, 0, 1]  # at 6.1, 4.1, 2.1 mm; then 0.1 mm


def test_the_leaf_runs_with_the_breakers_on_and_bad_values_are_refused():
    leaf = RRRLInsert()
    assert leaf.search.stall_window == STALL_WINDOW > 0
    assert leaf.search.tabu_decisions == TABU_DECISIONS > 0
    assert leaf.search.home_return_m == HOME_RETURN_M > 0
    assert leaf.search.exit_rotation is EXIT_ROTATION is True
    assert leaf.search.cycle_period == CYCLE_PERIOD >= 2
    assert leaf.search.push_reliefs == PUSH_RELIEFS
    assert leaf.search.decision_budget == MAX_DECISIONS > leaf.search.k_max
    assert leaf_search_config(stall_window=0).stall_window == 0
    assert RRRLInsert(rrrl=RRRLConfig(radius_d_m=0.007)).search.stall_window == 0
    with pytest.raises(ConfigError, match="relief_fraction"):
        RRRLConfig(relief_fraction=1.5)
    with pytest.raises(ConfigError, match="stall_window"):
        RRRLConfig(stall_window=-1)
    # a window of 1 would relieve every decision from the second on, however the TCP moves
    with pytest.raises(ConfigError, match="stall_window"):
        RRRLConfig(stall_window=1)
    with pytest.raises(ConfigError, match="window"):
        StallRelief(window=1, move_m=0.0005, fraction=0.3, decisions=2)
    assert RRRLConfig(stall_window=2).stall_window == 2


def _jam_episode(stall_window: int) -> dict:
    """Drawn cell 46 of population 5151 (part 12 mm, bore friction 0.92, 0.26 mm clearance): the
    shipped policy drops the part 1.3 mm into the bore, then keeps pressing it sideways."""
    policy = load_default_policy()
    cell = draw_cells(47, 5151)[46]
    rrrl = RRRLConfig.from_checkpoint(
        policy.checkpoint,
        bore_depth_m=cell.hole.depth_mm * 1e-3,
        force_limit_n=11.0,
        stall_window=stall_window,
    )
    env = InsertionEnv(cell, rrrl, InsertionEnvConfig(offset_mm=(2.0, 4.0)))
    obs, info = env.reset(seed=54600)
    while True:
        obs, _, terminated, truncated, info = env.step(policy.act(obs.astype(np.float64)))
        if terminated or truncated:
            info["relieved"] = env.controller.relieved_decisions if env.controller else 0
            return info


def test_stall_relief_seats_a_part_the_greedy_policy_jams():
    jammed = _jam_episode(0)
    assert not jammed["success"] and "k_max" in jammed["reason"]
    assert jammed["true_depth_m"] > 0.0005  # in the bore's mouth, not on the holder's top
    relieved = _jam_episode(STALL_WINDOW)
    assert relieved["success"] and relieved["relieved"] >= 1
    assert relieved["max_holder_force_n"] < 15.0
