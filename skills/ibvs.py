"""Image-based visual servoing on point features, and the constrained robot step of teaching.

The camera law is the classical one (Hutchinson, Hager & Corke 1996; ViSP's ``vpServo`` with an
eye-in-hand camera): ``v_cam = −λ(e) L⁺ e`` with ``e = s − s*`` in normalised image coordinates,
optionally with the smooth start of Mansard & Chaumette (2007). To track a moving target the law
takes the target's own error rate ``∂e/∂t`` (estimated by
:class:`tendtree.skills.feature_rate.FeatureRateFilter`) as a feed-forward term (Chaumette &
Hutchinson 2006, eq. (29)): ``v_cam = −λ L⁺ ê(t) − L⁺ ∂e/∂t``. With a camera latency τ the
features are τ old; the law acts on the error predicted to now (a Smith predictor),
``ê(t) = e(t − τ) + τ ∂e/∂t + L Δ``, ``Δ`` the camera's own displacement since the frame was
exposed (from the joint encoders): the target's part and the camera's part of ``ė`` over τ.

Why it tracks, and when it is stable. With four points L (8×6) has full column rank near the
reference, so ``L⁺ L = I``; write ``ε = L⁺ e`` and ``δ = ∂e/∂t − ê`` (the rate estimate's
error). Then ``ė = L v + ∂e/∂t`` gives ``ε̇ = −λ ε + L⁺ δ``: exponentially stable at rate λ and
input-to-state stable in δ, with ``‖ε‖ → ‖L⁺ δ‖ / λ``. The proportional law has ``ê = 0`` and
lags a target moving at a constant rate by ``L⁺ ∂e/∂t / λ`` (the ``v/λ`` lag: 8-30 cm at
0.12 m/s for λ = 0.4-1.5 1/s); with the filter δ → 0 on such a target (its model is exact) and
the lag vanishes. The estimation error does not depend on the command (the filter's input is
the camera motion actually measured), so estimator and control loop can be designed apart
(separation). At the frame period T with the command held between frames,
``ε_{k+1} = (1 − λT) ε_k``: stable for ``0 < λT < 2``, without overshoot for ``λT < 1``; the
following configuration keeps ``λ0 · T < 1`` (:class:`tendtree.behaviours.ibvs_follow.
IbvsFollowConfig` checks it for the camera rate). The camera twist is turned into a
TCP twist (:func:`camera_to_tcp_twist`) and then into a joint step that respects the joint
position and velocity limits and the collision-free set Q_c (:func:`constrained_joint_step`,
eqs. (4)-(7) of Shi et al. 2021).

Twists are ``[v; w]`` (6,): linear velocity [m/s] then angular velocity [rad/s]. Image
coordinates follow :mod:`tendtree.skills.markers` (pixel centres at integers).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from tendtree.skills.config_io import Config, check_value, field
from tendtree.skills.errors import ConfigError, SensorError
from tendtree.skills.kinematics import Kinematics
from tendtree.skills.transforms import adjoint


# --- features ----------------------------------------------------------------------------------
def interaction_matrix(xy_normalised: np.ndarray, Z: np.ndarray) -> np.ndarray:
    """Interaction matrix of image points: ``ṡ = L · [v; w]`` for a camera twist in the camera
    frame (the velocity of the camera, expressed in the camera frame).

    Args:
        xy_normalised: (n, 2) normalised coordinates x = X/Z, y = Y/Z [-].
        Z: (n,) depths of the points in the camera frame [m], or a scalar for all.

    Returns:
        (2n, 6) matrix; rows 2i, 2i+1 belong to point i.

    Raises:
        SensorError: shapes disagree, or a depth is not positive and finite.
    """
    xy = np.asarray(xy_normalised, dtype=float)
    if xy.ndim != 2 or xy.shape[1] != 2:
        raise SensorError(f"xy_normalised must be (n, 2), got shape {xy.shape}")
    n = xy.shape[0]
    z = (
        np.broadcast_to(np.asarray(Z, dtype=float), (n,))
        if np.ndim(Z) == 0
        else np.asarray(Z, float)
    )
    if z.shape != (n,):
        raise SensorError(f"Z must be ({n},) for {n} points, got shape {z.shape}")
    if not np.all(np.isfinite(z)) or np.any(z <= 0.0):
        raise SensorError(f"point depths must be positive and finite, got Z = {z}")
    x, y = xy[:, 0], xy[:, 1]
    inv_z = 1.0 / z
    L = np.zeros((2 * n, 6))
    L[0::2] = np.column_stack([-inv_z, np.zeros(n), x * inv_z, x * y, -(1.0 + x * x), y])
    L[1::2] = np.column_stack([np.zeros(n), -inv_z, y * inv_z, 1.0 + y * y, -x * y, -x])
    return L


def normalise(s_px: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Pixel coordinates (n, 2) [px] to normalised coordinates (n, 2) [-] with camera matrix K."""
    s = np.asarray(s_px, dtype=float)
    K = np.asarray(K, dtype=float)
    return np.column_stack([(s[:, 0] - K[0, 2]) / K[0, 0], (s[:, 1] - K[1, 2]) / K[1, 1]])


