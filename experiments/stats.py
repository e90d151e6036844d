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
