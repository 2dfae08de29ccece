"""What kind of error an estimate has: drift, jumps or noise.

:func:`diagnose` reads matched, aligned poses (p the aligned estimate, q the reference, in
metres; e_i = p_i - q_i the position error) and says:

- **jumps**: step changes of the error that a person sees in its curve. Step i (pose i to
  i + 1) changes the error by d_i = e_{i+1} - e_i. A step is a candidate when |d_i| is more than
  ``JUMP_MEDIANS`` times the median |d| and does not cross a stretch where the estimate has no
  pose (that is tracking loss, counted in the coverage); candidates fewer than ``MIN_SIDE``
  steps apart make one event. An event is a jump when (a) its largest step is at least
  ``JUMP_NEIGHBOURS`` times the second largest step within +-1 s around it (the steps next to
  it left out): a smooth turn, whose steps are all large, is not one; (b) its net change
  D = e_after - e_before is at least half its largest departure (a lone wrong pose returns and
  is not one); (c) it persists: the median error over the poses after it, minus the median
  over the poses before it (+-0.5 s, at least 5 poses, stopping at the neighbouring events),
  has at least ``PERSIST`` of |D| along D, and over +-2 s ``PERSIST_FAR`` of it; two events
  within those 2 s whose changes undo each other (an excursion and its return) are none;
  (d) at least ``MIN_SIDE`` poses lie on either side; (e) a step over a stretch without pairs
  (longer than 10 median intervals and 1 s: the reference lost the platform, or pairs were
  missed), over which the error also drifts unseen, only when it is one of the two largest such
  steps of the run and ``JUMP_NEIGHBOURS`` times the third largest. With
  ``relation`` rot or full the rotation error (as a rotation vector, degrees) is searched the
  same way. A jump's ``kind``: ``loop_closure`` when the mean error |e| over 0.5 s after it is
  smaller than over 0.5 s before it by half the jump's size or more (it takes error back),
  ``tracking_failure`` when it is larger by as much, else ``unknown``.
- **drift**: the growth of the error with the distance travelled, from the relative errors over
  segments (alignment-free, as the KITTI devkit and rpg measure it): segments of the KITTI
  lengths (100 .. 800 m) on paths of 200 m or more, else of 10 .. 50 % of the path, starting
  every ceil(n / 1000) poses; for each, with G the reference and P
  the estimate from its first pose f to its last l (the first whose travelled distance exceeds
  f's by the length),
  E = inv(inv(P_f) P_l) inv(G_f) G_l, and drift = mean |t(E)| / length (%) and
  mean angle(E) / length (deg/100 m). A platform that travels under ``MOVING_MIN_M`` gets it per
  second instead (segments of 10 .. 50 % of the duration: m/s, deg/s). Beside it, ``trend``: the
  least-squares line through the error norms |e_i| against the distance (the curve a figure
  draws), with its R^2; under ``WEAK_TREND_R2`` the trend is weak and no line is drawn. For
  sim3 also the Sim(3) scale of windows of 10 % of the path every 5 %: its range.
- **shares**, the variance of e explained step by step (var(x) = mean |x - mean x|^2): the jumps
  J (the event changes D, cumulated) explain var(e) - var(e - J); the slow part S of the rest
  (its moving mean over ~1 s, or ~1 m without stamps) explains var(e - J) - var(e - J - S); the
  noise is what is left, var(e - J - S). Each share is that over var(e): each in [0, 1], the
  three add up to 1 (a part that would not lower the variance explains 0 and is not taken
  out). ``noise.rms_m`` is the RMS of e - J - S. ``dominant`` is the part with the largest share.

:func:`motion_outliers` is the step detector on a lone trajectory's own motion, for ``slameval
info``: the residual of each step against the local velocity predicted from its neighbours.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from slameval.core.errors import ResultWarning
from slameval.core.options import option
from slameval.core.rotations import quat_conjugate, quat_multiply, quat_rotate, relative_angle, vector_norms
from slameval.core.stats import median
from slameval.core.timestamps import median_period, ns_to_float_seconds
from slameval.core.trajectory import Trajectory
from slameval.metrics.motion import KITTI_LENGTHS, PATH_FRACTIONS

MIN_PAIRS = 50  # fewer matched pairs: no diagnosis (diagnosis_skipped)
JUMP_MEDIANS = 10.0  # a jump's step is more than this many median steps ...
JUMP_NEIGHBOURS = 2.5  # ... and this many times the second largest step within +-NEIGHBOUR_S
NEIGHBOUR_S = 1.0
NEIGHBOUR_MIN_STEPS = 10  # +-10 steps at least (and without stamps)
LEVEL_S = 0.5  # the levels before / after: medians over 0.5 s ...
LEVEL_POSES = (5, 50)  # ... of at least 5 and at most 50 poses (5 without stamps) ...
LEVEL_FAR = 4  # ... and over 4 times as long (2 s, 20 poses without stamps; at least as many poses)
NET_SHARE = 0.5  # |D| as a share of the event's largest departure
PERSIST = 0.35  # the level shift along D as a share of |D| ...
PERSIST_FAR = 0.25  # ... and the shift of the far levels (over which the error moves on its own)
MIN_SIDE = 3  # poses on either side of a jump; candidates closer than this make one event
HOLE_PERIODS, HOLE_S = 10.0, 1.0  # a step over max(10 median intervals, 1 s) spans a stretch without pairs
SLOW_WINDOW_S = 1.0  # the slow part: the moving mean over 1 s ...
SLOW_WINDOW_M = 1.0  # ... or over 1 m of the reference's path without stamps
MIN_WINDOW_POSES = 5  # a moving-mean window holds at least this many poses
SCALE_WINDOW = 0.10  # sim3 scale drift: windows of 10 % of the path ...
SCALE_STRIDE = 0.05  # ... every 5 %
KITTI_MIN_PATH_M = 200.0  # paths this long get the KITTI lengths (those that fit), else rpg's shares of the path
MAX_SEGMENT_STARTS = 1000  # segments start every ceil(n / 1000) poses
MOVING_MIN_M = 1.0  # a platform travelling less gets the drift per second
WEAK_TREND_R2 = 0.3
MAX_LINE_JUMPS = 3


def diagnosis_option() -> Any:
    """The ``diagnosis`` option of ape (the command line offers ``--no-diagnosis``)."""
    return option(True, "say what kind of error it is: drift, jumps or noise (see slameval.metrics.diagnosis)",
                  group="diagnosis")


def skipped_warning(n_pairs: int) -> ResultWarning | None:
    """``diagnosis_skipped`` when ``n_pairs`` is below MIN_PAIRS (else None)."""
    if n_pairs >= MIN_PAIRS:
        return None
    return ResultWarning("diagnosis_skipped", f"no diagnosis: {n_pairs} matched pairs, fewer than the {MIN_PAIRS} it "
                         "needs to tell jumps, drift and noise apart", n_pairs=n_pairs, min_pairs=MIN_PAIRS)


# ------------------------------------------------------------------------------ results


@dataclass(frozen=True)
class JumpEvent:
    """A jump: ``index`` of the matched pose after its largest step, ``stamp_s`` the estimate's stamp
    there (None without stamps) and ``t_s`` the same in seconds from the reference's first stamp
    (None without stamps); ``size_m`` the error's net change (m), ``size_deg`` the rotation
    error's change (None without orientations); ``kind`` loop_closure, tracking_failure or
    unknown (see the module docstring); ``error_before_m`` / ``error_after_m`` the mean |e| over
    0.5 s before and after it; ``step_ratio`` its largest step in median steps."""

    index: int
    stamp_s: float | None
    t_s: float | None
    size_m: float
    size_deg: float | None
    kind: str
    error_before_m: float
    error_after_m: float
    step_ratio: float

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def where(self) -> str:
        """Where a person reads it: seconds from the reference's start, else the pose index."""
        return f"pose {self.index}" if self.t_s is None else f"{self.t_s:.2f} s"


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
class ErrorTrend:
    """The least-squares line |e| ~ ``intercept_m`` + ``slope_m_per_m`` s through the error norms
    against the distance s travelled along the reference (m), and its ``r2``; ``weak`` when R^2
    is under WEAK_TREND_R2 (then no line is drawn)."""

    intercept_m: float
    slope_m_per_m: float
    r2: float

    @property
    def weak(self) -> bool:
        return self.r2 < WEAK_TREND_R2

    def fitted(self, distance_m: np.ndarray) -> np.ndarray:
        """The line's |e| (m) at ``distance_m``."""
        out: np.ndarray = self.intercept_m + self.slope_m_per_m * np.asarray(distance_m, dtype=np.float64)
        return out

    def to_dict(self) -> dict[str, Any]:
        return {"intercept_m": self.intercept_m, "slope_m_per_m": self.slope_m_per_m,
                "slope_pct": 100.0 * self.slope_m_per_m, "r2": self.r2, "weak": self.weak}

    def text(self) -> str:
        sign = "+" if self.slope_m_per_m >= 0 else "-"
        slope = f"{sign}{abs(100.0 * self.slope_m_per_m):.2g} m per 100 m"
        return f"error trend {slope} (R^2 {self.r2:.2f}{', weak' if self.weak else ''})"