def feature_error(s_px: np.ndarray, s_star_px: np.ndarray, K: np.ndarray) -> np.ndarray:
    """The IBVS error ``e = s − s*`` (2n,) in normalised coordinates [-] of two (n, 2) pixel
    feature sets, point after point (x, y, x, y, ...)."""
    return (normalise(s_px, K) - normalise(s_star_px, K)).ravel()


def point_depths(cam_T_obj: np.ndarray, obj_pts: np.ndarray) -> np.ndarray:
    """Depths Z (n,) [m] in the camera frame of points ``obj_pts`` (n, 3) given in an object frame
    whose pose is ``cam_T_obj`` (e.g. the marker corners and :func:`markers.marker_pose`)."""
    P = np.asarray(obj_pts, dtype=float)
    T = np.asarray(cam_T_obj, dtype=float)
    return P @ T[2, :3] + T[2, 3]


# --- gain --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class AdaptiveGain(Config):
    """Gain that is high near convergence and low far from it, as ViSP's ``vpAdaptiveGain``.

    ``λ(x) = (λ0 − λ∞)·exp(−λ'0·x/(λ0 − λ∞)) + λ∞`` with ``x = ‖e‖∞`` (normalised units), so
    ``λ(0) = λ0``, ``λ(∞) = λ∞`` and ``−dλ/dx(0) = λ'0``.
    Equal ``gain_zero`` and ``gain_inf`` give a constant gain.
    """

    gain_zero: float = field(
        1.5, "λ0: gain at zero error [1/s] (>= gain_inf)", unit="1/s", bounds=(0.0, 1e3)
    )
    gain_inf: float = field(
        0.4, "λ∞: gain for a very large error [1/s]", unit="1/s", positive=True, bounds=(0.0, 1e3)
    )
    gain_slope: float = field(
        30.0, "λ'0: slope −dλ/dx at zero error [1/s]", unit="1/s", bounds=(0.0, 1e6)
    )

    def check(self) -> None:
        if self.gain_zero < self.gain_inf:
            raise self.error(
                "gain_zero",
                f"(λ0 = {self.gain_zero}) must be >= gain_inf (λ∞ = {self.gain_inf}): "
                "the gain grows as the error shrinks",
            )

    @classmethod
    def constant(cls, gain: float) -> AdaptiveGain:
        """A constant gain λ [1/s]."""
        return cls(gain_zero=gain, gain_inf=gain, gain_slope=0.0)

    def __call__(self, error: float | np.ndarray) -> float:
        """Gain [1/s] for an error: a scalar x >= 0 or a vector (then x = its infinity norm)."""
        x = float(np.max(np.abs(error))) if np.ndim(error) > 0 else abs(float(error))
        span = self.gain_zero - self.gain_inf
        if span <= 0.0:
            return self.gain_inf
        return span * math.exp(-self.gain_slope * x / span) + self.gain_inf


