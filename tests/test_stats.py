"""The confidence intervals of the reported figures (sb3_rd2.common.stats)."""

from __future__ import annotations

import math

import pytest

from sb3_rd2.common.stats import t_interval, wilson_interval


def test_t_interval():
    mean, low, high = t_interval([1.0, 2.0, 3.0])
    half = 4.303 * 1.0 / math.sqrt(3)  # t(0.975, 2 dof) * sd / sqrt(n)
    assert (mean, low, high) == pytest.approx((2.0, 2.0 - half, 2.0 + half), abs=1e-3)
    assert t_interval([5.0]) == (5.0, 5.0, 5.0)
    assert all(math.isnan(value) for value in t_interval([float("nan")]))


def test_wilson_interval():
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert wilson_interval(10, 10) == pytest.approx((0.7225, 1.0), abs=1e-4)
    low, high = wilson_interval(50, 100)
    assert low == pytest.approx(0.4038, abs=1e-4) and high == pytest.approx(0.5962, abs=1e-4)
    assert all(math.isnan(value) for value in wilson_interval(0, 0))
