"""Waypoint simplification of a shaky demonstration: tolerance, admissibility, obstacle splits."""

from __future__ import annotations

import numpy as np
import pytest

from tendtree.skills import ur5e
from tendtree.skills.errors import ConfigError, KinematicsError
from tendtree.skills.kinematics import BoxObstacle, Capsule, Kinematics
from tendtree.skills.transforms import make_T
from tendtree.skills.waypoints import simplify

RATE = 500.0  # [Hz]
TOL_M = 5e-3
TOL_RAD = float(np.radians(2.0))
TOOL = {
    "flange_T_tcp": make_T(p=np.array([0.0, 0.0, 0.15])),
    "tool_capsules": [Capsule("cup", (0.0, 0.0, 0.0), (0.0, 0.0, 0.14), 0.015)],
}


def min_jerk(x: np.ndarray) -> np.ndarray:
    return 10 * x**3 - 15 * x**4 + 6 * x**5


def shaky_demo(tremor: float = 1.5e-3, duration: float = 20.0) -> tuple[np.ndarray, np.ndarray]:
    """A slow curved min-jerk joint motion with a 7 Hz tremor of ``tremor`` rad per joint
    (about 1.4 mm at the TCP), still at both ends, sampled at 500 Hz."""
    t = np.arange(int(duration * RATE) + 1) / RATE
    x = t / duration
    s = min_jerk(x)
    q_a = ur5e.HOME_Q + np.array([0.5, 0.1, -0.2, 0.1, 0.0, 0.3])
    q_b = ur5e.HOME_Q + np.array([-0.5, -0.1, 0.2, -0.2, 0.1, -0.3])
    bow = np.array([0.0, -0.25, 0.3, -0.1, 0.0, 0.2])
    bow2 = np.array([0.15, 0.05, 0.0, 0.1, 0.1, 0.0])
    q = q_a + np.outer(s, q_b - q_a) + np.outer(np.sin(np.pi * s), bow)
    q += np.outer(np.sin(2 * np.pi * s), bow2)
    envelope = np.sin(np.pi * x) ** 2
    q += tremor * envelope[:, None] * np.sin(2 * np.pi * 7.0 * t[:, None] + 0.9 * np.arange(6))
    return t, q