# --- controller --------------------------------------------------------------------------------
class InteractionMatrixType(enum.StrEnum):
    """Which interaction matrix the law inverts (ViSP's names)."""

    CURRENT = "current"  #: L(s, Z) at the current features and depths
    DESIRED = "desired"  #: L(s*, Z*) at the reference, constant along the motion
    MEAN = "mean"  #: (L(s, Z) + L(s*, Z*)) / 2


@dataclass(frozen=True)
class IbvsConfig(Config):
    """Parameters of the point-feature IBVS law.

    Defaults follow ViSP's UR example (``vpAdaptiveGain(1.5, 0.4, 30)``, current L).
    """

    gain_zero: float = field(
        1.5, "λ0: gain at zero error [1/s] (>= gain_inf)", unit="1/s", bounds=(0.0, 1e3)
    )
    gain_inf: float = field(
        0.4, "λ∞: gain for a large error [1/s]", unit="1/s", positive=True, bounds=(0.0, 1e3)
    )
    gain_slope: float = field(
        30.0, "λ'0: slope of the gain at zero error [1/s]", unit="1/s", bounds=(0.0, 1e6)
    )
    interaction: InteractionMatrixType = field(
        InteractionMatrixType.CURRENT,
        "interaction matrix: 'current', 'desired' or 'mean'",
        choices=tuple(InteractionMatrixType),
    )
    pinv_threshold: float = field(
        1e-6,
        "singular values below this fraction of the largest are dropped in L⁺ [-]",
        bounds=(0.0, 0.5),
    )
    max_linear_speed: float = field(
        0.25, "largest camera linear speed commanded [m/s]", unit="m/s", bounds=(1e-6, 5.0)
    )
    max_angular_speed: float = field(
        1.0, "largest camera angular speed commanded [rad/s]", unit="rad/s", bounds=(1e-6, 10.0)
    )
    feedforward_rank: int = field(
        4,
        "the feed-forward term acts along this many best-observed directions of L (4 points: "
        "x, y, z, yaw; the two tilts, ~1/1000 of the largest singular value for a small "
        "marker, would amplify the rate estimate's noise) [-]",
        choices=(1, 2, 3, 4, 5, 6),
    )
    smooth_start_mu: float = field(
        0.0,
        "μ of the smooth start (Mansard & Chaumette), 0 for none, ViSP uses 4 [1/s]",
        unit="1/s",
        bounds=(0.0, 1e3),
    )

    def __post_init__(self) -> None:
        try:  # a name read from TOML becomes the enum
            object.__setattr__(self, "interaction", InteractionMatrixType(self.interaction))
        except ValueError:
            names = ", ".join(repr(t.value) for t in InteractionMatrixType)
            raise self.error(
                "interaction", f"= {self.interaction!r} is not one of {names}"
            ) from None
        super().__post_init__()

    def check(self) -> None:
        try:
            self.gain()  # the gain schedule's own rule between gain_zero and gain_inf
        except ConfigError as e:
            raise self.error(e.field, e.problem) from None

    def gain(self) -> AdaptiveGain:
        """The gain schedule these parameters describe."""
        return AdaptiveGain(self.gain_zero, self.gain_inf, self.gain_slope)


