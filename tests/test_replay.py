"""Jerk-limited replay through waypoints with ruckig's community edition."""

from __future__ import annotations

import math

import numpy as np
import pytest
import ruckig

from tendtree.skills import ur5e
from tendtree.skills.errors import ConfigError, KinematicsError, TendtreeError
from tendtree.skills.kinematics import BoxObstacle, Capsule, Kinematics
from tendtree.skills.replay import (
    JointReplay,
    ReplayLimits,
    corner_speeds,
    plan_to,
    replay_offline,
)
from tendtree.skills.transforms import make_T
from tendtree.skills.waypoints import simplify

DT = 0.002  # [s]
RATE = 500.0  # [Hz]
BLEND = 0.02  # [rad]
TOOL = {
    "flange_T_tcp": make_T(p=np.array([0.0, 0.0, 0.15])),
    "tool_capsules": [Capsule("cup", (0.0, 0.0, 0.0), (0.0, 0.0, 0.14), 0.015)],
}
# Relative tolerances for limit checks: ruckig's profiles touch the limits up to round-off.
LIMIT_TOL = 1e-9
JERK_TOL = 1e-6


def shaky_demo(duration: float = 20.0) -> tuple[np.ndarray, np.ndarray]:
    """A slow curved min-jerk joint motion with a 1.5 mrad, 7 Hz tremor, at 500 Hz."""
    t = np.arange(int(duration * RATE) + 1) / RATE
    x = t / duration
    s = 10 * x**3 - 15 * x**4 + 6 * x**5
    q_a = ur5e.HOME_Q + np.array([0.5, 0.1, -0.2, 0.1, 0.0, 0.3])
    q_b = ur5e.HOME_Q + np.array([-0.5, -0.1, 0.2, -0.2, 0.1, -0.3])
    q = q_a + np.outer(s, q_b - q_a) + np.outer(np.sin(np.pi * s), [0, -0.25, 0.3, -0.1, 0, 0.2])
    q += np.outer(np.sin(2 * np.pi * s), [0.15, 0.05, 0.0, 0.1, 0.1, 0.0])
    tremor = 1.5e-3 * np.sin(np.pi * x)[:, None] ** 2
    q += tremor * np.sin(2 * np.pi * 7.0 * t[:, None] + 0.9 * np.arange(6))
    return t, q


