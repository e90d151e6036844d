"""Archimedean spiral search on the robot clock."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from tendtree.skills.errors import ConfigError
from tendtree.skills.spiral import Spiral, SpiralConfig, max_pitch

DT = 0.002  # [s], the control period the offsets are sampled at


@pytest.fixture(scope="module")
def sampled() -> tuple[Spiral, np.ndarray, np.ndarray]:
    spiral = Spiral(SpiralConfig())
    t = np.arange(0.0, spiral.duration + 1.0, DT)
    return spiral, t, spiral.offsets(t)


def test_defaults_fit_the_bore():
    cfg = SpiralConfig()
    # 0.5 mm clearance bore with a 0.5 mm chamfer: capture up to 1.5 mm/turn; the default is
    # within the limit even without the chamfer.
    assert max_pitch(0.5e-3, 0.5e-3) == pytest.approx(1.5e-3)
    assert cfg.pitch <= max_pitch(0.5e-3, 0.0)
    assert cfg.max_radius >= 4e-3  # the paper's 2-4 mm execution uncertainty
    spiral = Spiral(cfg)
    assert spiral.time_to_max_radius < cfg.max_time
    assert spiral.time_to_max_radius == pytest.approx(32.2, abs=0.2)


def test_radius_grows_by_pitch_per_turn(sampled):
    spiral, t, xy = sampled
    cfg = spiral.config
    r = np.hypot(xy[:, 0], xy[:, 1])
    theta = np.unwrap(np.arctan2(xy[:, 1], xy[:, 0]))
    moving = t < spiral.duration
    # Radius at each crossing of the start ray, interpolated between samples.
    turns = np.floor(theta[moving] / (2 * np.pi))
    idx = np.flatnonzero(np.diff(turns) > 0)
    crossing_r = []
    for i in idx:
        k = (2 * np.pi * turns[i + 1] - theta[i]) / (theta[i + 1] - theta[i])
        crossing_r.append(r[i] + k * (r[i + 1] - r[i]))
    growth = np.diff(crossing_r)
    assert len(growth) >= 8
    np.testing.assert_allclose(growth, cfg.pitch, rtol=1e-4)
    # And everywhere: r = r0 + pitch θ / 2π.
    np.testing.assert_allclose(r[moving], cfg.pitch * theta[moving] / (2 * np.pi), atol=1e-12)


def test_linear_speed_constant_outside_the_rate_cap(sampled):
    spiral, t, xy = sampled
    cfg = spiral.config
    speed = np.linalg.norm(np.diff(xy, axis=0), axis=1) / DT
    r_cap = cfg.linear_speed / cfg.max_angular_rate
    r = np.hypot(xy[1:, 0], xy[1:, 1])
    outer = (r > r_cap + 1e-4) & (t[1:] < spiral.duration)
    assert outer.mean() > 0.8
    np.testing.assert_allclose(speed[outer], cfg.linear_speed, rtol=1e-3)
    # Inside the cap the angular rate is the cap and the speed below the linear speed.
    inner = (r < r_cap - 1e-4) & (t[1:] > DT)
    dtheta = np.diff(np.unwrap(np.arctan2(xy[:, 1], xy[:, 0])))[inner] / DT
    np.testing.assert_allclose(dtheta, cfg.max_angular_rate, rtol=1e-9)
    assert np.all(speed[inner] <= cfg.linear_speed)


def test_offsets_are_continuous(sampled):
    spiral, _, xy = sampled
    steps = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    assert np.max(steps) <= spiral.config.linear_speed * DT * (1 + 1e-6)
    assert xy[0] == pytest.approx((0.0, 0.0), abs=1e-15)


def test_no_point_of_the_disc_is_jumped_over(sampled):
    """Any hole centre within the searched disc is within pitch/2 of the path."""
    spiral, _, xy = sampled
    cfg = spiral.config
    rng = np.random.default_rng(3)
    rad = (cfg.max_radius - cfg.pitch) * np.sqrt(rng.uniform(size=400))
    ang = rng.uniform(0.0, 2 * np.pi, size=400)
    holes = np.column_stack([rad * np.cos(ang), rad * np.sin(ang)])
    path = xy[::2]
    dist = np.min(np.linalg.norm(holes[:, None, :] - path[None, :, :], axis=2), axis=1)
    assert np.max(dist) <= cfg.pitch / 2 + cfg.linear_speed * 2 * DT
    # A three times coarser pitch leaves holes uncovered: the check can fail.
    coarse = Spiral(SpiralConfig(pitch=3 * cfg.pitch))
    cpath = coarse.offsets(np.arange(0.0, coarse.duration, 2 * DT))
    cdist = np.min(np.linalg.norm(holes[:, None, :] - cpath[None, :, :], axis=2), axis=1)
    assert np.max(cdist) > cfg.pitch


def test_finished_at_max_radius_and_holds(sampled):
    spiral, t, xy = sampled
    end = spiral.duration
    assert not spiral.finished(end - 1e-3)
    assert spiral.finished(end)
    assert spiral.radius(end) == pytest.approx(spiral.config.max_radius, abs=1e-12)
    assert spiral.radius(end - 1.0) < spiral.config.max_radius
    after = t >= end
    np.testing.assert_allclose(xy[after], np.tile(spiral.offset(end), (after.sum(), 1)), atol=0)


def test_finished_at_time_budget():
    spiral = Spiral(SpiralConfig(max_time=10.0), t_start=5.0)
    assert spiral.duration == 10.0
    assert not spiral.finished(14.999)
    assert spiral.finished(15.0)
    assert 0.0 < spiral.radius(15.0) < 3e-3
    assert spiral.radius(20.0) == spiral.radius(15.0)


def test_robot_clock_only(monkeypatch):
    """Offsets depend on the times passed in, never on a wall clock."""

    def no_wall_clock() -> float:
        raise AssertionError("wall clock read")

    for name in ("time", "monotonic", "perf_counter", "time_ns", "monotonic_ns"):
        monkeypatch.setattr(time, name, no_wall_clock)
    rng = np.random.default_rng(11)
    times = np.sort(rng.uniform(0.0, 40.0, size=300))
    a = Spiral(SpiralConfig(), t_start=0.0)
    b = Spiral(SpiralConfig(), t_start=0.0)
    first = [a.offset(float(x)) for x in times]
    again = [b.offset(float(x)) for x in times]
    assert first == again
    np.testing.assert_array_equal(a.offsets(times), b.offsets(times))
    np.testing.assert_allclose(np.array(first), a.offsets(times), atol=1e-15)
    # Starting later on the clock shifts the spiral in time and nothing else.
    late = Spiral(SpiralConfig(), t_start=100.0)
    np.testing.assert_allclose(late.offsets(times + 100.0), a.offsets(times), atol=1e-12)
    assert late.offset(50.0) == (0.0, 0.0)  # before its start: the start point


def test_start_radius_and_phase():
    cfg = SpiralConfig(start_radius=1e-3, phase=math.pi / 2)
    spiral = Spiral(cfg)
    assert spiral.offset(0.0) == pytest.approx((0.0, 1e-3), abs=1e-15)
    r1 = spiral.radius(1.0)
    # From r0 = 1 mm outward at the constant linear speed (the cap is inside 0.8 mm).
    assert r1 > 1e-3
    length = np.sum(
        np.linalg.norm(np.diff(spiral.offsets(np.linspace(0, 1, 20001)), axis=0), axis=1)
    )
    assert length == pytest.approx(cfg.linear_speed * 1.0, rel=1e-5)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"pitch": 0.0}, "pitch"),
        ({"max_radius": -1.0}, "max_radius"),
        ({"linear_speed": float("nan")}, "linear_speed"),
        ({"max_time": 0.0}, "max_time"),
        ({"press_force": -5.0}, "press_force"),
        ({"start_radius": 6e-3}, "start_radius"),
    ],
)
def test_bad_config_names_the_field(kwargs, field):
    with pytest.raises(ConfigError, match=field):
        SpiralConfig(**kwargs)


def test_non_finite_time_is_refused():
    with pytest.raises(ConfigError, match="finite"):
        Spiral().offset(float("nan"))