@dataclass(frozen=True)
class IbvsResult:
    """One evaluation of the law.

    Attributes:
        twist: camera twist [v; w] (6,) in the camera frame [m/s, rad/s], after speed limiting.
        error: e = s − s* (2n,) in normalised coordinates [-].
        rms_px: root mean square over points of the pixel distance ‖s_i − s*_i‖ [px].
        interaction: the interaction matrix L (2n, 6) at the current features and depths
            (what turns a camera twist into the error rate it causes).
        feedforward: the feed-forward part of the twist, ``−L⁺ ∂e/∂t`` (6,) [m/s, rad/s]
            (zeros for the proportional law): the target's own motion as the camera sees it.
        max_px: largest pixel distance of a point from its reference [px].
        gain: λ used [1/s].
        speed_scaled: whether the twist was scaled down to the speed limits.
    """

    twist: np.ndarray
    error: np.ndarray
    interaction: np.ndarray
    feedforward: np.ndarray
    rms_px: float
    max_px: float
    gain: float
    speed_scaled: bool


def pixel_error(s_px: np.ndarray, s_star_px: np.ndarray) -> tuple[float, float]:
    """RMS over points and maximum of the pixel distances between two (n, 2) feature sets [px]."""
    d = np.linalg.norm(np.asarray(s_px, float) - np.asarray(s_star_px, float), axis=1)
    return float(np.sqrt(np.mean(d * d))), float(np.max(d))


def limit_twist(
    twist: np.ndarray, max_linear: float, max_angular: float
) -> tuple[np.ndarray, bool]:
    """Scale a twist uniformly (direction kept) so that ‖v‖ <= max_linear [m/s] and
    ‖w‖ <= max_angular [rad/s]; returns the twist and whether it was scaled."""
    t = np.asarray(twist, dtype=float)
    ratio = max(np.linalg.norm(t[:3]) / max_linear, np.linalg.norm(t[3:]) / max_angular)
    if ratio > 1.0:
        return t / ratio, True
    return t.copy(), False


