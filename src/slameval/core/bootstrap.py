"""How sure an RMSE is: a moving block bootstrap of the per-pose errors (issue 13, point 2).

Per-pose errors of a trajectory are correlated in time (a drifting estimate is wrong in the same
direction for many poses), so resampling single errors would give far too narrow an interval.
:func:`rmse_interval` resamples blocks of consecutive errors instead (Kuensch 1989, the moving
block bootstrap) and takes the percentile interval of sqrt(mean e*^2) over the resamples.

The block length comes from the autocorrelation of the squared errors x = e^2 (the RMSE is a
function of their mean), by Politis and White's automatic rule (2004) with the correction of
Patton, Politis and White (2009) for the circular / moving block bootstrap (:func:`block_length`):

- rho(k): the sample autocorrelation of x (by FFT, O(n log n));
- m: the smallest lag after which K_N = max(5, ceil(sqrt(log10 n))) consecutive |rho| stay
  below 2 sqrt(log10(n) / n); M = min(2 m, ceil(sqrt(n)) + K_N);
- with the flat-top window lambda(t) = 1 (|t| <= 1/2), 2 (1 - |t|) (1/2 < |t| <= 1), 0 beyond,
  and the autocovariances R(k): G = sum_{|k| <= M} lambda(k / M) |k| R(k),
  g = sum_{|k| <= M} lambda(k / M) R(k), D = 4/3 g^2;
- b = ceil((2 G^2 / D)^(1/3) n^(1/3)), within [1, min(3 sqrt(n), n / 3)].

The resampled means spread as for the long-run variance sum_{|k| < b} (1 - |k| / b) R(k), less
than the series' own when b is short against the correlation (Kuensch 1989); they are widened to
the flat-top sum over 2 M lags (by a factor of 1 to 2) and centred on the sample mean, which
brings the coverage of strongly correlated errors (AR(1), phi = 0.9, 2000 errors) from 88 % to
within a few points of the nominal 95 %.

For speed a resample holds at most MAX_BLOCKS blocks (b >= n / MAX_BLOCKS): at 100k errors of
white noise b = 10 instead of 1, which changes the interval by O(b / n). Resamples draw their
block starts uniformly from the n - b + 1 possible ones (the last block cut to make n errors);
block sums come from cumulative sums of x, so a resample costs O(n / b). The interval is
the percentile interval of sqrt(mean e*^2).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from slameval.core.options import OptionError, option
from slameval.core.stats import quantile

DEFAULT_SEED = 0
RESAMPLES = 1000
MAX_BLOCKS = 500
_CHUNK_DRAWS = 4_000_000  # block starts drawn at once (32 MB of int64)


def ci_option() -> Any:
    """The ``ci`` option: the confidence level (%) of the RMSE's interval, None for none."""
    return option(None, "add the RMSE's confidence interval at this level (%), by a moving block bootstrap",
                  positive=True, maximum=99.9, unit="%", metavar="LEVEL", group="statistics")


def seed_option() -> Any:
    """The ``seed`` option of the bootstrap (a fixed default: the same interval every run)."""
    return option(DEFAULT_SEED, "random seed of the bootstrap", minimum=0, metavar="N", group="statistics")


def block_length(x: np.ndarray) -> int:
    """The moving block bootstrap's block length for the mean of ``x`` (see the module docstring)."""
    return _block_parameters(np.asarray(x, dtype=np.float64))[0]


def _flat_top_sum(acov: np.ndarray, m: int, weight_lags: bool = False) -> float:
    """sum_{|k| <= m} lambda(k / m) R(k) (times |k| with ``weight_lags``), the flat-top window."""
    if m == 0:
        return 0.0 if weight_lags else float(acov[0])
    k = np.arange(1, m + 1)
    t = k / m
    lam = np.where(t <= 0.5, 1.0, 2.0 * (1.0 - t))
    if weight_lags:
        return 2.0 * float(np.sum(lam * k * acov[1:m + 1]))
    return float(acov[0]) + 2.0 * float(np.sum(lam * acov[1:m + 1]))