@dataclass(frozen=True)
class Drift:
    """The drift from segment errors (see the module docstring): ``basis`` distance (``trans_pct``
    %, ``rot_deg_per_100m``) or time (``trans_m_per_s``, ``rot_deg_per_s``), over ``n_segments``
    segments of ``lengths`` (m or s: those some segment has); the rotation is None without
    orientations, everything None when no segment fits. ``share`` of the error variance (the
    slow part), the error's ``trend``, and the sim3 ``scale_drift``."""

    basis: str
    trans_pct: float | None
    rot_deg_per_100m: float | None
    trans_m_per_s: float | None
    rot_deg_per_s: float | None
    lengths: tuple[float, ...]
    n_segments: int
    share: float
    trend: ErrorTrend
    scale_drift: ScaleDrift | None

    def to_dict(self) -> dict[str, Any]:
        """The fields, and ``slope_pct``: the drift rate in % of distance (``trans_pct``) under the
        key earlier versions gave it, for the scripts that read it."""
        return {"basis": self.basis, "trans_pct": self.trans_pct, "slope_pct": self.trans_pct,
                "rot_deg_per_100m": self.rot_deg_per_100m,
                "trans_m_per_s": self.trans_m_per_s, "rot_deg_per_s": self.rot_deg_per_s,
                "lengths": list(self.lengths), "n_segments": self.n_segments, "share": self.share,
                "trend": self.trend.to_dict(),
                "scale_drift": None if self.scale_drift is None else self.scale_drift.to_dict()}

    def text(self) -> str:
        if not self.n_segments:
            return "drift: no segment fits the path"
        unit = "m" if self.basis == "distance" else "s"
        span = f"segments {_g(self.lengths[0])}-{_g(self.lengths[-1])} {unit}"
        if self.basis == "distance":
            out = f"drift {self.trans_pct:.2g} % of distance"
            if self.rot_deg_per_100m is not None:
                out += f", {self.rot_deg_per_100m:.2g} deg/100 m"
        else:
            out = f"drift {self.trans_m_per_s:.2g} m/s"
            if self.rot_deg_per_s is not None:
                out += f", {self.rot_deg_per_s:.2g} deg/s"
        out += f" ({span})"
        if self.scale_drift is not None:
            out += f", scale {self.scale_drift.min:.3f} .. {self.scale_drift.max:.3f}"
        return out


