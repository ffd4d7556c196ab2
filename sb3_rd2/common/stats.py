"""Confidence intervals of the reported figures: Wilson for success rates, Student t for means over seeds."""

from __future__ import annotations

import math
from collections.abc import Sequence

# Two-sided 95 % quantiles of Student's t for 1..30 degrees of freedom; beyond that the normal 1.96 is within 2 %.
_T_975 = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131,
          2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042)  # fmt: skip


def t_interval(values: Sequence[float]) -> tuple[float, float, float]:
    """Mean and 95 % Student-t confidence interval of the mean of ``values`` (NaN values ignored).

    :param values: one value per independent run (seed)
    :return: ``(mean, low, high)``; a single value gives a zero-width interval, no value gives NaNs
    """
    finite = [value for value in values if not math.isnan(value)]
    if not finite:
        return math.nan, math.nan, math.nan
    mean = sum(finite) / len(finite)
    if len(finite) == 1:
        return mean, mean, mean
    variance = sum((value - mean) ** 2 for value in finite) / (len(finite) - 1)
    dof = len(finite) - 1
    half = (_T_975[dof - 1] if dof <= len(_T_975) else 1.96) * math.sqrt(variance / len(finite))
    return mean, mean - half, mean + half


def wilson_interval(successes: float, trials: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95 % for the default ``z``).

    :param successes: number of successes (a float is accepted for rates times episode counts)
    :param trials: number of trials; 0 gives ``(nan, nan)``
    :param z: the standard normal quantile of the interval's level
    """
    if trials <= 0:
        return math.nan, math.nan
    p = successes / trials
    denominator = 1 + z**2 / trials
    centre = (p + z**2 / (2 * trials)) / denominator
    half = z * math.sqrt(p * (1 - p) / trials + z**2 / (4 * trials**2)) / denominator
    return max(0.0, centre - half), min(1.0, centre + half)
