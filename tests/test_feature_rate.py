"""The tracking IBVS law: the feature-rate Kalman filter, the feed-forward term, its lag against
the proportional law's v/λ, and the acceleration limit of the constrained step."""

from __future__ import annotations

import numpy as np
import pytest

from tendtree.behaviours.ibvs_follow import IbvsFollowConfig
from tendtree.skills import ur5e
from tendtree.skills.errors import ConfigError, SensorError
from tendtree.skills.feature_rate import FeatureRateConfig, FeatureRateFilter
from tendtree.skills.ibvs import (
    IbvsConfig,
    IbvsController,
    constrained_joint_step,
    interaction_matrix,
    normalise,
)
from tendtree.skills.kinematics import Kinematics

K = np.array([[300.0, 0.0, 160.0], [0.0, 300.0, 120.0], [0.0, 0.0, 1.0]])
S_STAR = np.array([[142.0, 102.0], [178.0, 102.0], [178.0, 138.0], [142.0, 138.0]])  # [px]
Z = 0.1  # [m]
T = 1.0 / 30.0  # frame period [s]


def closed_loop(
    law: str, target_twist: np.ndarray, lam: float, seconds: float, rank: int = 4
) -> np.ndarray:
    """The linearised loop at the camera rate: ``ė = L v + ∂e/∂t`` with the target's rate
    ``∂e/∂t = −L · target_twist`` (the target moving is the camera moving the other way).
    Returns the error history (k, 2n) [-]."""
    ctl = IbvsController(
        IbvsConfig(
            gain_zero=lam,
            gain_inf=lam,
            gain_slope=0.0,
            max_linear_speed=5.0,
            max_angular_speed=10.0,
            feedforward_rank=rank,
        )
    )
    kf = FeatureRateFilter()
    s = S_STAR.copy()
    v_prev = np.zeros(6)
    hist = []
    for k in range(int(seconds / T)):
        t = k * T
        x = normalise(s, K)
        L = interaction_matrix(x, Z)
        e = (x - normalise(S_STAR, K)).ravel()
        rate = kf.update(t, e, L @ v_prev) if law == "feedforward" else None
        v = ctl.compute(s, S_STAR, Z, K, t, target_rate=rate).twist
        e_dot = L @ v - L @ target_twist  # over the next frame, command held
        s = s + T * e_dot.reshape(-1, 2) * K[0, 0]
        v_prev = v
        hist.append(e)
    return np.array(hist)


def test_feedforward_removes_the_proportional_laws_lag_on_a_ramp() -> None:
    lam = 2.5
    w = np.array([0.2, 0.0, 0.0, 0.0, 0.0, 0.0])  # the part moves at 0.2 m/s across the view
    prop = closed_loop("proportional", w, lam, 6.0)
    ff = closed_loop("feedforward", w, lam, 6.0)
    # the lag in task space, ‖L⁺ e‖ [m]: v/λ for the proportional law (8 cm here) ...
    Lp = np.linalg.pinv(interaction_matrix(normalise(S_STAR, K), Z))
    lag_prop = np.linalg.norm(Lp @ prop[-1])
    assert lag_prop == pytest.approx(0.2 / lam, rel=0.05)
    # ... and none with the target's rate fed forward (the filter's model is exact on a ramp)
    full = closed_loop("feedforward", w, lam, 6.0, rank=6)
    assert np.linalg.norm(Lp @ full[-1]) < 1e-4 * lag_prop
    # fed forward along the four best-observed directions only, what is left of the lag lies
    # along the tilts, which the image barely sees: in pixels it is 1/10000 of the proportional
    # law's, which is what keeps the marker in view
    ff = closed_loop("feedforward", w, lam, 6.0)
    px_prop, px_ff = (np.linalg.norm(h[-1]) * K[0, 0] for h in (prop, ff))
    assert px_ff < 1e-4 * px_prop
    assert np.max(np.abs(ff)) < 0.1 * np.max(np.abs(prop))  # the transient is smaller too


def test_filter_finds_a_constant_rate_through_noise_and_ignores_the_cameras_own_motion() -> None:
    rng = np.random.default_rng(3)
    kf = FeatureRateFilter(FeatureRateConfig(measurement_std=1e-3, accel_noise=100.0))
    true_rate = np.array([0.5, -0.2, 0.1, 0.0, 0.3, 0.3, -0.4, 0.05])
    cam_rate = np.array([1.0, 1.0, -2.0, 0.5, 0.0, 0.0, 0.2, -0.1])  # the robot's own part
    e = np.zeros(8)
    est = []
    for k in range(300):  # 10 s
        e = e + T * (true_rate + cam_rate)
        est.append(kf.update(k * T, e + rng.normal(0.0, 1e-3, 8), cam_rate))
    late = np.array(est[150:])
    np.testing.assert_allclose(late.mean(axis=0), true_rate, atol=0.02)  # unbiased
    # 1e-3 noise per frame differenced at 30 Hz is ~0.04 /s; the filter believes in far more
    # (its model lets the target accelerate), so what it makes of a steady target is smaller
    assert 0.02 < late.std(axis=0).max() < 0.1 < kf.rate_std
    assert kf.frames == 300
    np.testing.assert_allclose(kf.predict_error(0.1), kf.error + 0.1 * kf.rate)


