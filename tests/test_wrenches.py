"""Wrench arithmetic on seeded random frames: the matrix form of the wrench transform is the
transform, its inverse brings the wrench back, cross3 is the cross product, and the power
f·v + m·w of a wrench on a twist is the same in both frames."""

from __future__ import annotations

import numpy as np

from tendtree.skills.transforms import (
    adjoint,
    cross3,
    exp6,
    inv_T,
    wrench_matrix,
    wrench_transform,
)


def _frames(n: int, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [exp6(np.r_[rng.normal(0.0, 0.3, 3), rng.normal(0.0, 1.0, 3)]) for _ in range(n)]


def test_wrench_matrix_is_the_wrench_transform_and_inverts():
    rng = np.random.default_rng(1)
    for T in _frames(200, 2):
        w = rng.normal(0.0, 10.0, 6)
        np.testing.assert_allclose(wrench_matrix(T) @ w, wrench_transform(T, w), atol=1e-12)
        np.testing.assert_allclose(wrench_matrix(inv_T(T)) @ wrench_matrix(T) @ w, w, atol=1e-11)


def test_power_is_frame_independent():
    rng = np.random.default_rng(3)
    for T in _frames(200, 4):  # T = a_T_b
        w_b, twist_b = rng.normal(0.0, 5.0, 6), rng.normal(0.0, 1.0, 6)
        w_a, twist_a = wrench_matrix(T) @ w_b, adjoint(T) @ twist_b
        assert np.isclose(w_a @ twist_a, w_b @ twist_b, atol=1e-10)


def test_cross3_is_the_cross_product():
    rng = np.random.default_rng(5)
    for a, b in rng.normal(0.0, 3.0, (500, 2, 3)):
        np.testing.assert_allclose(cross3(a, b), np.cross(a, b), atol=1e-13)