def polyline_distance(q: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Joint-space distance of each sample (K, 6) to the polyline (M, 6) [rad]."""
    best = np.full(len(q), np.inf)
    for a, b in zip(points[:-1], points[1:], strict=True):
        d = b - a
        s = np.clip((q - a) @ d / (d @ d), 0.0, 1.0)[:, None]
        best = np.minimum(best, np.linalg.norm(q - a - s * d, axis=1))
    return best


def assert_within_limits(samples, lim: ReplayLimits) -> None:
    jerk = np.diff(samples.qdd, axis=0) / DT
    assert np.all(np.abs(samples.qd) <= lim.velocity * (1 + LIMIT_TOL))
    assert np.all(np.abs(samples.qdd) <= lim.acceleration * (1 + LIMIT_TOL))
    assert np.all(np.abs(jerk) <= lim.jerk * (1 + JERK_TOL))
    assert np.all(samples.q >= np.asarray(lim.q_min)) and np.all(samples.q <= np.asarray(lim.q_max))
    assert np.all(np.isfinite(samples.q))


@pytest.fixture(scope="module")
def demo() -> tuple[np.ndarray, np.ndarray]:
    return shaky_demo()


@pytest.fixture(scope="module")
def waypoints(demo) -> np.ndarray:
    _, q = demo
    return simplify(q, Kinematics(**TOOL), 5e-3, np.radians(2.0)).waypoints


@pytest.fixture(scope="module")
def replayed(waypoints):
    return replay_offline(waypoints, DT, blend_radius=BLEND)


def test_replay_respects_limits_and_ends_exactly(waypoints, replayed):
    lim = ReplayLimits()
    assert_within_limits(replayed, lim)
    np.testing.assert_allclose(replayed.q[-1], waypoints[-1], atol=1e-6, rtol=0)
    assert np.max(np.abs(replayed.qd[-1])) <= 1e-9
    assert np.max(np.abs(replayed.qdd[-1])) <= 1e-9
    # It really moves: the velocity limit is approached, not trivially met.
    assert np.max(np.abs(replayed.qd) / lim.velocity) > 0.1


def test_replay_passes_within_blend_radius_and_blends(waypoints, replayed):
    assert len(waypoints) >= 4
    assert np.all(replayed.closest[1:-1] <= BLEND + 1e-9)
    assert replayed.closest[0] == 0.0
    # Blending passes corners at speed: at least one corner is not visited at rest.
    _, speeds = corner_speeds(waypoints, ReplayLimits(), BLEND)
    assert np.count_nonzero(speeds) >= len(waypoints) // 2
    stop_and_go = replay_offline(waypoints, DT, blend_radius=0.0)
    assert replayed.duration < 0.9 * stop_and_go.duration
    print(f"\nreplay {replayed.duration:.3f} s blended, {stop_and_go.duration:.3f} s stop-and-go")


def test_replay_is_faster_than_the_demonstration(demo, replayed):
    t, _ = demo
    ratio = replayed.duration / t[-1]
    print(f"\nreplay {replayed.duration:.3f} s / demonstration {t[-1]:.1f} s = {ratio:.3f}")
    assert ratio < 0.6


def test_replay_is_straight_between_corners(waypoints, replayed):
    """Away from the corners the replay is on the checked joint-space segments (phase
    synchronisation holds); inside them it cuts the corner by less than r sin(φ/2)."""
    dist = polyline_distance(replayed.q, waypoints)
    near = np.min(np.linalg.norm(replayed.q[:, None, :] - waypoints[None, 1:-1, :], axis=2), axis=1)
    off_corner = near > BLEND + 1e-9
    assert off_corner.mean() > 0.5
    assert np.max(dist[off_corner]) <= 1e-9
    u = np.diff(waypoints, axis=0)
    u /= np.linalg.norm(u, axis=1)[:, None]
    sin_half = np.sqrt(np.clip((1.0 - np.sum(u[:-1] * u[1:], axis=1)) / 2.0, 0.0, 1.0))
    assert 0.0 < np.max(dist) <= BLEND * np.max(sin_half)


def test_no_blend_visits_every_waypoint_at_rest(waypoints):
    res = replay_offline(waypoints, DT, blend_radius=0.0)
    assert np.all(res.closest <= 1e-9)
    assert np.max(polyline_distance(res.q, waypoints)) <= 1e-9
    for w in waypoints[1:-1]:
        k = int(np.argmin(np.linalg.norm(res.q - w, axis=1)))
        assert np.max(np.abs(res.qd[k])) <= 1e-9


def test_progress_and_done(waypoints):
    rep = JointReplay(waypoints, DT)
    rep.start(waypoints[0])
    assert rep.progress == 0.0 and not rep.done
    progress = []
    while not rep.done:
        rep.step()
        progress.append(rep.progress)
    assert np.all(np.diff(progress) >= 0.0)
    assert 0.4 < progress[len(progress) // 2] < 0.6
    assert progress[-1] == 1.0
    assert rep.time == pytest.approx(len(progress) * DT)
    assert rep.time < rep.duration_estimate  # the estimate stops at every waypoint
    q, qd, qdd = rep.step()  # holds after the end
    np.testing.assert_array_equal(q, waypoints[-1])
    assert not np.any(qd) and not np.any(qdd)


def test_random_sweep_limits_and_final_state():
    """Random polylines, per-joint limits, speed scales and blend radii (ruckig's own tests
    sweep randomly too): limits hold at every step, the end is exact, nothing is NaN."""
    rng = np.random.default_rng(7)
    for _ in range(25):
        m = int(rng.integers(2, 8))
        steps = rng.normal(size=(m - 1, 6)) * rng.uniform(0.005, 0.3)
        pts = np.vstack([np.zeros(6), np.cumsum(steps, axis=0)]) + ur5e.HOME_Q * 0.5
        lim = ReplayLimits(
            max_acceleration=rng.uniform(1.0, 8.0, 6),
            max_jerk=rng.uniform(10.0, 80.0, 6),
            speed_scale=float(rng.uniform(0.2, 1.0)),
        )
        blend = float(rng.choice([0.0, 0.005, 0.02, 0.05]))
        res = replay_offline(pts, DT, lim, blend_radius=blend)
        assert_within_limits(res, lim)
        np.testing.assert_allclose(res.q[-1], pts[-1], atol=1e-9, rtol=0)
        assert np.all(res.closest[1:-1] <= blend + 1e-9)


def test_point_to_point_golden_one_joint():
    """One joint moving 4 rad reaches v_max and a_max: T = d/v + v/a + a/j (hand-derived)."""
    lim = ReplayLimits(speed_scale=1.0)
    q0 = ur5e.HOME_Q.copy()
    q1 = q0 + np.array([0.0, 0.0, 0.0, 4.0, 0.0, 0.0])
    v, a, j = math.pi, 4.0, 40.0
    golden = 4.0 / v + v / a + a / j  # 2.158637... s
    p2p = plan_to(q0, q1, lim)
    assert p2p.duration == pytest.approx(golden, abs=1e-9)
    # Ruckig's own offline calculation for the single joint agrees.
    inp = ruckig.InputParameter(1)
    inp.current_position, inp.target_position = [q0[3]], [q1[3]]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v], [a], [j]
    traj = ruckig.Trajectory(1)
    ruckig.Ruckig(1).calculate(inp, traj)
    assert p2p.duration == pytest.approx(traj.duration, abs=1e-12)
    # The online replay takes the whole number of periods that covers it.
    res = replay_offline(q1[None, :], DT, lim, q_start=q0)
    assert res.duration == pytest.approx(math.ceil(golden / DT) * DT, abs=1e-12)
    np.testing.assert_allclose(res.q[-1], q1, atol=1e-12, rtol=0)
    # Time scaling: at half speed (v/2, a/4, j/8) the same motion takes twice as long.
    assert plan_to(q0, q1, ReplayLimits(speed_scale=0.5)).duration == pytest.approx(2 * golden)


def test_point_to_point_is_a_straight_line_with_unequal_limits():
    lim = ReplayLimits(
        max_acceleration=[4.0, 1.0, 3.0, 8.0, 2.0, 6.0],
        max_jerk=[40.0, 15.0, 70.0, 20.0, 30.0, 80.0],
        speed_scale=1.0,
    )
    q0 = ur5e.HOME_Q.copy()
    q1 = q0 + np.array([0.7, -0.4, 0.9, 0.2, -1.1, 0.5])
    p2p = plan_to(q0, q1, lim)
    _, q, qd, qdd = p2p.sample(DT)
    d = (q1 - q0) / np.linalg.norm(q1 - q0)
    rel = q - q0
    assert np.max(np.linalg.norm(rel - np.outer(rel @ d, d), axis=1)) <= 1e-12
    assert np.all(np.abs(qd) <= lim.velocity * (1 + LIMIT_TOL))
    assert np.all(np.abs(qdd) <= lim.acceleration * (1 + LIMIT_TOL))
    np.testing.assert_allclose(q[-1], q1, atol=1e-12, rtol=0)
    # No joint alone could be faster than the synchronised line.
    assert p2p.duration >= max(p2p.trajectory.independent_min_durations) - 1e-12


def test_waypoint_outside_limits_is_refused():
    bad = np.array([ur5e.HOME_Q, ur5e.HOME_Q + np.array([0.0, 0.0, 1.8, 0.0, 0.0, 0.0])])
    with pytest.raises(KinematicsError, match=r"waypoint 1: joint 2 \(elbow\)"):
        JointReplay(bad, DT)
    with pytest.raises(KinematicsError, match="elbow"):
        plan_to(bad[0], bad[1])


def test_motion_that_would_overshoot_a_limit_is_stopped_before_it():
    """Started 10 mrad below the elbow limit while moving toward it at 1 rad/s, no jerk-limited
    stop fits (it needs ~0.5 rad): the replay refuses at once, before commanding anything."""
    q0 = ur5e.HOME_Q.copy()
    q0[2] = math.pi - 0.01
    qd0 = np.zeros(6)
    qd0[2] = 1.0
    rep = JointReplay(q0 - np.array([0, 0, 0.2, 0, 0, 0]), DT)
    rep.start(q0, qd0)
    with pytest.raises(KinematicsError, match=r"joint 2 \(elbow\).*outside the limits"):
        rep.step()
    with pytest.raises(KinematicsError, match="stopped"):
        rep.step()
    # The same start at rest is fine.
    rep.start(q0)
    q, _, _ = rep.step()
    assert q[2] <= math.pi


def test_collision_check_stops_the_replay():
    """With ``kin`` every command is checked: a straight move through a post stops."""
    q_a = ur5e.HOME_Q + np.array([-0.3, 0, 0, 0, 0, 0])
    q_b = ur5e.HOME_Q + np.array([0.3, 0, 0, 0, 0, 0])
    tip = Kinematics(**TOOL).fk((q_a + q_b) / 2.0)[:3, 3]
    post = BoxObstacle("post", make_T(p=tip + np.array([0, 0, 0.003 - 0.02])), (0.01, 0.01, 0.02))
    kin = Kinematics(obstacles=[post], **TOOL)
    rep = JointReplay(np.array([q_a, q_b]), DT, kin=kin)
    rep.start(q_a)
    commands = []
    with pytest.raises(KinematicsError, match="cup~post"):
        for _ in range(5000):
            commands.append(rep.step()[0])
    assert len(commands) > 10
    assert all(not kin.in_collision(q) for q in commands)


def test_step_before_start_and_bad_config():
    rep = JointReplay(ur5e.HOME_Q, DT)
    with pytest.raises(TendtreeError, match="before start"):
        rep.step()
    with pytest.raises(ConfigError, match="speed_scale"):
        ReplayLimits(speed_scale=0.0)
    with pytest.raises(ConfigError, match="speed_scale"):
        ReplayLimits(speed_scale=1.5)
    with pytest.raises(ConfigError, match="max_jerk"):
        ReplayLimits(max_jerk=[40.0] * 5 + [-1.0])
    with pytest.raises(ConfigError, match="max_velocity"):
        ReplayLimits(max_velocity=[1.0] * 5)
    with pytest.raises(ConfigError, match="dt"):
        JointReplay(ur5e.HOME_Q, 0.0)
    with pytest.raises(ConfigError, match="blend_radius"):
        JointReplay(ur5e.HOME_Q, DT, blend_radius=-0.1)
    with pytest.raises(ConfigError, match="waypoints"):
        JointReplay(np.zeros((3, 5)), DT)
    with pytest.raises(ConfigError, match="exceeds"):
        JointReplay(ur5e.HOME_Q, DT).start(ur5e.HOME_Q, np.full(6, 3.0))
