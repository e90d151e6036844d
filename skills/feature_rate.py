"""The target's own feature-error rate, estimated over the camera frames by a constant-velocity
Kalman filter: what the tracking IBVS law feeds forward.

With an eye-in-hand camera the feature error ``e = s − s*`` moves for two reasons, the camera's
own motion and the target's: ``ė = L v_c + ∂e/∂t`` (Chaumette & Hutchinson 2006, eq. (29)). The
camera's part is known (the camera twist actually applied over the last frame, from the joint
encoders), so the filter takes it as a control input and estimates the rest. Per feature
coordinate the state is ``x = [e, ∂e/∂t]`` with the discrete white-noise-acceleration model at
the frame period ``T``::

    e_{k+1}    = e_k + T ∂e/∂t_k + u_k          u_k = L v_c T   (the camera's own motion)
    ∂e/∂t_{k+1} = ∂e/∂t_k + w_k                 w: acceleration noise, spectral density q
    z_k        = e_k + n_k                       n: the corner noise, variance r

Every coordinate has the same model and the same measurement noise, so one 2×2 covariance serves
all ``2n`` of them (the gains are shared; the states are (2, 2n)). For a target moving at a
constant feature rate the filter's rate estimate is unbiased in steady state (the model is exact:
its lag on a ramp is zero), where a proportional law lags by ``ė/λ``.

Units: normalised image coordinates [-] and their rates [1/s]; ``q`` in [1/s³]
(normalised units²/s³; one normalised unit is about one metre at one metre's depth).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tendtree.skills.config_io import Config, check_value, field
from tendtree.skills.errors import SensorError


@dataclass(frozen=True)
class FeatureRateConfig(Config):
    """Noise model of the feature-rate filter (normalised image units)."""

    accel_noise: float = field(
        400.0,
        "q: spectral density of the target's feature acceleration [1/s³] (larger: follows "
        "changes of speed faster, noisier rate)",
        unit="1/s³",
        positive=True,
        bounds=(0.0, 1e7),
    )
    measurement_std: float = field(
        1e-3,
        "std of one feature coordinate's measurement, normalised [-] (≈ corner noise [px] / f)",
        positive=True,
        bounds=(0.0, 1.0),
    )
    initial_rate_std: float = field(
        1.0,
        "std of the rate before the first two frames [1/s]",
        unit="1/s",
        positive=True,
        bounds=(0.0, 1e3),
    )


class FeatureRateFilter:
    """Constant-velocity Kalman filter over the feature error, the camera's motion as its input.

    Call :meth:`update` once per processed frame; :attr:`rate` is the estimate of the target's
    feature-error rate ``∂e/∂t`` (2n,) [1/s] (zero until a second frame has arrived).

    Args:
        config: noise model.
    """

    def __init__(self, config: FeatureRateConfig | None = None) -> None:
        self.config = FeatureRateConfig() if config is None else config
        self.reset()

    def reset(self) -> None:
        """Forget the track (the features were lost, or a new task starts)."""
        self._x: np.ndarray | None = None  # (2, 2n): e, ∂e/∂t
        self._P = np.zeros((2, 2))
        self._t: float | None = None
        self.frames = 0

    @property
    def rate(self) -> np.ndarray:
        """Estimated target feature-error rate (2n,) [1/s]."""
        if self._x is None or self.frames < 2:
            return np.zeros(0 if self._x is None else self._x.shape[1])
        return self._x[1].copy()

    @property
    def rate_std(self) -> float:
        """The filter's own std of its rate estimate, per coordinate [1/s] (inf before two
        frames)."""
        return float(np.sqrt(self._P[1, 1])) if self.frames >= 2 else float("inf")

    @property
    def error(self) -> np.ndarray:
        """Filtered feature error (2n,) [-]."""
        if self._x is None:
            raise SensorError("the feature-rate filter has no frame yet")
        return self._x[0].copy()

    def predict_error(self, horizon_s: float, camera_rate: np.ndarray | None = None) -> np.ndarray:
        """The feature error ``horizon_s`` ahead [-]: the filtered error moved on by the target's
        rate and, when given, the camera's own contribution ``L v_c`` (2n,) [1/s]."""
        check_value("horizon_s", horizon_s, bounds=(0.0, 60.0), unit="s")
        e = self.error
        if self.frames >= 2:
            e = e + horizon_s * self._x[1]  # type: ignore[index]
        if camera_rate is not None:
            e = e + horizon_s * np.asarray(camera_rate, float)
        return e

    def update(self, t: float, error: np.ndarray, camera_rate: np.ndarray) -> np.ndarray:
        """Fold in one frame.

        Args:
            t: the frame's time on the robot clock [s].
            error: measured feature error e (2n,) [-].
            camera_rate: ``L v_c`` (2n,) [1/s], the error rate the camera's own motion caused
                over the interval since the previous frame (its mean twist).

        Returns:
            The rate estimate (2n,) [1/s].

        Raises:
            SensorError: shapes change within a track, non-finite values, or time going back.
        """
        z = np.asarray(error, dtype=float)
        u_rate = np.asarray(camera_rate, dtype=float)
        if z.ndim != 1 or u_rate.shape != z.shape:
            raise SensorError(
                f"error and camera_rate must be matching (2n,) arrays, got {z.shape} and "
                f"{u_rate.shape}"
            )
        if not (np.all(np.isfinite(z)) and np.all(np.isfinite(u_rate))):
            raise SensorError("feature error or camera rate contains NaN or inf")
        c = self.config
        r = c.measurement_std**2
        if self._x is None or self._t is None or self._x.shape[1] != z.size:
            if self._x is not None and self._x.shape[1] != z.size:
                raise SensorError(
                    f"the track has {self._x.shape[1]} coordinates, this frame {z.size}"
                )
            self._x = np.vstack([z, np.zeros_like(z)])
            self._P = np.diag([r, c.initial_rate_std**2])
            self._t, self.frames = float(t), 1
            return self.rate
        T = float(t) - self._t
        if T <= 0.0:
            raise SensorError(f"frame times must increase: {t} after {self._t}")
        F = np.array([[1.0, T], [0.0, 1.0]])
        Q = c.accel_noise * np.array([[T**3 / 3.0, T**2 / 2.0], [T**2 / 2.0, T]])
        x = F @ self._x
        x[0] += T * u_rate
        P = F @ self._P @ F.T + Q
        S = P[0, 0] + r
        K = P[:, 0] / S  # (2,)
        x = x + np.outer(K, z - x[0])
        P = P - np.outer(K, P[0, :])
        self._x, self._P, self._t = x, 0.5 * (P + P.T), float(t)
        self.frames += 1
        return self.rate