class IbvsController:
    """Point-feature IBVS for an eye-in-hand camera: features and reference in, camera twist out.

    The smooth start (``smooth_start_mu > 0``) remembers ``L⁺e`` and the time of the first
    :meth:`compute` after construction or :meth:`reset`, and subtracts its decaying copy so the
    command starts from zero instead of jumping.

    Args:
        config: law parameters.
    """

    def __init__(self, config: IbvsConfig | None = None) -> None:
        self.config = IbvsConfig() if config is None else config
        self._gain = self.config.gain()
        self._t0: float | None = None
        self._initial: np.ndarray | None = None  # L⁺e at the first step, for the smooth start

    def reset(self) -> None:
        """Start a new servo task (re-arms the smooth start)."""
        self._t0 = None
        self._initial = None

    def compute(
        self,
        s_px: np.ndarray,
        s_star_px: np.ndarray,
        Z: np.ndarray,
        K: np.ndarray,
        t: float,
        Z_star: np.ndarray | None = None,
        *,
        target_rate: np.ndarray | None = None,
        latency_s: float = 0.0,
        camera_since: np.ndarray | None = None,
    ) -> IbvsResult:
        """Camera twist that drives the features ``s`` to the reference ``s*``.

        Args:
            s_px: current features (n, 2) [px].
            s_star_px: reference features (n, 2) [px], same order.
            Z: current depth of each point in the camera frame (n,) [m] (e.g. from the marker
                pose, :func:`point_depths`).
            K: camera matrix (3, 3) [px].
            t: robot clock [s]; only differences to the first call matter (smooth start).
            Z_star: depths at the reference (n,) [m] for DESIRED and MEAN; defaults to Z.
            target_rate: the target's own feature-error rate ``∂e/∂t`` (2n,) [1/s] to feed
                forward (the tracking law, see the module docstring); None: the
                proportional law.
            latency_s: age of the features when the command acts [s]; with ``target_rate``
                the error is predicted that far ahead.
            camera_since: the camera's displacement since the frame was exposed, as a twist
                times time in the camera frame of that moment (6,) [m, rad]; the error is
                predicted by ``L`` times it (the camera's own part over the latency).

        Returns:
            The twist and error metrics.

        Raises:
            SensorError: shapes disagree, fewer than 3 points (a 6-DoF twist is not
                determined by fewer), or bad depths.
        """
        s = np.asarray(s_px, dtype=float)
        s_star = np.asarray(s_star_px, dtype=float)
        if s.ndim != 2 or s.shape[1] != 2 or s.shape != s_star.shape:
            raise SensorError(
                f"features must be matching (n, 2) arrays, got {s.shape} and {s_star.shape}"
            )
        if s.shape[0] < 3:
            raise SensorError(f"IBVS needs at least 3 points, got {s.shape[0]}")
        if not (np.all(np.isfinite(s)) and np.all(np.isfinite(s_star))):
            raise SensorError("features contain NaN or inf")
        x = normalise(s, K)
        x_star = normalise(s_star, K)
        e = feature_error(s, s_star, K)
        kind = self.config.interaction
        z_star = Z if Z_star is None else Z_star
        L_now = interaction_matrix(x, Z)
        if kind is InteractionMatrixType.CURRENT:
            L = L_now
        elif kind is InteractionMatrixType.DESIRED:
            L = interaction_matrix(x_star, z_star)
        else:
            L = 0.5 * (L_now + interaction_matrix(x_star, z_star))
        Lp = np.linalg.pinv(L, rcond=self.config.pinv_threshold)  # (6, 2n)
        lam = self._gain(e)
        v_ff = np.zeros(6)
        e_now = e
        if camera_since is not None:
            d = np.asarray(camera_since, dtype=float)
            if d.shape != (6,) or not np.all(np.isfinite(d)):
                raise SensorError(f"camera_since must be a finite (6,) twist, got {d.shape}")
            e_now = e + L_now @ d
        if target_rate is None:
            v = -lam * (Lp @ e_now)
        else:
            check_value("latency_s", latency_s, bounds=(0.0, 1.0), unit="s")
            rate = np.asarray(target_rate, dtype=float)
            if rate.shape != e.shape or not np.all(np.isfinite(rate)):
                raise SensorError(f"target_rate must be finite and {e.shape}, got {rate.shape}")
            U, sv, Vt = np.linalg.svd(L, full_matrices=False)
            k = min(self.config.feedforward_rank, int(np.sum(sv > sv[0] * 1e-12)))
            Lp_ff = (Vt[:k].T / sv[:k]) @ U[:, :k].T  # (6, 2n): L⁺ on the best k directions
            v_ff = -(Lp_ff @ rate)
            v = -lam * (Lp @ (e_now + latency_s * rate)) + v_ff
        mu = self.config.smooth_start_mu
        if mu > 0.0:
            if self._initial is None:
                self._t0, self._initial = float(t), Lp @ e
            assert self._t0 is not None
            v = v + lam * self._initial * math.exp(-mu * max(0.0, float(t) - self._t0))
        v, scaled = limit_twist(v, self.config.max_linear_speed, self.config.max_angular_speed)
        rms, mx = pixel_error(s, s_star)
        return IbvsResult(
            twist=v,
            error=e,
            interaction=L_now,
            feedforward=v_ff,
            rms_px=rms,
            max_px=mx,
            gain=lam,
            speed_scaled=scaled,
        )


