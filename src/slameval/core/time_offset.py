"""The constant time offset between an estimate's clock and the reference's.

Convention (as ``SyncOptions.offset`` / ``--offset``): the offset ``d`` (s) is ADDED to the
estimate's stamps, so the estimate's pose stamped t is the reference's pose at t + d. An
estimate stamped 4 ms late has d = -0.004.

:func:`estimate_time_offset` works in three steps, all vectorised:

1. **Coarse**, independent of the unknown world frame, alignment and scale: the motion
   profiles speed |dp/dt| and (when both have orientations) angular rate angle(q_i^-1 q_i+1)/dt,
   from consecutive poses at their midpoint stamps, resampled to a uniform grid of step h (the
   larger median period of the two), box-filtered over SMOOTH_STEPS h and cross-correlated
   (FFT, Pearson per overlap) over the lags within ``offset`` +- ``offset.range``; the peak
   (the mean of the profiles' correlations) is located to a fraction of h by a parabola
   through its neighbours. Skipped when the range is within +- 4 h. The range searched (here
   and below) is first clipped to the offsets at which the two time spans can overlap at all,
   ref_start - est_end .. ref_end - est_start, so a huge ``offset.range`` costs no more than
   one covering both runs; a range within which they cannot overlap enough is an error. Lags
   whose overlap is under half the largest overlap within the range are not compared (over
   a wide range the best of many noisy short-overlap correlations would beat the true one).
2. **Refined** to 10 us by a bounded 1-D search (a 9-point scan of c +- 2 h, then Brent's
   method between the best point's neighbours; recentred up to MAX_RECENTRES times when the
   minimum is at the end of that bracket) minimising the aligned sum of squares of the motion
   over LAG_S: the displacements p(t_j) - p(t_i) (t_j the first estimate stamp LAG_S or more
   after t_i) of the reference, linearly interpolated at the estimate's stamps + d, against
   the estimate's, these aligned by ``align`` (via :func:`slameval.core.alignment.fit_alignment` on
   the displacement vectors). The motion rather than the poses, because a slow drift of the
   estimate biases the offset that minimises the plain aligned ATE (by ~19 ms on the demo's
   run, whose estimate drifts 0.5 % of the distance) while it hardly enters a 1 s
   displacement; the price is less information when the velocity barely changes within
   LAG_S (a wide interval then says so). Pairs whose residual exceeds TRIM_FACTOR x the
   median residual (a loop-closure jump spoils the LAG_S window around it) are left out, at
   the coarse value and again at the refined one. The pairs are fixed for the whole bracket
   (each stamp stays inside the reference and off its gaps for every offset tried), so the
   objective is continuous. With more than MAX_PAIRS pairs an evenly strided subsample of
   them is used (``stride``).
3. **95 % interval** d* +- t_19 sqrt(V) / H, a sandwich (batch-means) estimate: H the second
   difference of the refinement's sum of squares at d* (over 4 reference periods, past the
   kinks of the linear interpolation), V the variance of its slope. The slope is written as a
   sum over poses, sum_k e_k . b_k (the displacement residuals are r = e_j - e_i with the pose
   residuals e_k = p_ref(t_k + d) - s R p_est(t_k), and b_k = 2 sum +-(v_j - v_i) over the pairs
   ending (+) or starting (-) at pose k, v the reference's velocity), so that the poses two
   overlapping pairs share are counted once; e_k less its running mean over +- w = 6 pair
   lengths (at most a block; a constant, a drift or a jump times the alternating b_k sums to
   ~0), and nothing within 2 w of a trimmed pair (unless that is half the poses); V from its
   sums over N_BLOCKS contiguous blocks (so that errors correlated over a few seconds widen
   it), t_19 = 2.093. It covers the statistical
   uncertainty, not a bias from errors that follow the motion itself (on make_pair's runs,
   whose drift follows the travelled distance, ~0.3 to 0.8 ms). On make_pair's default runs
   (2000 poses at 20 Hz, 1 cm noise) it covered the true offset 80 times in 80; on 40 s runs
   at 10 to 30 Hz it is about 30 % too narrow.

The returned :class:`TimeOffset` also holds the plain aligned ATE RMSE (positions,
interpolated reference) at the estimated offset and at the start offset, over the same poses.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from slameval.core.alignment import ALIGN_METHODS, AlignOptions, fit_alignment
from slameval.core.associate import SyncOptions, interpolate_at
from slameval.core.errors import SlamevalError, warn
from slameval.core.offset_options import DEFAULT_RANGE_S, OffsetOptions
from slameval.core.options import build_options
from slameval.core.rotations import step_angles, vector_norms
from slameval.core.stats import median
from slameval.core.timestamps import median_period, seconds_to_ns
from slameval.core.trajectory import Trajectory

LAG_S = 1.0  # the motion window of the refinement (s)
TRIM_FACTOR = 5.0  # residuals beyond this many medians are left out of the refinement
MAX_PAIRS = 10_000  # the refinement subsamples beyond this many displacement pairs
MIN_POSES = 20  # the fewest poses of each trajectory, of the estimate in the overlap, and pairs
N_BLOCKS = 20  # blocks of the batch-means variance
T_975_19 = 2.093  # Student t, 97.5 % quantile, 19 degrees of freedom (N_BLOCKS - 1)
SMOOTH_STEPS = 5  # the coarse profiles' box filter, in grid steps
MAX_RECENTRES = 3  # brackets moved to a minimum found at their end
OFFSET_ALIGN_METHODS = tuple(m for m in ALIGN_METHODS if m != "origin")


@dataclass(frozen=True)
class TimeOffset:
    """The estimated offset (s, added to the estimate's stamps) and how it was found.

    ``ci95_s`` its 95 % interval; ``coarse_s`` the motion-profile correlation's value and
    ``correlation`` its peak (a mean Pearson correlation, 1 at best; None when the range was
    within the refinement's reach and no coarse search ran); ``n_used`` the
    displacement pairs of the refinement (``stride`` > 1: every stride-th of them);
    ``lag_s`` their window; ``rmse_m`` / ``rmse_start_m`` the aligned ATE RMSE (m) at the
    estimate and at ``start_s`` (the offset given, the centre of the search +- ``range_s``).
    ``trusted``: the aligned ATE is no larger at the estimate than at the start (else the
    motion fit and the positions disagree, and a caller does not apply it). ``applied`` is
    False as estimated; a caller that then evaluates with it returns
    ``dataclasses.replace(offset, applied=True)``."""

    estimated_s: float
    ci95_s: tuple[float, float]
    n_used: int
    coarse_s: float
    rmse_m: float
    rmse_start_m: float
    start_s: float
    range_s: float
    correlation: float | None
    lag_s: float
    stride: int
    align: str
    applied: bool = False

    @property
    def trusted(self) -> bool:
        return self.rmse_m <= self.rmse_start_m

    def distrust(self) -> str:
        """Why the estimate is not to be trusted, in one sentence ("" when it is)."""
        if self.trusted:
            return ""
        return (f"the estimated time offset {self.estimated_s:+.5f} s is not trustworthy: the aligned ATE is larger "
                f"at it ({self.rmse_m:.4g} m) than at {self.start_s:g} s ({self.rmse_start_m:.4g} m), so the motion "
                f"fit ({self.align}) and the positions disagree (a monocular estimate needs sim3)")

    def to_dict(self) -> dict[str, Any]:
        return {
            "estimated_s": self.estimated_s, "ci95_s": list(self.ci95_s), "applied": self.applied,
            "trusted": self.trusted,
            "coarse_s": self.coarse_s, "correlation": self.correlation, "n_used": self.n_used,
            "stride": self.stride, "lag_s": self.lag_s, "align": self.align, "rmse_m": self.rmse_m,
            "rmse_start_m": self.rmse_start_m, "start_s": self.start_s, "range_s": self.range_s,
        }


def estimate_time_offset(
    ref: Trajectory,
    est: Trajectory,
    *,
    offset_range: float = DEFAULT_RANGE_S,
    align: str = "se3",
    sync: SyncOptions | None = None,
) -> TimeOffset:
    """The constant offset to add to ``est``'s stamps, searched within ``sync.offset`` +-
    ``offset_range`` (s; the ``offset.range`` option; see the module for the method). Of
    ``sync``: ``offset`` (the start), ``t_start`` / ``t_end`` (crop the reference), ``max_gap`` (the longest reference
    interval interpolated across; default max(2 ``max_dt``, 3 of its median periods)); the
    reference is always interpolated at the estimate's stamps, whatever ``method`` says.
    ``align``: any method but origin (fitted to displacements, which it would not move). The
    search is clipped to the offsets at which the two time spans overlap at all
    (``range_s`` in the result is the half-width as given). Raises :class:`SlamevalError`
    when the runs do not overlap within the range, have too few poses, or do not move."""
    sync = SyncOptions() if sync is None else sync
    range_s = build_options(OffsetOptions, {"estimate": True, "range": offset_range}, "offset.").range  # validated
    if build_options(AlignOptions, {"method": align}, "align.").method == "origin":
        raise SlamevalError("`align.method` origin cannot be fitted to the motion for the offset estimate: "
                            f"give one of {', '.join(OFFSET_ALIGN_METHODS)}")
    if sync.one_to_one:
        warn("`one_to_one` does not apply to the offset estimate, which interpolates")
    ref_w = _crop(ref, sync)
    ref_ns, est_ns = _stamps(ref_w, "reference"), _stamps(est, "estimate")
    base = int(ref_ns[0])
    t_ref = (ref_ns - base) / 1e9
    t_est = (est_ns - base) / 1e9
    lo, hi = sync.offset - range_s, sync.offset + range_s
    _check_overlap(t_ref, t_est, lo, hi)
    # beyond these offsets the spans cannot overlap at all: the search (and the coarse lag grid) stops there
    lo, hi = max(lo, float(t_ref[0] - t_est[-1])), min(hi, float(t_ref[-1] - t_est[0]))
    if ref_w.path_length() == 0.0 or est.path_length() == 0.0:
        raise SlamevalError(f"no motion to correlate: the {'reference' if ref_w.path_length() == 0.0 else 'estimate'} "
                            "does not move, so the time offset is not observable; set `offset` by hand, or give a "
                            "moving part of the run (`t_start`, `t_end`)")
    h = max(median_period(t_ref), median_period(t_est))  # > 0: both span 2 LAG_S (_check_overlap)
    if hi - lo > 8 * h:
        coarse, correlation = _coarse_offset(ref_w, est, t_ref, t_est, h, lo, hi)
    else:  # the range is within the refinement's reach
        coarse, correlation = sync.offset, None
    d_star = coarse
    for _ in range(MAX_RECENTRES + 1):  # recentred while the minimum is at a bracket's end inside the range
        a, b = max(lo, d_star - 2 * h), min(hi, d_star + 2 * h)
        fit = _MotionFit(ref_w, est, t_ref, t_est, a, b, align, sync)
        fit.trim(d_star)
        scan = np.linspace(a, b, 9)
        best = int(np.argmin([fit.sse(d) for d in scan]))
        d_star = brent_minimum(fit.sse, scan[max(best - 1, 0)], scan[min(best + 1, 8)])
        if fit.trim(d_star):
            d_star = brent_minimum(fit.sse, max(a, d_star - h / 8), min(b, d_star + h / 8))
        edge = 1e-3 * (b - a)
        at_a, at_b = d_star - a < edge, b - d_star < edge
        if (at_a and a <= lo) or (at_b and b >= hi):
            raise SlamevalError(
                f"the best time offset found, {d_star:+.4f} s, is at the end of the search {lo:+.4f} .. "
                f"{hi:+.4f} s: the offset may lie beyond it; give a larger `offset.range` (or an `offset` near it)"
            )
        if not (at_a or at_b):
            break
    else:
        raise SlamevalError(f"the motion fit has no minimum near the motion profiles' offset {coarse:+.4f} s "
                            "(the motion ambiguous, or `align.method` unable to bring the frames together?): give a "
                            "smaller `offset.range` around a known `offset`, or another `align.method`")
    half = fit.half_interval(d_star)
    return TimeOffset(
        float(d_star), (float(d_star - half), float(d_star + half)), fit.n_used, float(coarse),
        fit.ate_rmse(d_star), fit.ate_rmse(sync.offset), float(sync.offset), float(range_s), correlation,
        fit.lag, fit.stride, align,
    )


def _stamps(traj: Trajectory, role: str) -> np.ndarray:
    if traj.stamps_ns is None:
        raise SlamevalError(f"the time offset needs timestamps, and the {role} ({traj.name or 'a trajectory'}) "
                            "has none: give its times file")
    if len(traj) < MIN_POSES:
        raise SlamevalError(f"the time offset needs at least {MIN_POSES} poses in the {role}, it has {len(traj)}")
    return traj.stamps_ns


def _crop(ref: Trajectory, sync: SyncOptions) -> Trajectory:
    """The reference within ``t_start`` .. ``t_end`` (its clock)."""
    if ref.stamps_ns is None or (sync.t_start is None and sync.t_end is None):
        return ref
    s = ref.stamps_ns
    keep = np.ones(len(s), dtype=bool)
    if sync.t_start is not None:
        keep &= s >= seconds_to_ns(sync.t_start)
    if sync.t_end is not None:
        keep &= s <= seconds_to_ns(sync.t_end)
    return ref.subset(np.flatnonzero(keep))


def _check_overlap(t_ref: np.ndarray, t_est: np.ndarray, lo: float, hi: float) -> None:
    """The estimate shifted by the best offset in [lo, hi] must overlap the reference over
    at least 2 LAG_S and MIN_POSES poses of each."""
    r0, r1, e0, e1 = t_ref[0], t_ref[-1], t_est[0], t_est[-1]
    d = float(np.clip((r0 + r1 - e0 - e1) / 2, lo, hi))  # the centred shift, the largest overlap
    start, end = max(r0, e0 + d), min(r1, e1 + d)
    n_ref = int(np.count_nonzero((t_ref >= start) & (t_ref <= end)))
    n_est = int(np.count_nonzero((t_est + d >= start) & (t_est + d <= end)))
    if end - start < 2 * LAG_S or min(n_ref, n_est) < MIN_POSES:
        what = f"{max(end - start, 0.0):.3g} s" if end > start else "no time"
        raise SlamevalError(
            f"within the offset search {lo:+.6g} .. {hi:+.6g} s the estimate ({e0:.3f} .. {e1:.3f} s) and the "
            f"reference ({r0:.3f} .. {r1:.3f} s, times from the reference's start) overlap over {what} at best "
            f"(at least {2 * LAG_S:g} s with {MIN_POSES} poses of each are needed): give a larger "
            "`offset.range`, or an `offset` that brings them together"
        )


def _profiles(traj: Trajectory, t: np.ndarray, grid: np.ndarray, rotations: bool) -> list[np.ndarray]:
    """The motion profiles of ``traj`` (stamps ``t`` s) on ``grid``: speed and, with
    ``rotations``, angular rate, each from consecutive poses at their midpoint stamps, linearly
    resampled and box-filtered over SMOOTH_STEPS grid steps."""
    dt = np.diff(t)
    ok = dt > 0
    mid = (t[:-1] + t[1:])[ok] / 2
    rates = [traj.step_lengths()[ok] / dt[ok]]
    if rotations and traj.orientations_xyzw is not None:
        rates.append(step_angles(traj.orientations_xyzw)[ok] / dt[ok])
    box = np.ones(SMOOTH_STEPS) / SMOOTH_STEPS
    return [np.convolve(np.interp(grid, mid, r), box, mode="same") for r in rates]


BODY_GAP_PERIODS = 1000  # the profiles' lattice spans the trajectory's main body: its stamps split ...
BODY_GAP_S = 100.0  # ... at gaps longer than 1000 median periods and 100 s, the part with the most poses


def _main_body(t: np.ndarray) -> tuple[float, float]:
    """The first and last stamp (s, sorted ``t``) of the trajectory's main body: the stretch
    between gaps of over max(BODY_GAP_PERIODS median periods, BODY_GAP_S) that holds the most
    poses, so that a stray stamp far away (1e6 s) does not stretch the lattice of the motion
    profiles over its span (memory and time grow with the span, not the poses)."""
    limit = max(BODY_GAP_PERIODS * median_period(t), BODY_GAP_S)
    cuts = np.flatnonzero(np.diff(t) > limit) + 1
    starts = np.concatenate([[0], cuts])
    ends = np.concatenate([cuts, [len(t)]])
    k = int(np.argmax(ends - starts))
    return float(t[starts[k]]), float(t[ends[k] - 1])


def _coarse_offset(ref: Trajectory, est: Trajectory, t_ref: np.ndarray, t_est: np.ndarray, h: float,
                   lo: float, hi: float) -> tuple[float, float | None]:
    """The offset in [lo, hi] that best correlates the motion profiles, and the correlation
    (None when the range holds fewer than 3 lags: its middle is taken).

    Both profiles lie on the lattice k h (k an integer, seconds from the reference's start,
    the estimate's on its own clock): estimate node k meeting reference node k + L means an
    offset L h. For each lag the Pearson correlation over the overlapping nodes comes from
    FFT cross-correlation sums and cumulative sums (means and variances per overlap)."""
    r0, r1 = _main_body(t_ref)
    e0, e1 = _main_body(t_est)
    kr = np.arange(np.ceil(r0 / h), np.floor(r1 / h) + 1)
    ke = np.arange(np.ceil(e0 / h), np.floor(e1 / h) + 1)
    rotations = ref.orientations_xyzw is not None and est.orientations_xyzw is not None
    xs = _profiles(ref, t_ref, kr * h, rotations)
    ys = _profiles(est, t_est, ke * h, rotations)
    lags = np.arange(np.ceil(lo / h), np.floor(hi / h) + 1).astype(np.int64)
    if len(lags) < 3:
        return (lo + hi) / 2, None
    # est node j (lattice ke[0] + j) meets ref node i = j + shift, shift = ke[0] - kr[0] + L
    shift = (int(ke[0] - kr[0]) + lags).astype(np.int64)
    nx, ny = len(kr), len(ke)
    j0 = np.maximum(0, -shift)
    j1 = np.minimum(ny, nx - shift)  # exclusive
    count = np.maximum(j1 - j0, 0)
    # at least 2 LAG_S, and half the largest overlap in the range: over a wide range, the best of the many
    # noisy correlations of short overlaps would otherwise beat the true one
    min_count = max(int(2 * LAG_S / h), MIN_POSES, int(count.max()) // 2)
    valid = count >= min_count
    if not valid.any():
        raise SlamevalError("within `offset.range` the motion profiles never overlap enough to compare; "
                            "give a larger `offset.range`, or an `offset` that brings them together")
    total = np.zeros(len(lags))
    moving = False
    for x, y in zip(xs, ys):
        r, still = _pearson_by_lag(x, y, shift, j0, j1, count)
        total += r
        moving |= not still
    if not moving:
        raise SlamevalError("no motion to correlate: the speed and angular rate are constant over the "
                            "overlap, so the time offset is not observable; check the inputs or set `offset` "
                            "and a small `offset.range`")
    score = np.where(valid, total / len(xs), -np.inf)
    i = int(np.argmax(score))
    frac = 0.0
    if 0 < i < len(lags) - 1 and np.isfinite(score[i - 1]) and np.isfinite(score[i + 1]):
        den = score[i - 1] - 2 * score[i] + score[i + 1]
        if den < 0:
            frac = float(np.clip(0.5 * (score[i - 1] - score[i + 1]) / den, -0.5, 0.5))
    return float(np.clip((lags[i] + frac) * h, lo, hi)), float(score[i])


def _pearson_by_lag(x: np.ndarray, y: np.ndarray, shift: np.ndarray, j0: np.ndarray, j1: np.ndarray,
                    count: np.ndarray) -> tuple[np.ndarray, bool]:
    """Pearson correlation of y[j0:j1] with x[j0 + shift : j1 + shift] for each lag; and whether
    both profiles are (nearly) constant throughout."""
    xm, ym = x - x.mean(), y - y.mean()
    still = bool(x.std() <= 1e-9 * (abs(x.mean()) + 1e-12) or y.std() <= 1e-9 * (abs(y.mean()) + 1e-12))
    nx, ny = len(x), len(y)
    size = 1 << int(np.ceil(np.log2(nx + ny)))
    # cross[s] = sum_j x[j + s] y[j], s = -(ny - 1) .. nx - 1, at index s mod size
    cross = np.fft.irfft(np.fft.rfft(xm, size) * np.conj(np.fft.rfft(ym, size)), size)
    sxy = cross[np.mod(shift, size)]
    cx, cx2 = _cumsum0(xm), _cumsum0(xm * xm)
    cy, cy2 = _cumsum0(ym), _cumsum0(ym * ym)
    i0, i1 = np.clip(j0 + shift, 0, nx), np.clip(j1 + shift, 0, nx)
    j0c, j1c = np.clip(j0, 0, ny), np.clip(j1, 0, ny)
    n = np.maximum(count, 1)
    sx, sx2 = cx[i1] - cx[i0], cx2[i1] - cx2[i0]
    sy, sy2 = cy[j1c] - cy[j0c], cy2[j1c] - cy2[j0c]
    cov = sxy - sx * sy / n
    var = (sx2 - sx * sx / n) * (sy2 - sy * sy / n)
    with np.errstate(invalid="ignore", divide="ignore"):
        r = np.where((count > 1) & (var > 0), cov / np.sqrt(np.maximum(var, 1e-300)), 0.0)
    return r, still


def _cumsum0(v: np.ndarray) -> np.ndarray:
    """Cumulative sums along the first axis with a leading 0: out[k] = sum(v[:k])."""
    out = np.zeros((len(v) + 1,) + v.shape[1:])
    np.cumsum(v, axis=0, out=out[1:])
    return out


def brent_minimum(f: Callable[[float], float], a: float, b: float, tol: float = 1e-5) -> float:
    """The minimum of ``f`` on [a, b] to ``tol`` (s) by Brent's method: parabolic steps through
    the three best points while they shrink the bracket fast enough, golden sections else."""
    golden = (3 - 5**0.5) / 2
    x = w = v = a + golden * (b - a)
    fx = fw = fv = f(x)
    step = last = 0.0  # the step taken, the one before
    while abs(x - (a + b) / 2) > 2 * tol - (b - a) / 2:
        mid = (a + b) / 2
        parabolic = False
        if abs(last) > tol:
            r = (x - w) * (fx - fv)
            q = (x - v) * (fx - fw)
            p = (x - v) * q - (x - w) * r
            q = 2 * (q - r)
            if q > 0:
                p = -p
            q = abs(q)
            if abs(p) < abs(0.5 * q * last) and q * (a - x) < p < q * (b - x):
                last, step = step, p / q
                parabolic = True
                if x + step - a < 2 * tol or b - (x + step) < 2 * tol:
                    step = tol if x < mid else -tol
        if not parabolic:
            last = (b - x) if x < mid else (a - x)
            step = golden * last
        u = x + (step if abs(step) >= tol else (tol if step > 0 else -tol))
        fu = f(u)
        if fu <= fx:
            if u < x:
                b = x
            else:
                a = x
            v, fv, w, fw, x, fx = w, fw, x, fx, u, fu
        else:
            if u < x:
                a = u
            else:
                b = u
            if fu <= fw or w == x:
                v, fv, w, fw = w, fw, u, fu
            elif fu <= fv or v in (x, w):
                v, fv = u, fu
    return x


class _MotionFit:
    """The refinement's objective: the aligned sum of squares of the displacement pairs (i, j)
    of the estimate, j the first pose LAG_S or more after i (and at most 2 LAG_S), against the
    reference's, read at the shifted stamps by linear interpolation. The reference is always
    the one interpolated, whichever is denser: interpolating a noisy estimate would mix its
    noise by an amount that varies with the offset (least at half-way between its poses), a
    bias. The pairs are those whose stamps stay inside the reference and off its gaps for
    every offset in [a, b]."""

    def __init__(self, ref: Trajectory, est: Trajectory, t_ref: np.ndarray, t_est: np.ndarray,
                 a: float, b: float, method: str, sync: SyncOptions):
        self.method = method
        assert ref.stamps_ns is not None and est.stamps_ns is not None
        self.ref = Trajectory(ref.positions, None, ref.stamps_ns)
        gaps = np.diff(t_ref)
        self.ref_period = median(gaps)
        limit = sync.max_gap if sync.max_gap is not None else max(2 * sync.max_dt, 3 * self.ref_period)
        big = np.flatnonzero(gaps > limit)
        x0, x1 = t_est + a, t_est + b  # where each estimate stamp is read, over [a, b]
        across = np.searchsorted(t_ref[big], x1, side="left") - np.searchsorted(t_ref[big + 1], x0, side="right")
        self.usable = np.flatnonzero((x0 > t_ref[0]) & (x1 < t_ref[-1]) & (across <= 0))
        if len(self.usable) < MIN_POSES:
            raise SlamevalError(
                f"only {len(self.usable)} estimate poses fall inside the reference (off its gaps > {limit:.3g} s) "
                f"for the offsets {a:+.4f} .. {b:+.4f} s; at least {MIN_POSES} are needed: check the inputs, "
                "`max_gap`, or give a larger `offset.range`"
            )
        tu = t_est[self.usable]
        lag = min(LAG_S, (tu[-1] - tu[0]) / 4)
        self.lag = float(lag)
        j = np.searchsorted(tu, tu + lag, side="left")
        ok = j < len(tu)
        ok[ok] &= tu[j[ok]] - tu[ok] <= 2 * lag
        i = np.flatnonzero(ok)
        self.stride = max(1, -(-len(i) // MAX_PAIRS))
        i = i[:: self.stride]
        if len(i) < MIN_POSES:
            raise SlamevalError(f"too few estimate poses {lag:.3g} s apart in the overlap ({len(i)}) for the offset "
                                f"estimate, at least {MIN_POSES} are needed: give a larger `offset.range` if the "
                                "runs barely overlap")
        # the refinement reads the reference at the pairs' poses only (sorted, each once)
        read = np.zeros(len(tu), dtype=bool)
        read[i] = read[j[i]] = True
        self.read = np.flatnonzero(read)
        self.read_ns = est.stamps_ns[self.usable[self.read]]
        self.est_positions = est.positions[self.usable[self.read]]
        self.pairs_all = (np.searchsorted(self.read, i), np.searchsorted(self.read, j[i]))
        self.pairs = self.pairs_all

    @property
    def n_used(self) -> int:
        return len(self.pairs[0])

    def _read(self, d: float) -> np.ndarray:
        """The reference's positions at the read estimate stamps + d."""
        moved = interpolate_at(self.ref, self.read_ns + int(round(d * 1e9)))
        return moved.positions

    def _residuals(self, d: float, fixed: Any = None) -> tuple[np.ndarray, Any]:
        """Displacement residuals (reference - aligned estimate) of the current pairs at d, and
        the alignment (``fixed``: that alignment instead of a new fit)."""
        i, j = self.pairs
        p_ref = self._read(d)
        d_ref, d_est = p_ref[j] - p_ref[i], self.est_positions[j] - self.est_positions[i]
        if fixed is None:
            fixed = fit_alignment(self.method, d_est, d_ref)
        res: np.ndarray = d_ref - fixed.apply(Trajectory(d_est)).positions
        return res, fixed

    def sse(self, d: float) -> float:
        res, _ = self._residuals(d)
        return float(np.einsum("ij,ij->", res, res))

    def trim(self, d: float) -> bool:
        """Keep the pairs (of all) whose residual at d is within TRIM_FACTOR medians; whether
        that changed the pairs."""
        before = self.pairs
        self.pairs = self.pairs_all
        res, _ = self._residuals(d)
        norm = vector_norms(res)
        keep = norm <= TRIM_FACTOR * median(norm)
        if np.count_nonzero(keep) >= MIN_POSES:
            self.pairs = (self.pairs_all[0][keep], self.pairs_all[1][keep])
        return len(before[0]) != len(self.pairs[0]) or not np.array_equal(before[0], self.pairs[0])

    def half_interval(self, d: float) -> float:
        """Half the 95 % interval at the minimum d (see the module: sandwich, batch means)."""
        # a second difference over a few reference periods: the linear interpolation has kinks at its
        # poses, which would sharpen a narrower one where many stamps meet them at once
        step = max(1e-3, 4 * self.ref_period)
        res, fit = self._residuals(d)
        s0, sp, sm = float(np.einsum("ij,ij->", res, res)), self.sse(d + step), self.sse(d - step)
        curvature = (sp + sm - 2 * s0) / step**2
        if not curvature > 0:
            raise SlamevalError("the time offset is not observable: the fit does not change with the offset "
                                "(no motion in the overlap?)")
        # the slope of the sum of squares as a sum over poses: r_p = e_j - e_i with the pose residuals
        # e_k = p_ref(t_k + d) - s R p_est(t_k), so slope = sum_k e_k . b_k, b_k = 2 sum_p +-(v_j - v_i)
        # over the pairs p that end (+) or start (-) at pose k, v the reference's velocity there
        i, j = self.pairs
        delta = 1e-5
        velocity = (self._read(d + delta) - self._read(d - delta)) / (2 * delta)
        e = self._read(d) - fit.apply(Trajectory(self.est_positions)).positions
        g = velocity[j] - velocity[i]
        b = np.zeros_like(e)
        np.add.at(b, j, 2 * g)
        np.add.at(b, i, -2 * g)
        # e less its running mean over +- two pair lengths: a constant, a drift or a jump of the pose
        # residuals times the alternating b_k sums to ~0, but not within a block cut through it
        w = max(1, min(int(6 * median(j - i)), len(e) // N_BLOCKS))
        c = _cumsum0(e)
        lo, hi = np.maximum(np.arange(len(e)) - w, 0), np.minimum(np.arange(len(e)) + w + 1, len(e))
        e_local = e - (c[hi] - c[lo]) / (hi - lo)[:, None]
        # and nothing from within 2 w of a trimmed pair (a jump there would still be in the running mean)
        trimmed = np.ones(len(self.pairs_all[0]), dtype=bool)
        trimmed[np.searchsorted(self.pairs_all[0], i)] = False
        near = np.zeros(len(e) + 1)
        for end in (self.pairs_all[0][trimmed], self.pairs_all[1][trimmed]):
            np.add.at(near, np.maximum(end - 2 * w, 0), 1)
            np.add.at(near, np.minimum(end + 2 * w + 1, len(e)), -1)
        excluded = np.cumsum(near[:-1]) > 0
        if np.count_nonzero(excluded) < len(e) / 2:
            e_local[excluded] = 0.0
        sums = np.array([np.einsum("ij,ij->", eb, bb)
                         for eb, bb in zip(np.array_split(e_local, N_BLOCKS), np.array_split(b, N_BLOCKS))])
        var = N_BLOCKS / (N_BLOCKS - 1) * float(np.sum((sums - sums.mean()) ** 2))
        return float(T_975_19 * np.sqrt(var) / curvature)

    def ate_rmse(self, d: float) -> float:
        """The aligned ATE RMSE (m) at offset d over the estimate poses the refinement reads
        (all the usable ones unless subsampled)."""
        p_ref, p_est = self._read(d), Trajectory(self.est_positions)
        res = p_ref - fit_alignment(self.method, self.est_positions, p_ref).apply(p_est).positions
        return float(np.sqrt(np.mean(np.einsum("ij,ij->i", res, res))))