@dataclass(frozen=True)
class NoiseLevel:
    """The high-frequency error: ``rms_m`` of the error less its jumps and its moving mean over
    ``window_s`` seconds (or ``window_m`` metres without stamps), its ``share`` of the variance."""

    rms_m: float
    share: float
    window_s: float | None
    window_m: float | None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class Explained:
    """Shares of the error variance, each in [0, 1], adding up to 1: drift (the slow error),
    jumps, noise."""

    drift: float
    jumps: float
    noise: float

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class Diagnosis:
    """What kind of error it is (see the module docstring); ``dominant`` is None when the error
    does not vary."""

    dominant: str | None
    drift: Drift
    jumps: tuple[JumpEvent, ...]
    noise: NoiseLevel
    explained: Explained

    def to_dict(self) -> dict[str, Any]:
        return {"dominant": self.dominant, "drift": self.drift.to_dict(), "jumps": [j.to_dict() for j in self.jumps],
                "noise": self.noise.to_dict(), "explained": self.explained.to_dict()}

    def line(self) -> str:
        """One line for the text output: the dominant pattern first, at most MAX_LINE_JUMPS jumps
        (the largest) and how many more."""
        x = self.explained
        drift = self.drift.text()
        noise = f"noise {self.noise.rms_m:.2g} m RMS"
        n = len(self.jumps)
        if n:
            shown = sorted(largest(self.jumps, MAX_LINE_JUMPS), key=lambda j: j.index)
            listed = ", ".join(_jump_text(j) for j in shown)
            more = f" and {n - MAX_LINE_JUMPS} more" if n > MAX_LINE_JUMPS else ""
            jumps = f"{n} jump{'s' if n > 1 else ''} at {listed}{more}"
        else:
            jumps = "no jumps"
        trend = self.drift.trend.text()
        if self.dominant is None:
            return f"diagnosis: the error does not vary; {drift}; {jumps}"
        parts = {"drift": (drift, x.drift), "noise": (noise, x.noise), "jumps": (jumps, x.jumps)}
        head, share = parts.pop(self.dominant)
        rest = [f"{text} ({_pct(s)})" for _, (text, s) in parts.items()]
        return f"diagnosis: {head} explains {_pct(share)} of the error variance; " + "; ".join(rest) + f"; {trend}"