# --- robot step --------------------------------------------------------------------------------
def camera_to_tcp_twist(
    tcp_T_cam: np.ndarray, base_T_tcp: np.ndarray, v_cam: np.ndarray
) -> np.ndarray:
    """TCP twist in the base frame for a camera twist, camera rigidly fixed to the TCP.

    With ``tcp_T_cam = (R, p)`` the camera's body twist ``[v_c; w_c]`` moves the TCP origin with
    ``v_t = R v_c + p × (R w_c)`` and ``w_t = R w_c`` in the TCP frame (the adjoint of
    ``tcp_T_cam``); rotating both by ``base_R_tcp`` gives the base-aligned twist at the TCP origin,
    the convention of :meth:`Kinematics.jacobian`.

    Args:
        tcp_T_cam: hand-eye transform (4, 4).
        base_T_tcp: current TCP pose (4, 4).
        v_cam: camera twist [v; w] (6,) in the camera frame [m/s, rad/s].

    Returns:
        TCP twist [v; w] (6,): velocity of the TCP origin and angular velocity, both in base
        coordinates [m/s, rad/s].
    """
    R = np.asarray(base_T_tcp, dtype=float)[:3, :3]
    rot = np.zeros((6, 6))
    rot[:3, :3] = R
    rot[3:, 3:] = R
    return rot @ adjoint(np.asarray(tcp_T_cam, dtype=float)) @ np.asarray(v_cam, dtype=float)


@dataclass(frozen=True)
class StepInfo:
    """What bounded a constrained joint step.

    Attributes:
        fraction: fraction of the (speed-limited) step taken, 1, 1/2, 1/4, ... or 0 when held.
        velocity_scaled: q̇ was scaled down into the joint velocity limits.
        joint_limit: a longer step was refused because it left the joint position limits
            (shrunk by the margin).
        collision: a longer step was refused because it left Q_c.
        limiting_joints: indices of joints that would have crossed a limit.
        collision_pair: name of the closest robot~obstacle pair of the refused step ('' if none).
        min_distance: distance to the nearest obstacle at the returned q [m].
    """

    fraction: float
    velocity_scaled: bool
    joint_limit: bool
    collision: bool
    limiting_joints: tuple[int, ...]
    collision_pair: str
    min_distance: float

    @property
    def held(self) -> bool:
        """No motion was commanded."""
        return self.fraction == 0.0

    @property
    def bounds(self) -> tuple[str, ...]:
        """Names of the constraints that were active: 'velocity', 'joint_limit', 'collision'."""
        names = ("velocity", "joint_limit", "collision")
        flags = (self.velocity_scaled, self.joint_limit, self.collision)
        return tuple(n for n, f in zip(names, flags, strict=True) if f)


def _limits_ok(kin: Kinematics, q: np.ndarray, q_next: np.ndarray, margin: float) -> np.ndarray:
    """Per joint: whether q_next respects the limits. Inside the margin band a joint may still
    move if it does not get closer to the bound, so a robot started there is not trapped."""
    lo, hi = kin.q_min + margin, kin.q_max - margin
    inside = (q_next >= lo) & (q_next <= hi)
    hard = (q_next >= kin.q_min) & (q_next <= kin.q_max)
    not_worse = ((q_next >= q) | (q_next >= lo)) & ((q_next <= q) | (q_next <= hi))
    return inside | (hard & not_worse)


