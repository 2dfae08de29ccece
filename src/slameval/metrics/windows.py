"""Moving windows over sorted stamps (ns) or travelled distances (m): each pose's window bounds
(at least :data:`MIN_WINDOW_POSES` poses), the moving mean by cumulative sums, how many poses a
duration spans at the median period, and the variance of rows; shared by the diagnosis and
the motion outliers of a lone trajectory."""

from __future__ import annotations

import numpy as np

MIN_WINDOW_POSES = 5  # a moving-mean window holds at least this many poses


def window_bounds(x: np.ndarray, width: float | int) -> tuple[np.ndarray, np.ndarray]:
    """For sorted ``x``: [lo_i, hi_i) the indices with |x_j - x_i| <= width / 2, widened to at
    least MIN_WINDOW_POSES poses (centred) where the window holds fewer."""
    half = width // 2 if isinstance(width, int) else width / 2
    hi = np.searchsorted(x, x + half, side="right")
    # x_j < x_i - half exactly when hi_j <= i: lo_i = #{j: hi_j <= i}, by counting (no second search)
    lo = np.cumsum(np.bincount(hi, minlength=len(x) + 1)[:len(x)])
    small = hi - lo < MIN_WINDOW_POSES
    if small.any():
        k = MIN_WINDOW_POSES // 2
        idx = np.flatnonzero(small)
        lo[idx] = np.maximum(idx - k, 0)
        hi[idx] = np.minimum(idx + k + 1, len(x))
    return lo, hi


def moving_mean(values: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """mean_{lo_i <= j < hi_i} values[j] of (n, c) values, by cumulative sums: O(n)."""
    c = np.zeros((values.shape[0] + 1,) + values.shape[1:])
    np.cumsum(values, axis=0, out=c[1:])
    out: np.ndarray = (c[hi] - c[lo]) / (hi - lo)[:, None]
    return out


def variance(x: np.ndarray) -> float:
    """mean |x_i - mean x|^2 of (n, c) rows: mean |x_i|^2 - |mean x|^2."""
    mean = np.einsum("ij->j", x) / len(x)
    return float(np.einsum("ij,ij->", x, x)) / len(x) - float(mean @ mean)


def poses_per(period_ns: float, seconds: float, lo: int, hi: int, no_stamps: int) -> int:
    """How many poses ``seconds`` span at the median period ``period_ns``
    (:func:`~slameval.core.timestamps.median_period`), within [lo, hi]; ``no_stamps`` poses when
    there is no period (no stamps, or none increasing: 0)."""
    if not period_ns > 0:
        return no_stamps
    return int(np.clip(round(seconds * 1e9 / period_ns), lo, hi))
