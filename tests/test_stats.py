"""Confidence intervals: the mean's Student-t interval."""

from __future__ import annotations

import math

import pytest

from tendtree.experiments.stats import mean_interval


def test_mean_interval_matches_the_t_quantile():
    mean, lo, hi = mean_interval([1.0, 2.0, 3.0, 4.0, 5.0])
    half = 2.776 * math.sqrt(2.5) / math.sqrt(5)  # t(0.975, 4) · s / √n
    assert mean == 3.0 and lo == pytest.approx(3.0 - half) and hi == pytest.approx(3.0 + half)
    assert mean_interval([7.0]) == (7.0, 7.0, 7.0)
    wide = mean_interval([0.0, 1.0])[2] - mean_interval([0.0, 1.0])[1]
    assert wide == pytest.approx(2 * 12.706 * math.sqrt(0.5) / math.sqrt(2))
    many = mean_interval([float(i % 2) for i in range(100)])  # beyond the table: normal
    assert many[2] - many[0] == pytest.approx(1.96 * math.sqrt(100 / 99 * 0.25) / 10, rel=1e-3)


@pytest.mark.parametrize("values", [[], [1.0, math.nan], [math.inf]])
def test_mean_interval_refuses_what_has_no_mean(values):
    with pytest.raises(ValueError, match="finite"):
        mean_interval(values)