def constrained_joint_step(
    kin: Kinematics,
    q: np.ndarray,
    tcp_twist_base: np.ndarray,
    dt: float,
    qd_scale: float = 1.0,
    *,
    limit_margin: float = 0.05,
    damping: float = 1e-2,
    halvings: int = 3,
    qd_prev: np.ndarray | None = None,
    qdd_max: float | None = None,
) -> tuple[np.ndarray, np.ndarray, StepInfo]:
    """One step ``q_{k+1} = q_k + δ q̇_k`` under eqs. (4)-(7): Q_c, joint position and velocity
    limits.

    ``q̇`` realises the TCP twist by damped least squares and is scaled uniformly into
    ``qd_scale · qd_max``; given ``qd_prev`` and ``qdd_max``, its change from ``qd_prev`` is then
    scaled uniformly so that no joint accelerates faster than ``qdd_max`` over ``dt``.
    The step is accepted only when the end point is within the joint
    limits shrunk by ``limit_margin`` and in Q_c (``kin.in_collision`` is false); otherwise
    half, a quarter, ... of it is tried, and if none is admissible the robot holds (q̇ = 0).
    Only the end point is checked, so keep ``dt · |q̇|`` small against ``kin.safety_margin``.

    If ``q`` itself is outside Q_c, a step is accepted only if it increases the distance to the
    obstacles (so the arm can back out); if a joint is inside the margin band it may move only
    away from its bound. The returned q is therefore never outside the joint limits, and never
    outside Q_c unless the given q already was.

    Args:
        kin: kinematic model with the cell's obstacles.
        q: current joint positions (6,) [rad].
        tcp_twist_base: desired TCP twist [v; w] (6,), base frame [m/s, rad/s].
        dt: step duration δ [s].
        qd_scale: fraction of the joint speed limits allowed, in (0, 1] [-].
        limit_margin: distance kept from the joint position limits [rad].
        damping: damping of the least-squares inverse [-] (m or rad units of the twist).
        halvings: number of times a refused step is halved before holding.
        qd_prev: the joint velocities of the previous step (6,) [rad/s], for the acceleration
            limit (a refused step still halves or holds: the constraints have the last word).
        qdd_max: largest joint acceleration [rad/s²]; None: unlimited.

    Returns:
        (q_next (6,) [rad], q̇ (6,) [rad/s] actually applied, info).

    Raises:
        ConfigError: dt, qd_scale, limit_margin, damping or halvings out of range.
    """
    check_value("dt", dt, bounds=(1e-6, 1.0), unit="s")
    check_value("qd_scale", qd_scale, bounds=(1e-6, 1.0))
    check_value("limit_margin", limit_margin, bounds=(0.0, 1.0), unit="rad")
    check_value("damping", damping, bounds=(0.0, 1.0))
    check_value("halvings", halvings, bounds=(0, 20), integer=True)
    q = np.asarray(q, dtype=float)
    twist = np.asarray(tcp_twist_base, dtype=float)
    if q.shape != (6,) or twist.shape != (6,):
        raise ConfigError(f"q and tcp_twist_base must be (6,), got {q.shape} and {twist.shape}")
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(twist))):
        raise ConfigError("q and tcp_twist_base must be finite")
    qd_raw = kin.dls(q, twist, damping)
    qd = kin.clip_velocity(qd_raw, qd_scale)
    if qdd_max is not None and qd_prev is not None:
        check_value("qdd_max", qdd_max, bounds=(1e-6, 1e4), unit="rad/s²")
        prev = np.asarray(qd_prev, dtype=float)
        if prev.shape != (6,) or not np.all(np.isfinite(prev)):
            raise ConfigError(f"qd_prev must be finite and (6,), got {prev.shape}")
        change = qd - prev
        ratio = float(np.max(np.abs(change))) / (qdd_max * dt)
        if ratio > 1.0:
            qd = prev + change / ratio
    velocity_scaled = bool(np.any(np.abs(qd - qd_raw) > 1e-12))
    d_now, _ = kin.min_distance(q)
    start_free = d_now >= kin.safety_margin
    joint_limit = False
    collision = False
    limiting: set[int] = set()
    pair = ""
    fraction = 1.0
    for _ in range(halvings + 1):
        q_try = q + fraction * dt * qd
        ok = _limits_ok(kin, q, q_try, limit_margin)
        if not np.all(ok):
            joint_limit = True
            limiting.update(int(i) for i in np.flatnonzero(~ok))
        else:
            d, name = kin.min_distance(q_try)
            free = d >= kin.safety_margin if start_free else d > d_now
            if free:
                info = StepInfo(
                    fraction,
                    velocity_scaled,
                    joint_limit,
                    collision,
                    tuple(sorted(limiting)),
                    pair,
                    d,
                )
                return q_try, fraction * qd, info
            collision = True
            pair = name
        fraction *= 0.5
    info = StepInfo(
        0.0, velocity_scaled, joint_limit, collision, tuple(sorted(limiting)), pair, d_now
    )
    return q.copy(), np.zeros(6), info