def largest(jumps: tuple[JumpEvent, ...], k: int) -> tuple[JumpEvent, ...]:
    """The ``k`` largest jumps by size (the first of equal ones first)."""
    return tuple(sorted(jumps, key=lambda j: -j.size_m)[:k])


def _g(x: float) -> str:
    return f"{x:.3g}"


def _pct(share: float) -> str:
    return f"{int(round(100 * share))} %"


def _jump_text(j: JumpEvent) -> str:
    deg = f", {j.size_deg:.2g} deg" if j.size_deg is not None else ""
    return f"{j.where()} ({j.size_m:.2g} m{deg}, {j.kind.replace('_', ' ')})"


# ------------------------------------------------------------------------------ windows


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


def _moving_mean(values: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """mean_{lo_i <= j < hi_i} values[j] of (n, c) values, by cumulative sums: O(n)."""
    c = np.zeros((values.shape[0] + 1,) + values.shape[1:])
    np.cumsum(values, axis=0, out=c[1:])
    out: np.ndarray = (c[hi] - c[lo]) / (hi - lo)[:, None]
    return out


def _variance(x: np.ndarray) -> float:
    """mean |x_i - mean x|^2 of (n, c) rows: mean |x_i|^2 - |mean x|^2."""
    mean = np.einsum("ij->j", x) / len(x)
    return float(np.einsum("ij,ij->", x, x)) / len(x) - float(mean @ mean)


def _poses_per(period_ns: float, seconds: float, lo: int, hi: int, no_stamps: int) -> int:
    """How many poses ``seconds`` span at the median period ``period_ns``
    (:func:`~slameval.core.timestamps.median_period`), within [lo, hi]; ``no_stamps`` poses when
    there is no period (no stamps, or none increasing: 0)."""
    if not period_ns > 0:
        return no_stamps
    return int(np.clip(round(seconds * 1e9 / period_ns), lo, hi))


# ------------------------------------------------------------------------------ outstanding steps


def outstanding_steps(size: np.ndarray, allowed: np.ndarray, neighbours: int,
                      medians: float = JUMP_MEDIANS) -> list[tuple[int, int]]:
    """Events [(first step, last step)] among step sizes ``size`` (m,): the steps larger than
    ``medians`` times the median size (and than 1e-9) where ``allowed``, those fewer than
    MIN_SIDE steps apart as one event, kept when its largest step is at least JUMP_NEIGHBOURS
    times the second largest step within ``neighbours`` steps either side (the two steps next to
    the event left out) and MIN_SIDE poses lie on either side of it."""
    m = len(size)
    if m < 2 * MIN_SIDE:
        return []
    floor = max(medians * median(size), 1e-9)
    cand = np.flatnonzero((size > floor) & allowed)
    if not cand.size:
        return []
    breaks = np.flatnonzero(np.diff(cand) >= MIN_SIDE)
    first = np.concatenate([cand[:1], cand[breaks + 1]])
    last = np.concatenate([cand[breaks], cand[-1:]])
    # MIN_SIDE poses before (poses 0 .. first) and after (poses last + 1 .. m)
    inner = (first + 1 >= MIN_SIDE) & (m - last >= MIN_SIDE)
    first, last = first[inner], last[inner]
    if not first.size:
        return []
    # the largest step of each event (last + 1 < m: MIN_SIDE poses follow it)
    peak = np.maximum.reduceat(size, np.ravel(np.column_stack([first, last + 1])))[::2]
    # the neighbours: steps first - neighbours .. first - 2 and last + 2 .. last + neighbours
    offsets = np.arange(1, neighbours)
    left = first[:, None] - 1 - offsets[None, :]
    right = last[:, None] + 1 + offsets[None, :]
    idx = np.concatenate([left, right], axis=1)
    valid = (idx >= 0) & (idx < m)
    near = np.where(valid, size[np.clip(idx, 0, m - 1)], -np.inf)
    near.sort(axis=1)
    second = near[:, -2] if near.shape[1] >= 2 else np.full(len(first), -np.inf)
    second = np.where(np.isfinite(second), second, np.where(np.isfinite(near[:, -1]), near[:, -1], 0.0))
    keep = peak >= JUMP_NEIGHBOURS * second
    return [(int(a), int(b)) for a, b in zip(first[keep], last[keep])]


def _windowed_median(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The per-column median of x[lo_k:hi_k] for each k ((k, c); each window non-empty)."""
    width = int((hi - lo).max())
    idx = lo[:, None] + np.arange(width)[None, :]
    rows = np.where((idx < hi[:, None])[:, :, None], x[np.minimum(idx, len(x) - 1)], np.nan)
    out: np.ndarray = np.nanmedian(rows, axis=1)
    return out


def _level_shifts(x: np.ndarray, allowed: np.ndarray, hole: np.ndarray, neighbours: int, level: int,
                  far: int) -> list[tuple[int, int]]:
    """The jumps of the error series ``x`` (n, c): :func:`outstanding_steps` of its steps that
    also change it for good (points (b), (c) and (e) of the module docstring); ``hole`` marks the
    steps over a stretch without pairs."""
    step = vector_norms(np.diff(x, axis=0))
    events = outstanding_steps(step, allowed, neighbours)
    if not events:
        return []
    first, last = np.array(events).T
    bounds = np.ravel(np.column_stack([first, last + 1]))  # last + 1 < len(step): MIN_SIDE poses follow
    if np.count_nonzero(hole) >= 3:
        # over a stretch without pairs the error moves unseen: such a step is a jump only when it is
        # among the two largest of them and JUMP_NEIGHBOURS times the third largest
        top = np.sort(step[hole])
        peak = np.maximum.reduceat(step, bounds)[::2]
        over_hole = np.logical_or.reduceat(hole, bounds)[::2]
        kept = ~over_hole | (peak >= max(top[-2], JUMP_NEIGHBOURS * top[-3]))
        first, last = first[kept], last[kept]
        if not first.size:
            return []
    n = len(x)
    prev_end = np.concatenate([[0], last[:-1] + 1])  # the first pose after the previous event
    next_start = np.concatenate([first[1:], [n - 1]])  # the last pose before the next event
    net = x[last + 1] - x[first]
    # each event's largest departure |x_j - x_first| over its poses first + 1 .. last + 1
    offsets = np.arange(int((last - first).max()) + 1)
    at = np.minimum(first[:, None] + 1 + offsets[None, :], (last + 1)[:, None])
    reach = vector_norms((x[at] - x[first][:, None, :]).reshape(-1, x.shape[1])).reshape(at.shape).max(axis=1)
    net_norm = vector_norms(net)
    unit = net / np.maximum(net_norm, 1e-300)[:, None]
    keep = net_norm >= NET_SHARE * reach
    for span, share in ((level, PERSIST), (far, PERSIST_FAR)):
        before = _windowed_median(x, np.maximum(prev_end, first - span + 1), first + 1)
        after = _windowed_median(x, last + 1, np.minimum(next_start, last + span) + 1)
        keep &= np.einsum("ij,ij->i", after - before, unit) >= share * net_norm
    # an excursion and its return (two events within the far window that undo each other) are none
    close = first[1:] - last[:-1] <= far
    undone = vector_norms(net[1:] + net[:-1]) < NET_SHARE * np.maximum(net_norm[1:], net_norm[:-1])
    back = np.flatnonzero(close & undone)
    keep[back] = keep[back + 1] = False
    return [(int(a), int(b)) for a, b in zip(first[keep], last[keep])]


def _rotation_vectors_deg(q: np.ndarray) -> np.ndarray:
    """Rotation vectors (deg) of unit quaternions (n, 4) xyzw: angle 2 atan2(|v|, w) along v."""
    q = np.where(q[:, 3:] < 0, -q, q)
    s = vector_norms(q[:, :3])
    angle = 2.0 * np.arctan2(s, q[:, 3])
    out: np.ndarray = q[:, :3] * (np.degrees(angle) / np.where(s > 0, s, 1.0))[:, None]
    return out


# ------------------------------------------------------------------------------ drift


def _segment_drift(ref: Trajectory, est: Trajectory, dist: np.ndarray
                   ) -> tuple[str, tuple[float, ...], dict[str, float | None], int]:
    """(basis, the lengths some segment has, {trans, rot}, n_segments) of the segment errors (see
    the module docstring): trans in m per m or m/s, rot in deg per m or deg/s."""
    n = len(ref)
    path = float(dist[-1]) if n else 0.0
    if path >= MOVING_MIN_M or ref.stamps_ns is None:
        basis, along = "distance", dist
        lengths = KITTI_LENGTHS if path >= KITTI_MIN_PATH_M else tuple(f * path for f in PATH_FRACTIONS)
    else:
        basis = "time"
        along = (ref.stamps_ns - ref.stamps_ns[0]) * 1e-9
        lengths = tuple(f * float(along[-1]) for f in PATH_FRACTIONS)
    step = max(1, -(-n // MAX_SEGMENT_STARTS))
    first = np.arange(0, n, step)
    lens = np.asarray(lengths, dtype=np.float64)
    f = np.repeat(first, len(lens))
    length = np.tile(lens, len(first))
    last = np.searchsorted(along, along[f] + length, side="right")
    ok = (last < n) & (length > 0)
    f, length, last = f[ok], length[ok], last[ok]
    out: dict[str, float | None] = {"trans": None, "rot": None}
    used = tuple(float(x) for x in lens if np.any(length == x))
    if not f.size:
        return basis, used, out, 0
    dq = ref.positions[last] - ref.positions[f]
    dp = est.positions[last] - est.positions[f]
    qg, qp = ref.orientations_xyzw, est.orientations_xyzw
    if qg is not None and qp is not None:
        # t(E) = R_p,f^T (p_l - p_f) against R_g,f^T (g_l - g_f), each in its first pose's frame;
        # angle(E) = angle((q_p,f^-1 q_p,l)^-1 (q_g,f^-1 q_g,l)) (the quaternions of the segments'
        # ends only)
        t_err = vector_norms(quat_rotate(quat_conjugate(qg[f]), dq) - quat_rotate(quat_conjugate(qp[f]), dp))
        moved_g = quat_multiply(quat_conjugate(qg[f]), qg[last])
        moved_p = quat_multiply(quat_conjugate(qp[f]), qp[last])
        out["rot"] = float(np.mean(np.degrees(relative_angle(moved_p, moved_g)) / length))
    else:  # positions only: the difference of the two displacements, in the aligned frame
        t_err = vector_norms(dq - dp)
    out["trans"] = float(np.mean(t_err / length))
    return basis, used, out, int(f.size)


def _trend(norm: np.ndarray, dist: np.ndarray) -> ErrorTrend:
    """The least-squares line through (dist_i, norm_i) and its R^2 (0 when either is constant)."""
    s = dist - dist.mean()
    y = norm - norm.mean()
    ss, yy = float(s @ s), float(y @ y)
    if ss <= 0:
        return ErrorTrend(float(norm.mean()), 0.0, 0.0)
    slope = float(s @ y) / ss
    r2 = slope * slope * ss / yy if yy > 0 else 0.0
    return ErrorTrend(float(norm.mean()) - slope * float(dist.mean()), slope, min(r2, 1.0))


def _scale_drift(ref: np.ndarray, est: np.ndarray, dist: np.ndarray) -> ScaleDrift | None:
    """Umeyama's Sim(3) scale of ``est`` to ``ref`` (n, 3) in windows of SCALE_WINDOW of the path
    every SCALE_STRIDE: s = tr(D S) / var(est) from each window's covariance (a loop over the
    ~19 windows, each centred on its own means)."""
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


# ------------------------------------------------------------------------------ diagnosis


def diagnose(ref: Trajectory, est_aligned: Trajectory, errors: np.ndarray | None = None, *, align: str,
             relation: str = "trans", time_origin_ns: int | None = None,
             tracking_gaps_s: tuple[tuple[float, float], ...] = ()) -> Diagnosis:
    """The diagnosis of matched, aligned poses (``ApeResult.ref``, ``.est_aligned``); ``errors``
    are the per-pose trans errors (m) when ``relation`` is trans (``ApeResult.errors``), else they
    are computed from the positions; ``align`` the alignment method used; ``time_origin_ns`` the
    reference's first stamp as read (jumps' ``t_s`` count from it; the first matched stamp
    without it); ``tracking_gaps_s`` the coverage's gaps (seconds from that origin), across which
    no step is a jump. See the module docstring."""
    n = len(ref)
    if len(est_aligned) != n:
        raise ValueError(f"ref and est_aligned must be matched pairs, got {n} and {len(est_aligned)} poses")
    e = est_aligned.positions - ref.positions
    if relation == "trans" and errors is not None:
        norm = np.asarray(errors, dtype=np.float64)
        if norm.shape != (n,):
            raise ValueError(f"errors must have shape ({n},), got {norm.shape}")
    else:
        norm = vector_norms(e)
    stamps = est_aligned.stamps_ns
    dist = ref.distances()
    scale = _scale_drift(ref.positions, est_aligned.positions, dist) if align == "sim3" else None
    trend = _trend(norm, dist) if n else ErrorTrend(0.0, 0.0, 0.0)

    basis, lengths, rates, n_segments = _segment_drift(ref, est_aligned, dist)

    def drift(share: float) -> Drift:
        per_100 = 100.0 if basis == "distance" else 1.0
        trans = None if rates["trans"] is None else per_100 * rates["trans"]
        rot = None if rates["rot"] is None else per_100 * rates["rot"]
        if basis == "distance":
            return Drift(basis, trans, rot, None, None, lengths, n_segments, share, trend, scale)
        return Drift(basis, None, None, trans, rot, lengths, n_segments, share, trend, scale)

    var_e = _variance(e) if n else 0.0
    # below ~64 ulps of the coordinates the error is round-off: it does not vary
    resolution = 64 * np.finfo(np.float64).eps * max(1.0, float(np.abs(ref.positions).max()) if n else 1.0)
    if n < 2 or not var_e > resolution * resolution:
        return Diagnosis(None, drift(0.0), (), NoiseLevel(0.0, 0.0, None, None), Explained(0.0, 0.0, 0.0))
    # jumps: in the position error, and for rot / full in the rotation error too
    allowed = np.ones(n - 1, dtype=bool)
    ref_stamps = ref.stamps_ns  # the reference's clock, where t_s and the gaps count
    origin_ns = time_origin_ns if time_origin_ns is not None else (None if ref_stamps is None else int(ref_stamps[0]))
    if ref_stamps is not None and tracking_gaps_s:
        assert origin_ns is not None
        middles = np.array([0.5 * (a + b) for a, b in tracking_gaps_s])
        k = np.searchsorted((ref_stamps - origin_ns) * 1e-9, middles) - 1  # the step over each gap's middle
        allowed[k[(k >= 0) & (k < n - 1)]] = False
    period = 0.0 if stamps is None else median_period(stamps)
    hole = np.zeros(n - 1, dtype=bool)
    if stamps is not None:  # steps over a stretch without pairs: max(HOLE_PERIODS median intervals, HOLE_S)
        hole = np.diff(stamps) > max(HOLE_PERIODS * period, HOLE_S * 1e9)
    neighbours = _poses_per(period, NEIGHBOUR_S, NEIGHBOUR_MIN_STEPS, 10**6, NEIGHBOUR_MIN_STEPS)
    level = _poses_per(period, LEVEL_S, *LEVEL_POSES, LEVEL_POSES[0])
    far = _poses_per(period, LEVEL_FAR * LEVEL_S, level, LEVEL_FAR * LEVEL_POSES[1], LEVEL_FAR * LEVEL_POSES[0])
    events = _level_shifts(e, allowed, hole, neighbours, level, far)
    rot_err = None
    q_ref, q_est = ref.orientations_xyzw, est_aligned.orientations_xyzw
    if q_ref is not None and q_est is not None and (events or relation in ("rot", "full")):
        rot_err = quat_multiply(quat_conjugate(q_ref), q_est)  # the rotation error R_ref^T R_est
        if relation in ("rot", "full"):
            events = _merge(events, _level_shifts(_rotation_vectors_deg(rot_err), allowed, hole, neighbours, level,
                                                  far))
    # shares, step by step: the jumps, the slow part of the rest, the noise that is left
    rest = e
    share_jumps = 0.0
    if events:
        first = np.array([a for a, _ in events])
        last = np.array([b for _, b in events])
        changes = np.zeros((n - 1, 3))
        changes[last] = e[last + 1] - e[first]  # each event's net change, from the pose after it
        jump_part = np.zeros_like(e)
        np.cumsum(changes, axis=0, out=jump_part[1:])
        var_j = _variance(e - jump_part)
        if var_j < var_e:
            rest, share_jumps = e - jump_part, (var_e - var_j) / var_e
    if stamps is not None:
        lo, hi = _window_bounds(stamps, int(SLOW_WINDOW_S * 1e9))
    else:
        lo, hi = _window_bounds(dist, SLOW_WINDOW_M)
    slow = _moving_mean(rest, lo, hi)
    var_rest, var_noise = _variance(rest), _variance(rest - slow)
    share_drift = 0.0
    noise_part = rest
    if var_noise < var_rest:
        noise_part, share_drift = rest - slow, (var_rest - var_noise) / var_e
    share_noise = max(0.0, 1.0 - share_jumps - share_drift)
    explained = Explained(share_drift, share_jumps, share_noise)
    centred = noise_part - noise_part.mean(axis=0)
    noise = NoiseLevel(float(np.sqrt(np.einsum("ij,ij->", centred, centred) / n)), share_noise,
                       SLOW_WINDOW_S if stamps is not None else None, None if stamps is not None else SLOW_WINDOW_M)
    step = vector_norms(np.diff(e, axis=0))
    step_median = max(median(step), 1e-300)
    jumps = tuple(_event(a, b, e, step, step_median, norm, rot_err, stamps, ref_stamps, origin_ns, level)
                  for a, b in events)
    shares = {"drift": share_drift, "jumps": share_jumps, "noise": share_noise}
    return Diagnosis(max(shares, key=lambda k: shares[k]), drift(share_drift), jumps, noise, explained)


def _merge(a: list[tuple[int, int]], b: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """The events of ``a`` and ``b`` in order, those that overlap or lie within MIN_SIDE steps of
    each other as one."""
    out: list[tuple[int, int]] = []
    for first, last in sorted(a + b):
        if out and first - out[-1][1] < MIN_SIDE:
            out[-1] = (out[-1][0], max(out[-1][1], last))
        else:
            out.append((first, last))
    return out


def _mean_quat(q: np.ndarray) -> np.ndarray:
    """The normalised sum of quaternions of one hemisphere: their mean rotation when they are close."""
    m: np.ndarray = q.sum(axis=0)
    out: np.ndarray = m / np.linalg.norm(m)
    return out


def _event(first: int, last: int, e: np.ndarray, step: np.ndarray, step_median: float, norm: np.ndarray,
           rot_err: np.ndarray | None, stamps: np.ndarray | None, ref_stamps: np.ndarray | None,
           origin_ns: int | None, level: int) -> JumpEvent:
    """The JumpEvent of the error's steps first..last (step i goes from pose i to pose i + 1;
    ``step`` their lengths, ``step_median`` the median of them)."""
    n = len(e)
    before = slice(max(first - level + 1, 0), first + 1)
    after = slice(last + 1, min(last + 1 + level, n))
    net = e[last + 1] - e[first]
    size = float(np.sqrt(net @ net))
    before_m, after_m = float(norm[before].mean()), float(norm[after].mean())
    if before_m - after_m >= 0.5 * size:  # the error falls back by half the jump or more
        kind = "loop_closure"
    elif after_m - before_m >= 0.5 * size:  # it grows by as much
        kind = "tracking_failure"
    else:
        kind = "unknown"
    deg = None
    if rot_err is not None:
        q = rot_err[before.start:after.stop]
        q = np.where((q @ q[first - before.start])[:, None] < 0, -q, q)
        q_before = _mean_quat(q[:first + 1 - before.start])
        q_after = _mean_quat(q[last + 1 - before.start:])
        deg = float(np.degrees(relative_angle(q_before[None], q_after[None]))[0])
    index = first + int(np.argmax(step[first:last + 1])) + 1  # the pose after the event's largest step
    stamp = t = None
    if stamps is not None:
        stamp = float(ns_to_float_seconds(stamps[index:index + 1])[0])
    if ref_stamps is not None and origin_ns is not None:
        t = float(ref_stamps[index] - origin_ns) * 1e-9
    ratio = float(step[index - 1] / step_median)
    return JumpEvent(index, stamp, t, size, deg, kind, before_m, after_m, ratio)


# ------------------------------------------------------------------------------ a lone trajectory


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
        lo_pose, hi_pose = _window_bounds(stamps_ns, int(TREND_S * 1e9))
    else:
        h = np.ones(n - 1)
        lo_pose, hi_pose = _window_bounds(np.arange(n), TREND_STEPS)
    # step j is in step i's window when poses j and j + 1 are in pose i's: lo_i <= j < hi_i - 1
    idx = np.arange(n - 1)
    lo = np.minimum(lo_pose[:-1], idx)
    hi = np.maximum(hi_pose[:-1] - 1, idx + 1)
    sum_d = (_moving_mean(d, lo, hi) * (hi - lo)[:, None]) - d
    sum_h = _moving_mean(h[:, None], lo, hi)[:, 0] * (hi - lo) - h
    r = d - sum_d * (h / np.where(sum_h > 0, sum_h, np.inf))[:, None]
    size = vector_norms(r)
    neighbours = _poses_per(period, NEIGHBOUR_S, NEIGHBOUR_MIN_STEPS, 10**6, NEIGHBOUR_MIN_STEPS)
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
