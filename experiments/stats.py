"""Confidence intervals of success rates (a bench's rows, a population's cells)."""

from __future__ import annotations

import math

#: Two-sided 95 % normal quantile.
Z95 = 1.959963984540054


def wilson_interval(successes: int, trials: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95 % by default).

    Unlike the normal approximation it stays inside [0, 1] and is not degenerate at 0 or n
    successes: 20/20 gives [0.839, 1.0], 500/500 gives [0.992, 1.0].

    Args:
        successes: k, 0 <= k <= n.
        trials: n >= 1.
        z: the normal quantile of the confidence level.

    Raises:
        ValueError: k outside [0, n] or n < 1.
    """
    if trials < 1 or not 0 <= successes <= trials:
        raise ValueError(f"need 0 <= successes <= trials and trials >= 1, got {successes}/{trials}")
    p = successes / trials
    z2n = z * z / trials
    centre = (p + z2n / 2) / (1 + z2n)
    half = z * math.sqrt(p * (1 - p) / trials + z2n / (4 * trials)) / (1 + z2n)
    return max(0.0, centre - half), min(1.0, centre + half)


#: Two-sided 95 % quantiles of Student's t by degrees of freedom (1-30).
_T95 = (
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228,
    2.201, 2.179, 2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086,
    2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
)  # fmt: skip


def mean_interval(values: list[float]) -> tuple[float, float, float]:
    """Mean of ``values`` and its 95 % Student-t interval ``(mean, low, high)`` (the values
    taken as independent draws of a roughly normal quantity; beyond 31 values the normal
    quantile). One value: its interval is itself (nothing to say about the spread).

    Raises:
        ValueError: no values, or one that is not finite.
    """
    n = len(values)
    if n < 1 or not all(math.isfinite(v) for v in values):
        raise ValueError(f"need at least one finite value, got {values!r}")
    mean = sum(values) / n
    if n == 1:
        return mean, mean, mean
    sd = math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1))
    half = (_T95[n - 2] if n - 1 <= len(_T95) else Z95) * sd / math.sqrt(n)
    return mean, mean - half, mean + half
