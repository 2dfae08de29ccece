"""The motion outliers of a lone trajectory, for ``slameval info``: the step detector of the
diagnosis (:func:`~slameval.metrics.diagnosis_jumps.outstanding_steps`) on the trajectory's own
motion, the residual of each step against the local velocity predicted from its neighbours."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slameval.core.rotations import vector_norms
from slameval.core.stats import median
from slameval.core.timestamps import median_period
from slameval.metrics.diagnosis_jumps import (
    JUMP_NEIGHBOURS,
    MIN_SIDE,
    NEIGHBOUR_MIN_STEPS,
    NEIGHBOUR_S,
    outstanding_steps,
)
from slameval.metrics.windows import moving_mean, poses_per, window_bounds


@dataclass(frozen=True)
class MotionJumps:
    """Jumps of a lone trajectory's motion: for each, ``steps`` the step (pose i to i + 1) with its
    largest residual, ``size_m`` that residual (m) and ``ratio`` it in median residuals."""

    steps: tuple[int, ...]
    size_m: tuple[float, ...]
    ratio: tuple[float, ...]


MOTION_MEDIANS = 5.0  # a motion jump's residual is more than 5 median residuals (Gaussian noise: never) ...
MOTION_STEPS = 2.0  # ... at least twice the median step length ...
MOTION_S = 0.1  # ... and what the median speed covers in 0.1 s (a finely sampled path's glitches are not jumps)
RESOLUTION_STEPS = 10.0  # ... and ten times the data's resolution (its smallest coordinate change)
GAP_PERIODS = 10.0  # a step over more than this many median periods is a gap, not motion
TREND_S = 1.0  # the local velocity: over the steps within +-0.5 s ...
TREND_STEPS = 20  # ... or +-10 steps without stamps


def motion_outliers(positions: np.ndarray, stamps_ns: np.ndarray | None) -> MotionJumps:
    """Steps of ``positions`` (n, 3; sorted by stamp) that depart from the local motion.

    The step d_i = x_{i+1} - x_i over its interval h_i (1 without stamps, floored at the median
    interval) against the velocity of the other steps within +-0.5 s (+-10 steps without
    stamps): v_i = (sum_w d_j - d_i) / (sum_w h_j - h_i), residual r_i = d_i - v_i h_i; the events
    of :func:`outstanding_steps` on |r| (with MOTION_MEDIANS), the steps over and next to a gap
    (more than GAP_PERIODS median intervals) left out; kept where one step dominates its event
    (JUMP_NEIGHBOURS times any other step of it) and its residual is at least
    MOTION_STEPS median step lengths, what the median speed covers in MOTION_S, and RESOLUTION_STEPS
    times the data's resolution (the smallest non-zero change of a coordinate between poses)."""
    x = np.asarray(positions, dtype=np.float64)
    n = len(x)
    if n < 2 * MIN_SIDE + 2:
        return MotionJumps((), (), ())
    d = np.diff(x, axis=0)
    allowed = np.ones(n - 1, dtype=bool)
    period = 0.0
    if stamps_ns is not None:
        dt = np.diff(stamps_ns).astype(np.float64)
        period = median_period(stamps_ns)
        h = np.maximum(dt, period or 1.0) * 1e-9
        # a gap is no motion to predict from: neither it nor its neighbours
        gap = dt > GAP_PERIODS * (period or 1.0)
        allowed &= ~(gap | np.concatenate([[False], gap[:-1]]) | np.concatenate([gap[1:], [False]]))
        lo_pose, hi_pose = window_bounds(stamps_ns, int(TREND_S * 1e9))
    else:
        h = np.ones(n - 1)
        lo_pose, hi_pose = window_bounds(np.arange(n), TREND_STEPS)
    # step j is in step i's window when poses j and j + 1 are in pose i's: lo_i <= j < hi_i - 1
    idx = np.arange(n - 1)
    lo = np.minimum(lo_pose[:-1], idx)
    hi = np.maximum(hi_pose[:-1] - 1, idx + 1)
    sum_d = (moving_mean(d, lo, hi) * (hi - lo)[:, None]) - d
    sum_h = moving_mean(h[:, None], lo, hi)[:, 0] * (hi - lo) - h
    r = d - sum_d * (h / np.where(sum_h > 0, sum_h, np.inf))[:, None]
    size = vector_norms(r)
    neighbours = poses_per(period, NEIGHBOUR_S, NEIGHBOUR_MIN_STEPS, 10**6, NEIGHBOUR_MIN_STEPS)
    step = vector_norms(d)
    change = np.abs(d[d != 0])
    speed = median(step / h)
    floor = max(MOTION_STEPS * median(step), MOTION_S * speed if stamps_ns is not None else 0.0,
                RESOLUTION_STEPS * (float(change.min()) if change.size else 0.0))
    med = max(median(size), 1e-300)
    events = outstanding_steps(size, allowed, neighbours, MOTION_MEDIANS)
    if not events:
        return MotionJumps((), (), ())
    first, last = np.array(events).T
    # each event's steps side by side (-1 past its end): its largest and second largest residual
    offsets = np.arange(int((last - first).max()) + 1)
    at = first[:, None] + offsets[None, :]
    inside = np.where(at <= last[:, None], size[np.minimum(at, len(size) - 1)], -1.0)
    peak = first + np.argmax(inside, axis=1)
    ranked = np.sort(inside, axis=1)
    second = ranked[:, -2] if ranked.shape[1] > 1 else np.full(len(first), -1.0)
    # one step departs, not a stretch of them (a swerve, a burst of speed, a wrong pose and back)
    kept = peak[(size[peak] >= floor) & (size[peak] >= JUMP_NEIGHBOURS * second)]
    return MotionJumps(tuple(int(k) for k in kept), tuple(float(size[k]) for k in kept),
                       tuple(float(size[k]) / med for k in kept))
