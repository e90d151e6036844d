"""Second-order Butterworth low-pass for multichannel signals (the paper's 9.37 Hz F/T filter)."""

from __future__ import annotations

import numpy as np

from tendtree.skills.errors import ConfigError

#: Cut-off of the paper's force-torque filter [Hz].
FT_CUTOFF_HZ = 9.37


class LowPass:
    """Discrete 2nd-order Butterworth low-pass (bilinear transform, pre-warped), one per channel.

    Args:
        cutoff_hz: cut-off frequency [Hz]; must be below half the sample rate.
        dt: sample period [s].
        channels: number of independent channels.
    """

    def __init__(self, cutoff_hz: float, dt: float, channels: int = 6) -> None:
        if not (dt > 0 and 0 < cutoff_hz < 0.5 / dt):
            raise ConfigError(
                f"low-pass cutoff {cutoff_hz} Hz must be in (0, {0.5 / dt}) Hz for dt={dt} s"
            )
        wc = np.tan(np.pi * cutoff_hz * dt)
        k1 = np.sqrt(2.0) * wc
        k2 = wc * wc
        a0 = 1.0 + k1 + k2
        self.b = np.array([k2, 2 * k2, k2]) / a0
        self.a = np.array([1.0, 2.0 * (k2 - 1.0) / a0, (1.0 - k1 + k2) / a0])
        self._a1, self._a2 = float(self.a[1]), float(self.a[2])
        self.b = tuple(float(v) for v in self.b)
        # the state as Python floats: for a handful of channels, list arithmetic costs a third
        # of a numpy expression's dispatch, with the same IEEE operations
        self._channels = int(channels)
        self._s1 = [0.0] * self._channels
        self._s2 = [0.0] * self._channels
        self._primed = False

    def reset(self, value: np.ndarray | None = None) -> None:
        """Reset the state; with a value, start at steady state on it."""
        if value is None:
            self._s1 = [0.0] * self._channels
            self._s2 = [0.0] * self._channels
            self._primed = False
        else:
            # transposed direct form II at rest on y = x = value
            v = np.broadcast_to(np.asarray(value, float), (self._channels,))
            s2 = (self.b[2] - self.a[2]) * v
            self._s1 = ((self.b[1] - self.a[1]) * v + s2).tolist()
            self._s2 = s2.tolist()
            self._primed = True

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Filter one sample (channels,) and return the filtered sample (a new array)."""
        return np.array(self.step(np.asarray(x, float).tolist()))

    def step(self, xs: list[float]) -> list[float]:
        """Filter one sample given as Python floats and return it as Python floats: what
        :meth:`__call__` does without the array conversions, for callers whose sample is a list
        already (the simulated wrist runs two filters on one reading every period)."""
        if len(xs) != self._channels:
            raise ValueError(f"LowPass expects {self._channels} channels, got {len(xs)}")
        if not self._primed:
            self.reset(np.array(xs))
        b0, b1, b2 = self.b
        a1, a2 = self._a1, self._a2
        if self._channels == 6:  # a wrench, every period: unrolled (half the loop's cost)
            x0, x1, x2, x3, x4, x5 = xs
            p0, p1, p2, p3, p4, p5 = self._s1
            q0, q1, q2, q3, q4, q5 = self._s2
            y0, y1, y2 = b0 * x0 + p0, b0 * x1 + p1, b0 * x2 + p2
            y3, y4, y5 = b0 * x3 + p3, b0 * x4 + p4, b0 * x5 + p5
            self._s1 = [
                b1 * x0 - a1 * y0 + q0,
                b1 * x1 - a1 * y1 + q1,
                b1 * x2 - a1 * y2 + q2,
                b1 * x3 - a1 * y3 + q3,
                b1 * x4 - a1 * y4 + q4,
                b1 * x5 - a1 * y5 + q5,
            ]
            self._s2 = [
                b2 * x0 - a2 * y0,
                b2 * x1 - a2 * y1,
                b2 * x2 - a2 * y2,
                b2 * x3 - a2 * y3,
                b2 * x4 - a2 * y4,
                b2 * x5 - a2 * y5,
            ]
            return [y0, y1, y2, y3, y4, y5]
        y, s1, s2 = [], [], []
        for xi, s1i, s2i in zip(xs, self._s1, self._s2, strict=False):  # length checked
            yi = b0 * xi + s1i
            y.append(yi)
            s1.append(b1 * xi - a1 * yi + s2i)
            s2.append(b2 * xi - a2 * yi)
        self._s1, self._s2 = s1, s2
        return y
