"""What kind of error an estimate has: drift, jumps or noise (issue 13).

:func:`diagnose` reads the position error vectors e_i = p_i - q_i of matched, aligned poses
(p the aligned estimate, q the reference, in metres) and splits them into parts:

- **jumps**: events where the estimate's frame-to-frame motion departs from the reference's.
  The per-step error d_i = e_{i+1} - e_i (the estimate's step minus the reference's) has its
  local trend removed (the mean of the other steps within +-0.5 s); a step whose residual r_i
  is beyond ``JUMP_THRESHOLD`` robust standard deviations (1.4826 median |r_c| per axis,
  combined as sqrt(sum_c (r_c / s_c)^2)) is flagged, flagged steps at most ``MERGE_STEPS``
  apart make one event. Never the absolute error alone: a large but smooth error is drift, not
  a jump. The jump part J_i is the sum of the flagged residuals before pose i.
- **noise**: the jump-free error's high-frequency part N: e - J (less its linear drift fit)
  minus its moving mean over ~1 s (~1 m of the reference's path without stamps); its RMS
  sqrt(mean |N|^2).
- **drift**: the slow part, e - J - N. Its linear fit against the reference's travelled
  distance s_i, e - J ~ a + b s (vectors a, b), gives the slope |b| in % of distance and the
  fit's R^2; the slope against time |b_t| in m/s; for ``none`` / ``origin`` alignment the drift
  per 100 m from the fit through the first error, 100 |b_0| with e - J - e_0 ~ b_0 s; for
  ``sim3`` the Sim(3) scale of windows of 10 % of the path (every 5 %): its range.

``explained`` gives each part's share of the error variance, cov(part, e) / var(e) with
var(x) = mean |x - mean x|^2 over the three axes: the three shares add up to 1 (a share is
negative when its part works against the others); ``drift.share_linear`` is the linear fit's
share. ``dominant`` is the part with the largest share, or the jumps when one of them is
larger than 3x the noise RMS and the jumps explain more than the drift.

:func:`motion_outliers` is the same step detector on any stepwise motion: ``slameval info``
runs it on a lone trajectory's own steps.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from slameval.core.options import option
from slameval.core.rotations import quat_conjugate, quat_multiply, relative_angle
from slameval.core.stats import MAD_TO_SIGMA, median
from slameval.core.timestamps import ns_to_float_seconds
from slameval.core.trajectory import Trajectory

JUMP_THRESHOLD = 7.0  # robust standard deviations of the per-step residual
MERGE_STEPS = 2  # flagged steps this close make one event
TREND_WINDOW_S = 1.0  # the per-step trend: the other steps within +-0.5 s ...
TREND_WINDOW_STEPS = 20  # ... or within +-10 steps without stamps
NOISE_WINDOW_S = TREND_WINDOW_S  # the noise: the error minus its moving mean over 1 s ...
NOISE_WINDOW_M = 1.0  # ... or over 1 m of the reference's path without stamps
MIN_WINDOW_POSES = 5  # a window holds at least this many poses (a stepwise index window otherwise)
SCALE_WINDOW = 0.10  # sim3 scale drift: windows of 10 % of the path ...
SCALE_STRIDE = 0.05  # ... every 5 %
KIND_POSES = 5  # the error before / after an event: the mean |e| of this many poses
MIN_POSES = 10
MAX_LINE_JUMPS = 3


def diagnosis_option() -> Any:
    """The ``diagnosis`` option of ape (the command line offers ``--no-diagnosis``)."""
    return option(True, "say what kind of error it is: drift, jumps or noise (see slameval.metrics.diagnosis)",
                  group="diagnosis")


# ------------------------------------------------------------------------------ results


@dataclass(frozen=True)
class JumpEvent:
    """A jump: ``index`` of the first matched pose after it, ``stamp_s`` the estimate's stamp there
    (None without stamps), ``size_m`` the largest departure of the error during it (m),
    ``size_deg`` the same for the rotation error (None without orientations), ``kind``
    'loop_closure' (|e| drops by half the size or more), 'tracking_failure' (|e| grows by half the
    size or more, or returns: a lone wrong pose), else 'unknown'; ``error_before_m`` /
    ``error_after_m`` the mean |e| of the KIND_POSES poses either side; ``sigmas`` the largest step
    residual in robust standard deviations."""

    index: int
    stamp_s: float | None
    size_m: float
    size_deg: float | None
    kind: str
    error_before_m: float
    error_after_m: float
    sigmas: float

    def to_dict(self) -> dict[str, Any]:
        return {"stamp_s": self.stamp_s, "index": self.index, "size_m": self.size_m, "size_deg": self.size_deg,
                "kind": self.kind, "error_before_m": self.error_before_m, "error_after_m": self.error_after_m,
                "sigmas": self.sigmas}


@dataclass(frozen=True)
class ScaleDrift:
    """Sim(3) scale of the aligned estimate to the reference over sliding windows of
    ``window_m`` of path: ``n_windows`` windows, their ``min`` / ``max`` and ``range`` = max - min."""

    window_m: float
    n_windows: int
    min: float
    max: float
    range: float

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class DriftFit:
    """The drift, the slow part of the jump-free error: its linear fit against distance, ``slope_pct``
    (% of distance travelled), ``slope_m_per_s`` (against time; None without stamps), ``r2`` (of
    the fit against distance), ``per_100m_m`` (none / origin alignment only), ``scale_drift``
    (sim3 only); ``share`` of the error variance (the whole slow part) and ``share_linear`` (the
    linear fit's part of it); the fit itself, error vector ~ ``intercept_m`` + ``slope_m_per_m`` s
    (3-vectors in the reference's frame, s the distance travelled along the reference in m)."""

    slope_pct: float
    slope_m_per_s: float | None
    r2: float
    per_100m_m: float | None
    scale_drift: ScaleDrift | None
    share: float
    share_linear: float
    intercept_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    slope_m_per_m: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def to_dict(self) -> dict[str, Any]:
        return {"slope_pct": self.slope_pct, "slope_m_per_s": self.slope_m_per_s, "r2": self.r2,
                "per_100m_m": self.per_100m_m,
                "scale_drift": None if self.scale_drift is None else self.scale_drift.to_dict(), "share": self.share,
                "share_linear": self.share_linear, "intercept_m": list(self.intercept_m),
                "slope_m_per_m": list(self.slope_m_per_m)}

    def fitted_error(self, distance_m: np.ndarray) -> np.ndarray:
        """|intercept + slope s| (m) at the distances ``distance_m``: the fit's error norm."""
        v = np.asarray(self.intercept_m)[:, None] + np.asarray(self.slope_m_per_m)[:, None] * distance_m
        fitted: np.ndarray = np.sqrt((v * v).sum(axis=0))
        return fitted


@dataclass(frozen=True)
class NoiseLevel:
    """The high-frequency error: ``rms_m`` of the error minus its moving mean over ``window_s``
    seconds (or ``window_m`` metres without stamps), its ``share`` of the error variance."""

    rms_m: float
    share: float
    window_s: float | None
    window_m: float | None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class Explained:
    """Shares of the error variance (they add up to 1): drift (the slow error), jumps, noise."""

    drift: float
    jumps: float
    noise: float

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class Diagnosis:
    """What kind of error it is (see the module docstring); ``dominant`` is None when there were
    fewer than MIN_POSES poses or the error does not vary."""

    dominant: str | None
    drift: DriftFit
    jumps: tuple[JumpEvent, ...]
    noise: NoiseLevel
    explained: Explained
    threshold: float = JUMP_THRESHOLD

    def to_dict(self) -> dict[str, Any]:
        return {"dominant": self.dominant, "drift": self.drift.to_dict(), "jumps": [j.to_dict() for j in self.jumps],
                "noise": self.noise.to_dict(), "explained": self.explained.to_dict(), "threshold": self.threshold}

    def line(self) -> str:
        """One line for the text output, the dominant pattern first."""
        d, x = self.drift, self.explained
        drift = f"drift {d.slope_pct:.2g} % of distance (R^2 {d.r2:.2f})"
        if d.per_100m_m is not None:
            drift += f", {d.per_100m_m:.2g} m per 100 m"
        if d.scale_drift is not None:
            drift += f", scale {d.scale_drift.min:.3f} .. {d.scale_drift.max:.3f}"
        noise = f"noise {self.noise.rms_m:.2g} m RMS"
        n = len(self.jumps)
        if n:
            listed = ", ".join(_jump_text(j) for j in self.jumps[:MAX_LINE_JUMPS])
            more = f" and {n - MAX_LINE_JUMPS} more" if n > MAX_LINE_JUMPS else ""
            jumps = f"{n} jump{'s' if n > 1 else ''} at {listed}{more}"
        else:
            jumps = "no jumps"
        if self.dominant is None:
            return f"diagnosis: too few poses or no varying error; {drift}; {jumps}"
        parts = {"drift": (drift, x.drift), "noise": (noise, x.noise), "jumps": (jumps, x.jumps)}
        head, share = parts.pop(self.dominant)
        rest = [text if key == "jumps" else f"{text} ({_pct(s)})" for key, (text, s) in parts.items()]
        return f"diagnosis: {head} explains {_pct(share)} of the error; " + "; ".join(rest)


def _vector(v: np.ndarray) -> tuple[float, float, float]:
    return float(v[0]), float(v[1]), float(v[2])


def _pct(share: float) -> str:
    return f"{int(round(100 * share))} %"


def _jump_text(j: JumpEvent) -> str:
    at = f"pose {j.index}" if j.stamp_s is None else f"{j.stamp_s:.2f}"
    deg = f", {j.size_deg:.2g} deg" if j.size_deg is not None else ""
    return f"{at} ({j.size_m:.2g} m{deg}, {j.kind.replace('_', ' ')})"


# ------------------------------------------------------------------------------ windows
#
# Arrays of vectors are held as (3, n) rows here (one contiguous row per axis): the sums and dot
# products along the poses then run on contiguous memory, several times faster than on (n, 3).


def _window_bounds(x: np.ndarray, width: float | int) -> tuple[np.ndarray, np.ndarray]:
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


def _window_sums(values: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """sum_{lo_i <= j < hi_i} values[..., j], by cumulative sums along the last axis: O(n)."""
    c = np.zeros(values.shape[:-1] + (values.shape[-1] + 1,))
    np.cumsum(values, axis=-1, out=c[..., 1:])
    out: np.ndarray = np.take(c, hi, axis=-1) - np.take(c, lo, axis=-1)
    return out


def _dot(a: np.ndarray, b: np.ndarray) -> float:
    """sum a * b over every element (einsum: a BLAS dot can wait on its threads)."""
    return float(np.einsum("ij,ij->", a, b))


def _dot1(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.einsum("i,i->", a, b))


def _matvec(a: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(3, n) rows times (n,): each row's dot product with v."""
    out: np.ndarray = np.einsum("ij,j->i", a, v)
    return out


# ------------------------------------------------------------------------------ step outliers


@dataclass(frozen=True)
class StepOutliers:
    """Per step: the ``residual`` (n - 1, 3) of the step after its local trend, ``sigmas`` (n - 1,)
    its size in robust standard deviations; ``events``: (first step, last step) of each run of
    flagged steps (those beyond ``threshold``)."""

    residual: np.ndarray
    sigmas: np.ndarray
    events: tuple[tuple[int, int], ...]
    threshold: float

    def departures(self, first: int, last: int) -> np.ndarray:
        """|r_first + ... + r_j| for j = first..last: how far the motion has departed from its
        trend at each step of the event first..last (its largest is the event's size)."""
        c = np.cumsum(self.residual[first:last + 1], axis=0)
        out: np.ndarray = np.sqrt(np.einsum("ij,ij->i", c, c))
        return out


def motion_outliers(positions: np.ndarray, stamps_ns: np.ndarray | None,
                    threshold: float = JUMP_THRESHOLD) -> StepOutliers:
    """Steps of ``positions`` (n, 3; sorted by stamp) that depart from their local trend.

    Step d_i = x_{i+1} - x_i over the span h_i = max(dt_i, median dt) (1 without stamps);
    trend v_i = (sum_w d_j - d_i) / (sum_w h_j - h_i) over the steps j whose two poses lie within
    +-0.5 s of pose i (+-10 poses without stamps; at least MIN_WINDOW_POSES poses); residual
    r_i = d_i - v_i h_i; robust scale per axis s_c = 1.4826 median |r_c| (the MAD about 0, the
    residual's centre), floored at 0.2 max_c s_c and 1e-9 m (exact data);
    sigmas_i = sqrt(sum_c (r_ic / s_c)^2); flagged: sigmas_i > threshold. For a lone trajectory
    x is its position (a jump is an acceleration outlier against its own rate); for an estimate
    against its reference x is the error vector (the estimate's step departs from the
    reference's)."""
    x = np.ascontiguousarray(np.asarray(positions, dtype=np.float64).T)
    return _step_outliers(x, stamps_ns, threshold, *_trend_windows(stamps_ns, x.shape[1]), by_rate=True)


def _trend_windows(stamps_ns: np.ndarray | None, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The poses' windows of the step trend: +-0.5 s, or +-10 poses without stamps."""
    if stamps_ns is not None:
        return _window_bounds(stamps_ns, int(TREND_WINDOW_S * 1e9))
    return _window_bounds(np.arange(n), TREND_WINDOW_STEPS)


def _sigmas(r: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """sqrt(sum_c (r_c / s_c)^2) of (3, m) residuals."""
    z = r / scale[:, None]
    out: np.ndarray = np.sqrt(z[0] * z[0] + z[1] * z[1] + z[2] * z[2])
    return out


def _step_outliers(x: np.ndarray, stamps_ns: np.ndarray | None, threshold: float, lo_pose: np.ndarray,
                   hi_pose: np.ndarray, by_rate: bool) -> StepOutliers:
    """:func:`motion_outliers` of x as (3, n) rows, with the poses' windows [lo, hi); the trend is
    the neighbours' rate times the step's span (``by_rate``) or the neighbours' mean step."""
    m = x.shape[1] - 1
    if m < 2:
        return StepOutliers(np.zeros((max(m, 0), 3)), np.zeros(max(m, 0)), (), threshold)
    d = np.diff(x, axis=1)
    if stamps_ns is not None and by_rate:
        dt_ns = np.diff(stamps_ns)
        positive = dt_ns[dt_ns > 0]
        floor_ns = median(positive) if positive.size else 1e9
        span = np.maximum(dt_ns, floor_ns) * 1e-9
    else:
        span = np.ones(m)
    # step j is in pose i's window when poses j and j + 1 are: lo_i <= j < hi_i - 1 (and j = i)
    idx = np.arange(m)
    lo = np.minimum(lo_pose[:-1], idx)
    hi = np.maximum(hi_pose[:-1] - 1, idx + 1)
    sd = _window_sums(d, lo, hi)
    sd -= d
    sh = _window_sums(span, lo, hi) - span
    r = d - sd * (span / np.where(sh > 0, sh, np.inf))
    scale = MAD_TO_SIGMA * np.array([median(np.abs(r[c])) for c in range(3)])
    scale = np.maximum(scale, max(0.2 * float(scale.max()), 1e-9))
    sigmas = _sigmas(r, scale)
    flagged = np.flatnonzero(sigmas > threshold)
    if flagged.size:
        # a large jump leaks into its neighbours' trend: their trend once more without the
        # flagged steps (only the steps whose window holds one change)
        at_lo, at_hi = np.searchsorted(flagged, lo), np.searchsorted(flagged, hi)
        near = np.flatnonzero(at_hi > at_lo)
        cf = np.zeros((3, flagged.size + 1))
        np.cumsum(d[:, flagged], axis=1, out=cf[:, 1:])
        cs = np.zeros(flagged.size + 1)
        np.cumsum(span[flagged], out=cs[1:])
        own = np.isin(near, flagged)  # a flagged step's own step is out of its sums already
        sd_near = sd[:, near] - (cf[:, at_hi[near]] - cf[:, at_lo[near]]) + np.where(own, d[:, near], 0.0)
        sh_near = sh[near] - (cs[at_hi[near]] - cs[at_lo[near]]) + np.where(own, span[near], 0.0)
        r[:, near] = d[:, near] - sd_near * (span[near] / np.where(sh_near > 0, sh_near, np.inf))
        sigmas[near] = _sigmas(r[:, near], scale)
        flagged = np.flatnonzero(sigmas > threshold)
    events: list[tuple[int, int]] = []
    if flagged.size:
        breaks = np.flatnonzero(np.diff(flagged) > MERGE_STEPS)
        firsts = np.concatenate([flagged[:1], flagged[breaks + 1]])
        lasts = np.concatenate([flagged[breaks], flagged[-1:]])
        events = [(int(a), int(b)) for a, b in zip(firsts, lasts)]
    return StepOutliers(r.T, sigmas, tuple(events), threshold)


# ------------------------------------------------------------------------------ diagnosis


def _scale_drift(ref: np.ndarray, est: np.ndarray, dist: np.ndarray) -> ScaleDrift | None:
    """Umeyama's Sim(3) scale of ``est`` to ``ref`` (n, 3) in windows of SCALE_WINDOW of the path
    every SCALE_STRIDE: s = tr(D S) / var(est) from each window's covariance (a loop over the
    ~19 windows, each centred on its own means: summing the ~2 n poses they hold is cheaper than
    cumulative sums of 16 products over all n)."""
    length = float(dist[-1])
    if length <= 0:
        return None
    starts = np.arange(0.0, 1.0 - SCALE_WINDOW + 1e-9, SCALE_STRIDE) * length
    lo = np.searchsorted(dist, starts, side="left")
    hi = np.searchsorted(dist, starts + SCALE_WINDOW * length, side="right")
    keep = hi - lo >= 3
    lo, hi = lo[keep], hi[keep]
    if not lo.size:
        return None
    cov = np.empty((lo.size, 3, 3))
    var_e = np.empty(lo.size)
    for w, (a, b) in enumerate(zip(lo, hi)):
        de = est[a:b] - est[a:b].mean(axis=0)
        dr = ref[a:b] - ref[a:b].mean(axis=0)
        cov[w] = dr.T @ de / (b - a)
        var_e[w] = np.einsum("ij,ij->", de, de) / (b - a)
    u, dd, vt = np.linalg.svd(cov)
    sign = np.where(np.linalg.det(u) * np.linalg.det(vt) < 0, -1.0, 1.0)
    trace = dd[:, 0] + dd[:, 1] + sign * dd[:, 2]
    ok = var_e > 0
    if not ok.any():
        return None
    scales = trace[ok] / var_e[ok]
    return ScaleDrift(SCALE_WINDOW * length, int(scales.size), float(scales.min()), float(scales.max()),
                      float(scales.max() - scales.min()))


def _mean_quat(q: np.ndarray) -> np.ndarray:
    """The normalised sum of quaternions of one hemisphere: their mean rotation when they are close."""
    m: np.ndarray = q.sum(axis=0)
    out: np.ndarray = m / np.linalg.norm(m)
    return out


def diagnose(ref: Trajectory, est_aligned: Trajectory, errors: np.ndarray | None = None, *, align: str,
             relation: str = "trans", threshold: float = JUMP_THRESHOLD) -> Diagnosis:
    """The diagnosis of matched, aligned poses (``ApeResult.ref``, ``.est_aligned``); ``errors`` are
    the per-pose trans errors (m) when ``relation`` is trans (``ApeResult.errors``), else they are
    computed from the positions; ``align`` the alignment method used. See the module docstring."""
    n = len(ref)
    if len(est_aligned) != n:
        raise ValueError(f"ref and est_aligned must be matched pairs, got {n} and {len(est_aligned)} poses")
    e = np.subtract(est_aligned.positions.T, ref.positions.T, order="C")  # (3, n)
    if relation == "trans" and errors is not None:
        norm = np.asarray(errors, dtype=np.float64)
        if norm.shape != (n,):
            raise ValueError(f"errors must have shape ({n},), got {norm.shape}")
    else:
        norm = np.sqrt((e * e).sum(axis=0))
    stamps = est_aligned.stamps_ns
    mu = e.sum(axis=1) / max(n, 1)
    var_e = _dot(e, e) / n - float(mu @ mu) if n else 0.0
    if n < MIN_POSES or not var_e > 0:
        return Diagnosis(None, DriftFit(0.0, None, 0.0, None, None, 0.0, 0.0), (),
                         NoiseLevel(0.0, 0.0, None, None), Explained(0.0, 0.0, 0.0), threshold)
    # jumps: outliers of the per-step error against its local trend; J = their cumulated steps
    windows = _trend_windows(stamps, n)
    steps = _step_outliers(e, stamps, threshold, *windows, by_rate=False)
    clean, jump_part = e, None
    if steps.events:
        jump_steps = np.zeros((3, n - 1))
        for a, b in steps.events:
            jump_steps[:, a:b + 1] = steps.residual[a:b + 1].T
        jump_part = np.zeros((3, n))
        np.cumsum(jump_steps, axis=1, out=jump_part[:, 1:])
        clean = e - jump_part
    # drift: clean ~ a + b s, by sums (SSres = SStot - Sss |b|^2)
    dist = ref.distances()
    s_mean = float(dist.sum()) / n
    s_ss = _dot1(dist, dist) - n * s_mean * s_mean
    c_mean = clean.sum(axis=1) / n
    c_s = _matvec(clean, dist)
    slope = (c_s - n * s_mean * c_mean) / s_ss if s_ss > 0 else np.zeros(3)
    ss_tot = _dot(clean, clean) - n * float(c_mean @ c_mean)
    r2 = 1.0 - (ss_tot - s_ss * float(slope @ slope)) / ss_tot if ss_tot > 0 else 0.0
    intercept = c_mean - slope * s_mean
    t = None if stamps is None else (stamps - stamps[0]) * 1e-9
    per_s = None
    if t is not None:
        t_mean = float(t.sum()) / n
        t_tt = _dot1(t, t) - n * t_mean * t_mean
        per_s = float(np.linalg.norm((_matvec(clean, t) - n * t_mean * c_mean) / t_tt)) if t_tt > 0 else 0.0
    per_100m = None
    if align in ("none", "origin"):
        s_sq = _dot1(dist, dist)
        per_100m = 100.0 * float(np.linalg.norm((c_s - clean[:, 0] * dist.sum()) / s_sq)) if s_sq > 0 else 0.0
    scale = _scale_drift(ref.positions, est_aligned.positions, dist) if align == "sim3" else None
    # noise: the rest minus its moving mean over ~1 s (~1 m)
    rest = clean - intercept[:, None] - slope[:, None] * dist
    if stamps is not None:
        lo, hi = windows  # NOISE_WINDOW_S == TREND_WINDOW_S
    else:
        lo, hi = _window_bounds(dist, NOISE_WINDOW_M)
    noise_part = rest - _window_sums(rest, lo, hi) / (hi - lo)
    # shares cov(part, e) / var(e): the linear drift's by cov(s, e), the slow part's by difference
    cov_s_e = _matvec(e, dist) / n - s_mean * mu
    share_linear = float(slope @ cov_s_e) / var_e
    share_jumps = 0.0
    if jump_part is not None:
        share_jumps = (_dot(jump_part, e) / n - float(jump_part.sum(axis=1) @ mu) / n) / var_e
    share_noise = (_dot(noise_part, e) / n - float(noise_part.sum(axis=1) @ mu) / n) / var_e
    explained = Explained(1.0 - share_jumps - share_noise, share_jumps, share_noise)
    noise_rms = float(np.sqrt(_dot(noise_part, noise_part) / n))
    events = tuple(_event(a_, b_, steps, norm, stamps, ref, est_aligned) for a_, b_ in steps.events)
    drift = DriftFit(100.0 * float(np.linalg.norm(slope)), per_s, r2, per_100m, scale, explained.drift,
                     share_linear, _vector(intercept), _vector(slope))
    noise = NoiseLevel(noise_rms, explained.noise, NOISE_WINDOW_S if stamps is not None else None,
                       None if stamps is not None else NOISE_WINDOW_M)
    candidates = {"drift": explained.drift, "jumps": explained.jumps, "noise": explained.noise}
    dominant = max(candidates, key=lambda k: candidates[k])
    if events and max(j.size_m for j in events) > 3 * noise_rms and explained.jumps > explained.drift:
        dominant = "jumps"
    return Diagnosis(dominant, drift, events, noise, explained, threshold)


def _event(first: int, last: int, steps: StepOutliers, norm: np.ndarray, stamps: np.ndarray | None,
           ref: Trajectory, est: Trajectory) -> JumpEvent:
    """The JumpEvent of flagged steps first..last (step i goes from pose i to pose i + 1)."""
    departed = steps.departures(first, last)
    size, net = float(departed.max()), float(departed[-1])
    index = first + 1
    before = float(norm[max(first + 1 - KIND_POSES, 0):first + 1].mean())
    after = float(norm[last + 1:last + 1 + KIND_POSES].mean())
    if before - after >= 0.5 * size:
        kind = "loop_closure"
    elif after - before >= 0.5 * size or net < 0.5 * size:
        kind = "tracking_failure"
    else:
        kind = "unknown"
    deg = None
    qr, qe = ref.orientations_xyzw, est.orientations_xyzw
    if qr is not None and qe is not None:
        # the rotation error's mean over KIND_POSES poses before, against its mean after and
        # against each pose inside the event
        lo, hi = max(first + 1 - KIND_POSES, 0), min(last + 1 + KIND_POSES, len(qr))
        err = quat_multiply(quat_conjugate(qr[lo:hi]), qe[lo:hi])
        err = np.where((err @ err[first - lo])[:, None] < 0, -err, err)
        q_before = _mean_quat(err[:first + 1 - lo])
        q_after = _mean_quat(err[last + 1 - lo:])
        inside = np.concatenate([q_after[None], err[first + 1 - lo:last + 1 - lo]])
        deg = float(np.degrees(relative_angle(q_before[None], inside)).max())
    stamp = None if stamps is None else float(ns_to_float_seconds(stamps[index:index + 1])[0])
    return JumpEvent(index, stamp, size, deg, kind, before, after, float(steps.sigmas[first:last + 1].max()))
