"""Gaussian pixel noise on 8-bit images, drawn from its exact discrete distribution.

The camera adds white Gaussian noise of standard deviation σ [grey levels] to the rendered
image and stores 8 bits: ``out = clip(trunc(img + σ·z), 0, 255)``. As ``img`` is an integer,
that is ``clip(img + k, 0, 255)`` with the integer offset ``k = floor(σ·z)``, whose distribution
is ``P(k) = Φ((k + 1)/σ) − Φ(k/σ)``. Drawing k directly (a 16-bit uniform looked up in the
inverse of that CDF) gives the same images in distribution as drawing a float normal per pixel
and channel, for a fifth of the cost (a float32 normal draw per value was half the price of a
640×480 frame).

The quantisation of the CDF to 2⁻¹⁶ moves each probability by at most 1.6e-5; the far tails,
each below 2⁻¹⁶ in all (beyond about 4.3σ), are not drawn.
"""

from __future__ import annotations

import math
from statistics import NormalDist

import numpy as np

_LEVELS = 1 << 16


def offset_table(sigma: float) -> np.ndarray:
    """The inverse CDF of k = floor(σ·z) on 2¹⁶ equally likely levels: (65536,) int16."""
    if not sigma > 0.0:
        return np.zeros(_LEVELS, np.int16)
    ks = np.arange(math.floor(-6.0 * sigma) - 1, math.ceil(6.0 * sigma) + 1)
    normal = NormalDist()
    counts = np.array([round(normal.cdf((k + 1) / sigma) * _LEVELS) for k in ks])
    counts[-1] = _LEVELS
    return np.repeat(ks, np.diff(np.r_[0, counts])).astype(np.int16)


class PixelNoise:
    """Adds the camera's pixel noise to 8-bit images.

    Args:
        sigma: standard deviation of the noise [grey levels 0-255].
        rng: the camera's own generator (reading the camera must not change the physics).
    """

    def __init__(self, sigma: float, rng: np.random.Generator) -> None:
        self.sigma = float(sigma)
        table = offset_table(self.sigma)
        # the offsets as int8 when they fit (σ up to ~20): the lookup writes a quarter of the
        # bytes, and it was half the cost of the noise
        small = table.size == 0 or (table.min() >= -128 and table.max() <= 127)
        self._table = table.astype(np.int8) if small else table
        self._rng = rng

    def __call__(self, image: np.ndarray) -> np.ndarray:
        """A noisy copy of ``image`` (uint8, any shape)."""
        if self.sigma <= 0.0:
            return image.copy()
        u = self._rng.integers(0, _LEVELS, image.shape, dtype=np.uint16)
        out = image.astype(np.int16)
        out += np.take(self._table, u)
        np.clip(out, 0, 255, out=out)
        return out.astype(np.uint8)
