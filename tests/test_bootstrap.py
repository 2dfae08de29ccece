"""The RMSE's moving block bootstrap interval (issue 13, point 2)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from slameval.core.bootstrap import DEFAULT_SEED, block_length, ci_option, rmse_interval, seed_option
from slameval.core.options import OptionError, check_options

SERIES = 200
LENGTH = 5000


def ar1(phi: float, n: int, count: int, seed: int) -> np.ndarray:
    """``count`` stationary AR(1) series of unit variance: e_t = phi e_{t-1} + sqrt(1 - phi^2) w_t,
    so that their true RMSE sqrt(E e^2) is 1."""
    rng = np.random.default_rng(seed)
    w = rng.normal(size=(count, n)) * np.sqrt(1 - phi**2)
    e = np.empty((count, n))
    e[:, 0] = rng.normal(size=count)
    for t in range(1, n):
        e[:, t] = phi * e[:, t - 1] + w[:, t]
    return e


@pytest.mark.parametrize("phi", [0.0, 0.5, 0.9])
def test_coverage_of_the_95_percent_interval_on_ar1_errors(phi):
    series = ar1(phi, LENGTH, SERIES, seed=int(phi * 10) + 1)
    inside = [lo <= 1.0 <= hi for lo, hi in (rmse_interval(e, 95, seed=i, resamples=500) for i, e in enumerate(series))]
    coverage = float(np.mean(inside))
    # nominal 95 %; the standard error of a coverage over 200 series is 1.5 points
    assert abs(coverage - 0.95) <= 0.04, coverage


def test_correlated_errors_get_longer_blocks_and_wider_intervals():
    white, mid, slow = (ar1(phi, 4000, 1, seed=5)[0] for phi in (0.0, 0.5, 0.95))
    assert block_length(white**2) <= 2 < block_length(mid**2) < block_length(slow**2)
    widths = [np.diff(rmse_interval(e, 95)).item() for e in (white, slow)]
    assert widths[1] > 2 * widths[0]


def test_reproducible_by_seed_and_around_the_rmse():
    e = np.abs(ar1(0.7, 3000, 1, seed=9)[0]) + 0.1
    rmse = float(np.sqrt(np.mean(e**2)))
    a, b = rmse_interval(e, 95), rmse_interval(e, 95, seed=DEFAULT_SEED)
    assert a == b and a != rmse_interval(e, 95, seed=1)
    lo, hi = a
    assert lo < rmse < hi
    lo90, hi90 = rmse_interval(e, 90)
    assert lo < lo90 < rmse < hi90 < hi


def test_edge_cases_and_the_level():
    assert rmse_interval(np.full(50, 0.2), 95) == (pytest.approx(0.2), pytest.approx(0.2))
    assert rmse_interval(np.array([3.0]), 95) == (3.0, 3.0)
    for bad in (0, 100, -5, 120):
        with pytest.raises(OptionError, match="`ci` must be a percentage"):
            rmse_interval(np.ones(10), bad)
    with pytest.raises(ValueError, match="no error values"):
        rmse_interval(np.array([]), 95)


def test_a_long_run_takes_at_most_max_blocks_per_resample():
    e = ar1(0.0, 100_000, 1, seed=2)[0]
    lo, hi = rmse_interval(e, 95)
    # white noise: the RMSE's standard error is about sqrt(Var(e^2) / n) / (2 RMSE) = sqrt(2 / n) / 2
    half = (hi - lo) / 2
    assert half == pytest.approx(1.96 * np.sqrt(2 / 100_000) / 2, rel=0.15)


def test_options_declared_once():
    @dataclass(frozen=True)
    class Opts:
        ci: float | None = ci_option()
        seed: int = seed_option()

        def __post_init__(self) -> None:
            check_options(self)

    assert Opts().ci is None and Opts().seed == DEFAULT_SEED and Opts(ci=95).ci == 95.0
    for bad in (0, 100, -1):
        with pytest.raises(OptionError, match="`ci`"):
            Opts(ci=bad)
    with pytest.raises(OptionError, match="`seed`"):
        Opts(seed=-1)
