"""The simulated demonstrator: bell-shaped legs at the configured peak speed, pauses, the person's
pace, and the hand that crosses the camera's view."""

from __future__ import annotations

import numpy as np
import pytest

from tendtree.sim.config import CameraConfig, CellConfig, DemonstratorConfig
from tendtree.sim.demonstrator import MIN_LEG_S, PACE_TIME_CONSTANT_S, Demonstrator
from tendtree.skills.errors import ConfigError

VIA = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.12], [0.3, 0.1, 0.12], [0.3, 0.1, 0.02]])
YAWS = np.zeros(4)


def plan(**kw: float) -> Demonstrator:
    cfg = DemonstratorConfig(tremor_mm=0.0, **kw)
    return Demonstrator(cfg, VIA, YAWS, 2.0, np.random.default_rng(0))


def speeds(d: Demonstrator, t0: float, t1: float, dt: float = 1e-3) -> np.ndarray:
    taus = np.arange(t0, t1, dt)
    p = np.array([d.pose(t)[:3, 3] for t in taus])
    return np.linalg.norm(np.diff(p, axis=0), axis=1) / dt


@pytest.mark.parametrize("peak", [0.1, 0.25, 0.4])
def test_each_leg_peaks_at_the_configured_speed(peak: float) -> None:
    d = plan(speed_m_s=peak, careful_fraction=0.5)
    for k, seg in enumerate(d.segments):
        v = speeds(d, seg.t0, seg.t1)
        want = peak * (0.5 if k == len(d.segments) - 1 else 1.0)
        if seg.t1 - seg.t0 > MIN_LEG_S + 1e-9:  # legs not stretched to the shortest duration
            assert v.max() == pytest.approx(want, rel=2e-3)
            # bell-shaped: at rest at both ends, fastest in the middle
            assert v[0] < 0.01 * want and v[-1] < 0.01 * want
            assert np.argmax(v) == pytest.approx(len(v) / 2, abs=2)
    assert d.planned_peak_speed() == pytest.approx(peak, rel=1e-9)


def test_default_plan_keeps_the_legacy_durations() -> None:
    d = plan()
    n = len(VIA) - 1
    for k, seg in enumerate(d.segments):
        speed = 0.08 * (0.33 if k == n - 1 else 1.0)
        dist = np.linalg.norm(VIA[k + 1] - VIA[k])
        assert seg.t1 - seg.t0 == pytest.approx(max(0.6, 1.875 * dist / speed), rel=1e-12)
    assert d.t_end == pytest.approx(d.t_end_motion + 1.0)


def test_the_hand_pauses_at_intermediate_via_points() -> None:
    d = plan(speed_m_s=0.3, via_pause_s=0.8)
    assert len(d.segments) == 3 + 2  # two intermediate via points
    pause = d.segments[1]
    assert pause.t1 - pause.t0 == pytest.approx(0.8)
    np.testing.assert_allclose(d.pose(pause.t0 + 0.1)[:3, 3], VIA[1], atol=1e-12)
    np.testing.assert_allclose(d.pose(pause.t1 - 0.1)[:3, 3], VIA[1], atol=1e-12)
    np.testing.assert_allclose(d.pose(d.t_end_motion)[:3, 3], VIA[-1], atol=1e-12)


def test_a_person_who_stops_holds_the_part_and_then_carries_on() -> None:
    d = plan(speed_m_s=0.2)
    dt = 0.002
    t = 2.0
    for _ in range(500):  # 1 s at full pace
        t += dt
        d.advance(t)
    d.pace_target = 0.0
    for _ in range(int(8 * PACE_TIME_CONSTANT_S / dt)):
        t += dt
        d.advance(t)
    held = d.advance(t)[:3, 3]
    for _ in range(1500):  # 3 s stopped
        t += dt
        p = d.advance(t)[:3, 3]
    assert np.linalg.norm(p - held) < 1e-5
    assert not d.finished(t + 100.0)  # a stopped person never finishes
    d.pace_target = 1.0
    while not d.finished(t):
        t += dt
        p = d.advance(t)[:3, 3]
    np.testing.assert_allclose(p, VIA[-1], atol=1e-9)
    assert t - 2.0 > d.t_end - d.t0 + 3.0  # the stop made the demonstration longer


def test_occlusion_window_is_on_the_robot_clock() -> None:
    d = plan(occlusion_start_s=1.5, occlusion_s=2.0)
    assert not d.occluded(2.0 + 1.49) and d.occluded(2.0 + 1.5) and d.occluded(2.0 + 3.49)
    assert not d.occluded(2.0 + 3.5)
    assert not any(plan().occluded(t) for t in np.linspace(0, 60, 601))


def test_demonstrator_bounds_name_the_key() -> None:
    with pytest.raises(ConfigError, match=r"demonstrator\.speed_m_s = 0\.6 is outside"):
        DemonstratorConfig(speed_m_s=0.6)
    with pytest.raises(ConfigError, match=r"demonstrator\.careful_fraction"):
        DemonstratorConfig(careful_fraction=0.0)
    with pytest.raises(ConfigError, match=r"demonstrator\.slow_down_factor"):
        CellConfig.from_dict({"demonstrator": {"slow_down_factor": 2.0}})


def test_the_hand_hides_the_marker_in_the_cell_during_the_occlusion() -> None:
    from tendtree.sim.cell import SimCell

    cfg = CellConfig(
        camera=CameraConfig(width=160, height=120),
        demonstrator=DemonstratorConfig(occlusion_start_s=0.1, occlusion_s=0.2),
    )
    cell = SimCell(cfg)
    marker = cell.model.geom("marker").id
    cell.start_demonstration()
    seen = []
    for _ in range(250):  # 0.5 s
        cell.step()
        seen.append(cell.model.geom_rgba[marker, 3] > 0.0)
    hidden = np.flatnonzero(~np.array(seen))
    assert hidden.size == pytest.approx(100, abs=1)  # 0.2 s of 2 ms periods
    assert hidden[0] == pytest.approx(49, abs=1)
    cell.end_demonstration()
    assert cell.model.geom_rgba[marker, 3] > 0.0
