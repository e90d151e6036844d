"""Following with a camera that is really late (the simulated camera gives the frame rendered
three periods earlier, 0.1 s at 30 Hz): the follower that compensates the latency keeps up, the
one that does not falls behind and rings."""

from __future__ import annotations

from tendtree.behaviours.ibvs_follow import IbvsFollowConfig
from tendtree.experiments.teach_sim import teach_in_sim
from tendtree.experiments.tracking_lag import TrackingLag
from tendtree.sim.config import CameraConfig, CellConfig, DemonstratorConfig
from tendtree.trees.teaching import TeachingConfig

LATE_FRAMES = 3


def follow_late_camera(latency_s: float) -> tuple[TrackingLag, dict]:
    cell = CellConfig(
        seed=5,
        camera=CameraConfig(width=320, height=240, latency_frames=LATE_FRAMES),
        demonstrator=DemonstratorConfig(speed_m_s=0.25, slow_down_factor=1.0),
    )
    # the first 6 s of the demonstration (its moving part) are enough to compare
    follow = IbvsFollowConfig(latency_s=latency_s, timeout_s=6.0)
    lag = TrackingLag()
    res = teach_in_sim(cell, config=TeachingConfig(follow=follow), post_tick=[lag])
    return lag, res.metrics


def test_compensating_a_late_cameras_latency_keeps_the_camera_with_the_part():
    off, m_off = follow_late_camera(0.0)
    on, m_on = follow_late_camera(LATE_FRAMES / 30.0)
    assert len(on.lags) > 2000 and len(off.lags) > 1000  # both followed for seconds
    # measured (seed 5, 6 s): lag p95 20.1 mm compensated; 134 mm not (it rings, loses the part)
    assert on.percentile_mm(95.0) < 0.6 * off.percentile_mm(95.0)
    assert on.percentile_mm(95.0) < 30.0
    assert m_on["ibvs_p95_error_px"] < 0.5 * m_off["ibvs_p95_error_px"]
    assert m_on["max_robot_contact_force_n"] < 1e-6  # compensated, it touches nothing
