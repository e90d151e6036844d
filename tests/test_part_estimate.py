"""The part's grasp estimate after an insertion: the cup's lateral compliance it undoes, fitted
from measured deflections, finds the part within the bore's play at a turned holder."""

from __future__ import annotations

import numpy as np
import pytest

from tendtree.skills.errors import ConfigError
from tendtree.skills.part_estimate import CupCompliance, fit_lateral_compliance


def test_the_fit_recovers_a_known_compliance_from_noisy_deflections() -> None:
    rng = np.random.default_rng(3)
    w = np.zeros((30, 6))
    w[:, :3] = rng.uniform(-12.0, 12.0, (30, 3))
    w[:, 3:] = rng.normal(0.0, 0.05, (30, 3))  # torques do not enter the model
    d = np.zeros((30, 3))
    d[:, :2] = -3.0e-4 * w[:, :2] + rng.normal(0.0, 5e-5, (30, 2))
    d[:, 2] = rng.normal(0.0, 1e-3, 30)  # nor does the axial compression
    c, rms = fit_lateral_compliance(w, d)
    assert c == pytest.approx(3.0e-4, rel=0.02)
    assert rms == pytest.approx(5e-5, rel=0.3)


@pytest.mark.parametrize(
    ("w", "d", "needle"),
    [
        (np.zeros((3, 5)), np.zeros((3, 3)), "needs"),
        (np.zeros((3, 6)), np.zeros((2, 3)), "needs"),
        (np.full((2, 6), np.nan), np.zeros((2, 3)), "finite"),
        (np.zeros((2, 6)), np.zeros((2, 3)), "no lateral force"),
    ],
)
def test_the_fit_refuses_samples_it_cannot_use(w: np.ndarray, d: np.ndarray, needle: str) -> None:
    with pytest.raises(ConfigError, match=needle):
        fit_lateral_compliance(w, d)


def test_after_insertions_at_a_turned_holder_the_estimate_finds_the_part() -> None:
    """A holder turned 30° and displaced 2-4 mm, eight seeded episodes: the part's grasp
    estimate written by the RRRL leaf is closer to the true re-grasp than the TCP itself on
    every episode whose cup was bent, closer than the compliance the leaves used before
    (2.5e-4 m/N) left it, and within the bore's diametral play (0.5 mm) on the median
    episode. (The shipped policy ends some searches with little lateral force on a cup still
    bent by the bore's friction: the lateral-force model cannot see that bending; the worst
    estimates are then 0.6-0.7 mm off.)"""
    pytest.importorskip("torch")
    from tendtree.experiments.cup_compliance import cup_sample, yawed_cell

    c = CupCompliance().lateral_m_per_n
    errors, bent = [], 0
    for seed in range(8):
        s = cup_sample(yawed_cell(seed, 30.0))
        assert s.success
        f, d = s.wrench_tcp[:2], s.displacement_tcp[:2]

        def error(k: float, f: np.ndarray = f, d: np.ndarray = d) -> float:
            return float(np.linalg.norm(d + k * f))  # the estimate's lateral error for k

        assert error(c) == pytest.approx(s.estimate_error_m, abs=5e-5)
        assert error(c) <= error(2.5e-4)
        if np.linalg.norm(d) > 0.5e-3:  # the cup was bent: the estimate had work to do
            bent += 1
            assert error(c) < error(0.0)
        errors.append(s.estimate_error_m)
    assert bent >= 4
    assert float(np.median(errors)) < 0.5e-3