def point_to_polyline(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    """Distance of each point (K, 3) to the polyline (L, 3) [m]."""
    a, b = line[:-1], line[1:]
    ab = b - a
    w = points[:, None, :] - a[None, :, :]
    s = np.clip(np.einsum("kld,ld->kl", w, ab) / np.einsum("ld,ld->l", ab, ab), 0.0, 1.0)
    closest = a[None] + s[..., None] * ab[None]
    return np.min(np.linalg.norm(points[:, None, :] - closest, axis=2), axis=1)


@pytest.fixture(scope="module")
def kin() -> Kinematics:
    return Kinematics(**TOOL)


@pytest.fixture(scope="module")
def demo() -> tuple[np.ndarray, np.ndarray]:
    return shaky_demo()


def test_shaky_demo_reduced_to_few_waypoints_within_tolerance(kin, demo):
    _, q = demo
    res = simplify(q, kin, TOL_M, TOL_RAD)
    m = len(res.waypoints)
    print(f"\n{len(q)} samples -> {m} waypoints, max deviation {res.max_deviation_m * 1e3:.2f} mm")
    assert 3 <= m <= 20
    assert res.indices[0] == 0 and res.indices[-1] == len(q) - 1
    assert np.all(np.diff(res.indices) > 0)
    np.testing.assert_array_equal(res.waypoints, q[res.indices])
    assert 0.0 < res.max_deviation_m <= TOL_M
    assert 0.0 < res.max_deviation_rad <= TOL_RAD
    # Independent check: every demonstrated TCP position lies within the tolerance of the
    # executed TCP path (each joint segment sampled densely through forward kinematics).
    p_demo = np.array([kin.fk(qi)[:3, 3] for qi in q])
    worst = 0.0
    for a, b in zip(res.indices[:-1], res.indices[1:], strict=True):
        seg = np.array([kin.fk(q[a] + (q[b] - q[a]) * s)[:3, 3] for s in np.linspace(0, 1, 400)])
        worst = max(worst, float(point_to_polyline(p_demo[a : b + 1], seg).max()))
    assert worst <= TOL_M
    assert worst <= res.max_deviation_m + 1e-9  # the reported bound is an upper bound


def test_tremor_is_not_chased(kin, demo):
    """Tremor well below the tolerance costs (almost) no extra waypoints."""
    _, q_shaky = demo
    _, q_clean = shaky_demo(tremor=0.0)
    m_shaky = len(simplify(q_shaky, kin, TOL_M, TOL_RAD).waypoints)
    m_clean = len(simplify(q_clean, kin, TOL_M, TOL_RAD).waypoints)
    assert m_shaky <= m_clean + 2
    # A tolerance below the tremor amplitude (~1.4 mm) must chase it: many more waypoints.
    assert len(simplify(q_shaky, kin, 1e-3, TOL_RAD).waypoints) > 3 * m_shaky


def test_tighter_tolerance_gives_more_waypoints_and_smaller_deviation(kin, demo):
    _, q = demo
    loose = simplify(q, kin, 10e-3, np.radians(5.0))
    tight = simplify(q, kin, 2.5e-3, np.radians(1.0))
    assert len(tight.waypoints) > len(loose.waypoints)
    assert tight.max_deviation_m <= 2.5e-3 < loose.max_deviation_m


def _bowed_demo() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Base rotation over 0.6 rad with the shoulder and wrist bowed up in the middle."""
    x = np.linspace(0.0, 1.0, 2001)
    s = min_jerk(x)
    q_a = ur5e.HOME_Q + np.array([-0.3, 0, 0, 0, 0, 0])
    q_b = ur5e.HOME_Q + np.array([0.3, 0, 0, 0, 0, 0])
    bow = np.array([0.0, -0.05, 0.0, 0.05, 0.0, 0.0])
    return q_a + np.outer(s, q_b - q_a) + np.outer(np.sin(np.pi * s), bow), q_a, q_b


def _post_under_chord(q_a: np.ndarray, q_b: np.ndarray) -> BoxObstacle:
    """A 2 cm post whose top is 3 mm above where the straight chord puts the tool tip."""
    tip = Kinematics(**TOOL).fk((q_a + q_b) / 2.0)[:3, 3]
    half = (0.01, 0.01, 0.02)
    return BoxObstacle("post", make_T(p=tip + np.array([0.0, 0.0, 0.003 - half[2]])), half)


def test_segment_through_obstacle_is_split(kin):
    q, q_a, q_b = _bowed_demo()
    kin_post = Kinematics(obstacles=[_post_under_chord(q_a, q_b)], **TOOL)
    # The set-up: the straight chord hits the post, the demonstration clears it.
    chord = [kin_post.min_distance(q_a + (q_b - q_a) * s)[0] for s in np.linspace(0, 1, 201)]
    demo_clearance = min(kin_post.min_distance(qi)[0] for qi in q)
    assert min(chord) < 0.0
    assert demo_clearance > 0.01
    tol_m, tol_rad = 0.03, 0.2  # loose: without the post the chord alone is enough
    free = simplify(q, kin, tol_m, tol_rad)
    assert len(free.waypoints) == 2 and free.collision_splits == 0
    res = simplify(q, kin_post, tol_m, tol_rad)
    assert len(res.waypoints) >= 3
    assert res.collision_splits >= 1
    assert res.max_deviation_m <= tol_m
    # Every segment admissible, checked twice as densely as the implementation does.
    for a, b in zip(res.waypoints[:-1], res.waypoints[1:], strict=True):
        n = int(np.ceil(np.sum(np.abs(b - a)) / 0.0025))
        ok = [kin_post.admissible(a + (b - a) * k / n) for k in range(n + 1)]
        assert all(ok)


def test_segments_admissible_above_a_table(demo):
    """A table 6 mm below the lowest point of the tool (1 mm more than the safety margin): a
    segment sagging 1 mm below the demonstration would be refused, so each is checked."""
    _, q = demo
    kin0 = Kinematics(**TOOL)
    z_low = min(kin0.fk(qi)[2, 3] for qi in q[::10]) - 0.03

    def with_table(top: float) -> Kinematics:
        table = BoxObstacle(
            "table", make_T(p=np.array([-0.15, 0.43, top - 0.05])), (0.3, 0.17, 0.05)
        )
        return Kinematics(obstacles=[table], **TOOL)

    probe = with_table(z_low)
    clearance = min(probe.min_distance(qi)[0] for qi in q)
    kin_table = with_table(z_low + clearance - 0.006)
    demo_clearance = min(kin_table.min_distance(qi)[0] for qi in q)
    assert demo_clearance == pytest.approx(0.006, abs=1e-6)
    res = simplify(q, kin_table, TOL_M, TOL_RAD)
    assert 3 <= len(res.waypoints) <= 20
    assert res.max_deviation_m <= TOL_M
    for a, b in zip(res.waypoints[:-1], res.waypoints[1:], strict=True):
        n = int(np.ceil(np.sum(np.abs(b - a)) / 0.0025))
        ok = [kin_table.admissible(a + (b - a) * k / n) for k in range(n + 1)]
        assert all(ok)


def test_demonstration_through_obstacle_is_refused():
    q, q_a, q_b = _bowed_demo()
    chord = q_a + np.outer(np.linspace(0, 1, 500), q_b - q_a)  # straight through the post
    kin_post = Kinematics(obstacles=[_post_under_chord(q_a, q_b)], **TOOL)
    with pytest.raises(KinematicsError, match="not admissible between samples"):
        simplify(chord, kin_post, 0.03, 0.2)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"tol_m": 0.0}, "tol_m"),
        ({"tol_rad": -1.0}, "tol_rad"),
        ({"stride": 0}, "stride"),
        ({"reach_m": 0.0}, "reach_m"),
    ],
)
def test_bad_parameters_name_the_field(kin, kwargs, field):
    q = np.tile(ur5e.HOME_Q, (10, 1))
    with pytest.raises(ConfigError, match=field):
        simplify(q, kin, **kwargs)


def test_bad_trajectory_shape(kin):
    with pytest.raises(ConfigError, match="shape"):
        simplify(np.zeros((1, 6)), kin)
    with pytest.raises(ConfigError, match="shape"):
        simplify(np.zeros((10, 5)), kin)
    q = np.tile(ur5e.HOME_Q, (10, 1))
    q[3, 2] = np.nan
    with pytest.raises(ConfigError, match="NaN"):
        simplify(q, kin)
