"""Pixel noise drawn from its exact discrete distribution: the offsets' table is the quantised
CDF of floor(σ·z), and noisy images match, level by level, those of a float normal per pixel
truncated to 8 bits (the camera model), saturating at 0 and 255."""

from __future__ import annotations

from statistics import NormalDist

import numpy as np
import pytest

from tendtree.sim.pixel_noise import PixelNoise, offset_table


@pytest.mark.parametrize("sigma", [0.5, 2.0, 7.3])
def test_table_is_the_quantised_cdf_of_the_offsets(sigma):
    table = offset_table(sigma)
    assert table.shape == (65536,) and np.all(np.diff(table) >= 0)
    ks, counts = np.unique(table, return_counts=True)
    nd = NormalDist()
    for k, c in zip(ks, counts, strict=True):
        p = nd.cdf((k + 1) / sigma) - nd.cdf(k / sigma)
        assert c / 65536 == pytest.approx(p, abs=2 / 65536)
    # the tails left out weigh less than one level each
    assert nd.cdf(ks[0] / sigma) < 1 / 65536 and 1 - nd.cdf((ks[-1] + 1) / sigma) < 1 / 65536


def _float_model(image: np.ndarray, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """The camera model written out: a float32 normal per value, added, clipped, truncated."""
    noise = rng.standard_normal(image.shape, dtype=np.float32) * np.float32(sigma)
    return np.clip(noise + image, 0, 255).astype(np.uint8)


@pytest.mark.parametrize("sigma", [0.5, 2.0])
@pytest.mark.parametrize("level", [0, 1, 128, 254, 255])
def test_noisy_levels_are_distributed_as_the_float_model(sigma, level):
    image = np.full((400, 500, 3), level, np.uint8)  # 600 000 values
    ours = PixelNoise(sigma, np.random.default_rng(1))(image)
    ref = _float_model(image, sigma, np.random.default_rng(2))
    n = image.size
    h_ours = np.bincount(ours.ravel(), minlength=256) / n
    h_ref = np.bincount(ref.ravel(), minlength=256) / n
    # binomial sampling noise of both histograms (5 sigma), plus the CDF quantisation
    tol = 5 * np.sqrt(2 * np.maximum(h_ref, 1 / n) / n) + 2 / 65536
    assert np.all(np.abs(h_ours - h_ref) <= tol)


def test_no_noise_returns_a_copy_and_the_generator_is_the_cameras_own():
    image = np.arange(60, dtype=np.uint8).reshape(4, 5, 3)
    out = PixelNoise(0.0, np.random.default_rng(0))(image)
    assert np.array_equal(out, image) and out is not image
    a = PixelNoise(1.0, np.random.default_rng(5))(image)
    b = PixelNoise(1.0, np.random.default_rng(5))(image)
    assert np.array_equal(a, b) and a.dtype == np.uint8


@pytest.mark.parametrize("sigma", [0.5, 2.0, 20.0, 40.0])
def test_noisy_image_is_the_int16_formula_on_the_same_draws(sigma):
    """clip(img + table[u], 0, 255) with the table in int16, on the generator's same uint16 draws
    (the camera keeps its offsets in int8 when they fit)."""
    img = np.random.default_rng(1).integers(0, 256, (48, 64, 3), dtype=np.uint8)
    img[0, :, :] = (0, 255, 128)  # both clip edges
    got = PixelNoise(sigma, np.random.default_rng(9))(img)
    u = np.random.default_rng(9).integers(0, 1 << 16, img.shape, dtype=np.uint16)
    expected = np.clip(img.astype(np.int16) + offset_table(sigma)[u], 0, 255).astype(np.uint8)
    assert got.dtype == np.uint8 and np.array_equal(got, expected)
    assert np.mean(got != img) > 0.3