def test_filter_follows_a_change_of_speed_within_a_few_frames() -> None:
    kf = FeatureRateFilter()
    e = np.zeros(2)
    for k in range(90):  # 3 s: still for 1 s, then 0.6 /s
        rate = 0.0 if k < 30 else 0.6
        e = e + T * rate * np.ones(2)
        kf.update(k * T, e, np.zeros(2))
        if k == 30 + 15:  # half a second after the step
            assert kf.rate[0] == pytest.approx(0.6, rel=0.1)
    assert kf.rate[0] == pytest.approx(0.6, rel=1e-3)


def test_filter_rejects_bad_frames() -> None:
    kf = FeatureRateFilter()
    kf.update(0.0, np.zeros(8), np.zeros(8))
    with pytest.raises(SensorError, match="must increase"):
        kf.update(0.0, np.zeros(8), np.zeros(8))
    with pytest.raises(SensorError, match="matching"):
        kf.update(1.0, np.zeros(8), np.zeros(6))
    with pytest.raises(SensorError, match="NaN"):
        kf.update(1.0, np.full(8, np.nan), np.zeros(8))
    assert kf.frames == 1  # nothing was folded in
    with pytest.raises(ConfigError, match="accel_noise"):
        FeatureRateConfig(accel_noise=-1.0)


def test_feedforward_acts_only_along_the_well_observed_directions() -> None:
    ctl = IbvsController(IbvsConfig(max_linear_speed=5.0, max_angular_speed=10.0))
    x = normalise(S_STAR, K)
    L = interaction_matrix(x, Z)
    _, sv, Vt = np.linalg.svd(L)
    assert sv[4] < 1e-3 * sv[0]  # the two tilts of a small marker are barely observed
    rate = np.random.default_rng(0).normal(0.0, 0.01, 8)  # noise in a rate estimate
    with_ff = ctl.compute(S_STAR, S_STAR, Z, K, 0.0, target_rate=rate).twist
    ff = with_ff - ctl.compute(S_STAR, S_STAR, Z, K, 0.0).twist
    assert np.linalg.norm(Vt[4:] @ ff) < 1e-9  # nothing along the tilts
    np.testing.assert_allclose(Vt[:4] @ ff, -(Vt[:4] @ np.linalg.pinv(L) @ rate), rtol=1e-9)
    with pytest.raises(SensorError, match="target_rate"):
        ctl.compute(S_STAR, S_STAR, Z, K, 0.0, target_rate=np.zeros(3))


def test_constrained_step_limits_joint_acceleration() -> None:
    kin = Kinematics(np.eye(4))
    q = np.array(ur5e.HOME_Q, float)
    twist = np.array([0.3, 0.0, 0.0, 0.0, 0.0, 0.0])
    _, qd_free, _ = constrained_joint_step(kin, q, twist, T)
    _, qd, info = constrained_joint_step(kin, q, twist, T, qd_prev=np.zeros(6), qdd_max=2.0)
    assert np.max(np.abs(qd)) == pytest.approx(2.0 * T, rel=1e-9)  # 2 rad/s² over one frame
    np.testing.assert_allclose(qd / np.linalg.norm(qd), qd_free / np.linalg.norm(qd_free))
    assert info.velocity_scaled
    # once at speed, the same command needs no further scaling
    _, qd2, _ = constrained_joint_step(kin, q, twist, T, qd_prev=qd_free, qdd_max=2.0)
    np.testing.assert_allclose(qd2, qd_free)
    with pytest.raises(ConfigError, match="qd_prev"):
        constrained_joint_step(kin, q, twist, T, qd_prev=np.zeros(3), qdd_max=2.0)


def test_following_gain_must_stay_below_the_camera_rate() -> None:
    with pytest.raises(ConfigError, match=r"follow\.ibvs\.gain_zero.*camera_rate_hz"):
        IbvsFollowConfig(ibvs=IbvsConfig(gain_zero=12.0, gain_inf=2.0), camera_rate_hz=10.0)
    assert IbvsFollowConfig(camera_rate_hz=60.0).law == "feedforward"
    with pytest.raises(ConfigError, match=r"follow\.law"):
        IbvsFollowConfig(law="lead")