def _block_parameters(x: np.ndarray) -> tuple[int, np.ndarray, int]:
    """(b, R, M) of Politis and White's rule for the series ``x``: the block length, the
    autocovariances R(k) (k = 0 .. n - 1) and the window M."""
    n = x.size
    if n < 4:
        return 1, np.zeros(max(n, 1)), 0
    xc = x - x.mean()
    size = 1 << int(2 * n - 1).bit_length()
    f = np.fft.rfft(xc, size)
    acov = np.fft.irfft(f * np.conj(f), size)[:n] / n
    if not acov[0] > 0:
        return 1, acov, 0
    rho = acov / acov[0]
    k_n = max(5, math.ceil(math.sqrt(math.log10(n))))
    m_max = math.ceil(math.sqrt(n)) + k_n
    bound = 2.0 * math.sqrt(math.log10(n) / n)
    small = np.abs(rho[1:min(m_max + k_n, n - 1) + 1]) < bound
    # small[j] is lag j + 1: m is the first lag after which k_n lags in a row are small
    run = np.convolve(small.astype(np.int64), np.ones(k_n, dtype=np.int64), mode="valid")
    hits = np.flatnonzero(run == k_n)
    m = int(hits[0]) if hits.size else m_max
    big_m = min(2 * m, m_max, n - 1)
    g = _flat_top_sum(acov, big_m)
    big_g = _flat_top_sum(acov, big_m, weight_lags=True)
    d = 4.0 / 3.0 * g * g
    if big_m == 0 or not d > 0 or big_g == 0.0:  # uncorrelated
        return 1, acov, big_m
    b_max = math.ceil(min(3.0 * math.sqrt(n), n / 3.0))
    b = math.ceil((2.0 * big_g * big_g / d) ** (1.0 / 3.0) * n ** (1.0 / 3.0))
    return int(min(max(b, 1), b_max)), acov, big_m


def rmse_interval(errors: np.ndarray, level: float, seed: int = DEFAULT_SEED,
                  resamples: int = RESAMPLES) -> tuple[float, float]:
    """(lo, hi): the ``level`` % interval of the RMSE sqrt(mean e^2) of ``errors`` by a moving block
    bootstrap with ``resamples`` resamples (see the module docstring); the same ``seed`` gives the
    same interval."""
    if not 0 < level < 100:
        raise OptionError("ci", f"must be a percentage between 0 and 100, got {level!r}")
    x = np.square(np.asarray(errors, dtype=np.float64).ravel())
    n = x.size
    if n == 0:
        raise ValueError("no error values")
    if n == 1 or not np.ptp(x) > 0:
        r = float(math.sqrt(x.mean()))
        return r, r
    b, acov, big_m = _block_parameters(x)
    b = max(b, math.ceil(n / MAX_BLOCKS))
    n_blocks = math.ceil(n / b)
    tail = n - (n_blocks - 1) * b  # the last block's length
    sums = np.zeros(n + 1)
    np.cumsum(x, out=sums[1:])
    block_sums = sums[b:] - sums[:-b]  # of the n - b + 1 blocks
    tail_sums = sums[tail:n - b + 1 + tail] - sums[:n - b + 1]
    rng = np.random.default_rng(seed)
    means = np.empty(resamples)
    per_chunk = max(1, _CHUNK_DRAWS // n_blocks)
    for start in range(0, resamples, per_chunk):
        rows = min(per_chunk, resamples - start)
        starts = rng.integers(0, n - b + 1, size=(rows, n_blocks))
        total = np.take(block_sums, starts[:, :-1]).sum(axis=1) + np.take(tail_sums, starts[:, -1])
        means[start:start + rows] = total / n
    # the resampled means spread as for a long-run variance sum_{|k| < b} (1 - |k| / b) R(k), short
    # of the series' own (the flat-top sum over 2 M lags): widen them to it (by 1 to 2 times), and
    # centre them on the sample mean
    lags = np.arange(1, b)
    mbb = float(acov[0]) + 2.0 * float(np.sum((1.0 - lags / b) * acov[1:b]))
    wide = _flat_top_sum(acov, min(2 * big_m, n - 1))
    widen = math.sqrt(wide / mbb) if mbb > 0 and wide > 0 else 1.0
    centred = float(x.mean()) + min(max(widen, 1.0), 2.0) * (means - means.mean())
    rmse = np.sqrt(np.maximum(centred, 0.0))
    alpha = (100.0 - level) / 200.0
    return quantile(rmse, alpha), quantile(rmse, 1.0 - alpha)
