"""What the figures (:mod:`slameval.output.figures`) and the HTML report
(:mod:`slameval.output.report`) show of a command's results: plain numpy and dataclasses, no
matplotlib.

:func:`views_of` turns ``[(result, est_info), ...]`` of one metric into :class:`Figures`: the
shared titles and one :class:`View` per estimate (matched positions, the per-pose value the
estimate is coloured by, the errors and the pose each belongs to). Each metric kind declares its
view and titles once, in :data:`KINDS`. The helpers below are what both outputs compute alike:
display decimation that keeps extremes (:func:`decimate_indices`), the error's x axis
(:func:`x_values`), the projection plane, box-plot numbers and histogram bins (computed on every
value, never on the decimated copy).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from slameval.core.errors import SlamevalError
from slameval.core.rotations import euler_sxyz, vector_norms
from slameval.core.timestamps import median_period
from slameval.metrics.diagnosis_results import largest
from slameval.metrics.motion import RELATION_TITLES, relative_motion_matrix
from slameval.output.plot_options import X_AXES

if TYPE_CHECKING:
    from slameval.metrics.absolute import ApeResult
    from slameval.metrics.kitti import KittiResult
    from slameval.metrics.relative import RpeResult
    from slameval.metrics.subtrajectory import RelResult

GAP_FACTOR = 5.0  # a line breaks where consecutive stamps are further apart than this x the median period
SMALL_COORDINATE = 1e4  # m: coordinates up to this are shown as they are (float32 keeps ~1 mm there)
MAX_DISPLAY_POINTS = 20_000  # beyond this a line is drawn from a decimated copy
MAX_FLIERS = 200

REL_ERRORS = (
    ("trans_pct", "translation error (%)"),
    ("rot_per_m", "rotation error (deg / m)"),
    ("yaw", "yaw error (deg)"),
    ("gravity", "gravity direction error (deg)"),
)


@dataclass
class View:
    """What is drawn of one estimate, whatever the metric.

    ``ref`` / ``est`` (N, 3) matched positions (the estimate aligned), ``values`` (N,) the
    per-pose value the estimate is coloured by (None: no colouring), ``at`` (M,) the pose index
    each error belongs to and ``errors`` (M,) the errors themselves (M may be 0). ``result`` is
    the metric's result (ApeResult, RpeResult, KittiResult or RelResult).

    ``on_path``: the errors are drawn as dots on the reference at their poses ``at`` and the
    estimate is not drawn (rpe: a relative error belongs to the pair's start, and the
    estimate's frame is not the reference's); ``vectors``: error vectors join matched poses."""

    label: str
    info: dict
    result: Any
    ref: np.ndarray
    est: np.ndarray
    stamps_ns: np.ndarray | None
    values: np.ndarray | None
    at: np.ndarray
    errors: np.ndarray
    on_path: bool = False
    vectors: bool = True
    estimate: str = ""  # the estimate's name without what varies per result (rpe's delta); "" : the label
    _distances: np.ndarray | None = field(default=None, repr=False)
    _runs: np.ndarray | None = field(default=None, repr=False)

    @property
    def n(self) -> int:
        return len(self.ref)

    @property
    def coloured(self) -> np.ndarray | None:
        """What the trajectory panel colours: the errors on the path (``on_path``), else the
        per-pose ``values``; None when nothing is coloured."""
        if self.on_path:
            return self.errors if len(self.errors) else None
        return self.values if self.values is not None and self.n > 1 else None

    @property
    def distances(self) -> np.ndarray:
        """Travelled distance along the matched reference at each pose (m)."""
        if self._distances is None:
            d = np.zeros(self.n)
            if self.n > 1:
                np.cumsum(vector_norms(np.diff(self.ref, axis=0)), out=d[1:])
            self._distances = d
        return self._distances

    @property
    def runs(self) -> np.ndarray:
        """The run each pose belongs to (N,) int: a new run starts after each gap in the stamps
        (:func:`gap_starts`); all 0 without stamps."""
        if self._runs is None:
            self._runs = run_labels(self.stamps_ns, self.n)
        return self._runs


@dataclass
class Figures:
    """Titles shared by every estimate of one command's results."""

    metric: str
    title: str  # e.g. "APE translation (m)"
    unit: str
    alignment: str  # e.g. "SE(3) Umeyama alignment"
    colour_label: str  # what the estimate's colour shows
    views: list[View]
    trajectory_note: str = ""  # after the trajectory's title, e.g. " (sequence 1 of 3)"

    @property
    def estimates(self) -> list[str]:
        """The estimates' names, each once, in order (rpe's deltas of one estimate: one name)."""
        return list(dict.fromkeys(v.estimate or v.label for v in self.views))

    @property
    def subject(self) -> str:
        """What the figure is of: the one estimate's name, else ``N estimates``."""
        names = self.estimates
        return names[0] if len(names) == 1 else f"{len(names)} estimates"


MARKED_JUMPS = 10  # figures and the report mark the largest jumps, at most this many


def jumps_of(view: View) -> tuple[Any, ...]:
    """The jumps the diagnosis found in the view's result that figures mark (``ApeResult.diagnosis``,
    :class:`~slameval.metrics.diagnosis_results.JumpEvent`: ``index`` is the matched pose after the jump):
    the MARKED_JUMPS largest, in time order; none without a diagnosis."""
    diagnosis = getattr(view.result, "diagnosis", None)
    if diagnosis is None:
        return ()
    return tuple(sorted(largest(diagnosis.jumps, MARKED_JUMPS), key=lambda j: j.index))


def result_note(result: object) -> str:
    """What goes beside a result's number: its coverage (% of the reference's time span) and
    its warnings' codes, e.g. ``coverage 40 %, warning alignment_degenerate``, and the extrinsic
    applied to it; "" without any."""
    parts = []
    cov = getattr(result, "coverage", None)
    if cov is not None and cov.percent is not None:
        parts.append(f"coverage {cov.percent:.3g} %")
    codes = list(dict.fromkeys(w.code for w in getattr(result, "warnings", ())))
    if codes:
        parts.append(("warnings " if len(codes) > 1 else "warning ") + ", ".join(codes))
    extrinsic = getattr(result, "extrinsic", None)
    if extrinsic is not None:
        parts.append(extrinsic.note())
    return ", ".join(parts)


def labels_for(paths: list[str]) -> list[str]:
    """Short legend names: the file names, or the whole paths where file names repeat."""
    names = [os.path.basename(p) or p for p in paths]
    if len(set(names)) == len(names):
        return names
    return [p if names.count(n) > 1 else n for p, n in zip(paths, names)]


# --------------------------------------------------------------------------- the kinds


def _ape_view(res: ApeResult, info: dict, label: str) -> View:
    n = len(res.errors)
    return View(label, info, res, res.ref.positions, res.est_aligned.positions, res.ref.stamps_ns,
                res.errors, np.arange(n, dtype=np.int64), res.errors)


def _rpe_view(res: RpeResult, info: dict, label: str) -> View:
    order = np.argsort(res.first, kind="stable")
    first, errors = res.first[order], res.errors[order]
    # each pose takes the error of the last pair starting at or before it
    k = np.searchsorted(first, np.arange(len(res.ref)), side="right") - 1
    values = errors[np.maximum(k, 0)]
    return View(label, info, res, res.ref.positions, res.est_aligned.positions, res.ref.stamps_ns,
                values, first.astype(np.int64), errors, on_path=True, vectors=False)


def _kitti_view(res: KittiResult, info: dict, label: str) -> View:
    """The first (often only) sequence: its segments' translation error (%) at their first
    frame; each pose is coloured by the mean error of the segments starting at or before it."""
    ref, est = res.ref, res.est
    seg = res.segments
    mine = np.asarray(seg.sequence) == 0
    first = np.asarray(seg.first_frame, dtype=np.int64)[mine]
    t_pct = 100.0 * np.asarray(seg.t_err, dtype=np.float64)[mine]
    order = np.argsort(first, kind="stable")
    first, t_pct = first[order], t_pct[order]
    n = min(len(ref), len(est))
    values = None
    if len(first):
        starts, inv = np.unique(first, return_inverse=True)
        mean = np.bincount(inv, weights=t_pct) / np.bincount(inv)
        k = np.searchsorted(starts, np.arange(n), side="right") - 1
        values = mean[np.maximum(k, 0)]
    stamps = ref.stamps_ns[:n] if ref.stamps_ns is not None else None
    return View(label, info, res, ref.positions[:n], est.positions[:n], stamps, values, first, t_pct)


def _rel_view(res: RelResult, info: dict, label: str) -> View:
    ref, est = res.ref, res.est_aligned
    diff = vector_norms(est.positions - ref.positions)
    return View(label, info, res, ref.positions, est.positions, ref.stamps_ns, diff,
                np.zeros(0, dtype=np.int64), np.zeros(0))


def _ape_titles(first: ApeResult | RpeResult, views: list[View], extra: str = "") -> Figures:
    title = f"{first.metric.upper()} {RELATION_TITLES[first.relation]} ({first.unit})" + extra
    return Figures(first.metric, title, first.unit, first.alignment.title, title, views)


def _rpe_titles(first: RpeResult, views: list[View]) -> Figures:
    deltas = rpe_deltas(views)
    if len(deltas) == 1:
        return _ape_titles(first, views, f", delta {first.delta:g} {first.delta_unit}")
    units = list(dict.fromkeys(unit for _, unit in deltas))
    said = (", ".join(f"{d:g}" for d, _ in deltas) + f" {units[0]}" if len(units) == 1
            else ", ".join(f"{d:g} {unit}" for d, unit in deltas))
    return _ape_titles(first, views, f", deltas {said}")


def rpe_deltas(views: list[View]) -> list[tuple[float, str]]:
    """The (delta, unit) of rpe views, each once, in order."""
    return list(dict.fromkeys((float(v.result.delta), str(v.result.delta_unit)) for v in views))


def delta_text(result: RpeResult) -> str:
    """An rpe result's delta as labels say it: ``delta 1 m``."""
    return f"delta {result.delta:g} {result.delta_unit}"


def _kitti_titles(first: KittiResult, views: list[View]) -> Figures:
    proto = "" if first.is_kitti_protocol else " (custom segments)"
    note = f" (sequence 1 of {len(first.refs)})" if len(first.refs) > 1 else ""
    return Figures("kitti", "KITTI odometry segment errors" + proto, "%", "no alignment (as the devkit)",
                   "translation error of the segments starting here (%)", views, note)


def _rel_titles(first: RelResult, views: list[View]) -> Figures:
    return Figures("rel", "relative error over sub-trajectories (rpg)", "", first.alignment.title,
                   "position difference after alignment (m)", views)


@dataclass(frozen=True)
class ViewKind:
    """How one metric kind is viewed: each estimate's :class:`View` and the shared titles
    (made from the first result)."""

    view: Callable[[Any, dict, str], View]
    titles: Callable[[Any, list[View]], Figures]


KINDS: dict[str, ViewKind] = {
    "ape": ViewKind(_ape_view, _ape_titles),
    "rpe": ViewKind(_rpe_view, _rpe_titles),
    "kitti": ViewKind(_kitti_view, _kitti_titles),
    "rel": ViewKind(_rel_view, _rel_titles),
}


def _metric(result: object) -> str:
    metric = getattr(result, "metric", None)
    if metric not in KINDS:
        raise SlamevalError(f"cannot draw a result of kind {type(result).__name__} (metric {metric!r})")
    return metric


def views_of(results: list) -> Figures:
    """The view model of ``results`` [(result, est_info), ...] (all of one metric)."""
    if not results:
        raise SlamevalError("nothing to draw: no result")
    metrics = {_metric(r) for r, _ in results}
    if len(metrics) != 1:
        raise SlamevalError(f"cannot draw results of different metrics together: {sorted(metrics)}")
    kind = KINDS[metrics.pop()]
    paths = [str(info.get("path", f"estimate {i + 1}")) for i, (_, info) in enumerate(results)]
    unique = list(dict.fromkeys(paths))  # one estimate's results (rpe's deltas) share its path and its name
    by_path = [dict(zip(unique, labels_for(unique)))[p] for p in paths]
    labels = [str(info.get("label") or label) for (_, info), label in zip(results, by_path)]  # --label, FILE:TOPIC
    views = [kind.view(res, info, label) for (res, info), label in zip(results, labels)]
    for view in views:
        view.estimate = view.label
    if kind is KINDS["rpe"] and len(rpe_deltas(views)) > 1:  # each result labelled by its delta
        for view in views:
            view.label = f"{view.estimate}, {delta_text(view.result)}"
    return kind.titles(results[0][0], views)


# --------------------------------------------------------------------------- shared numbers


def decimate_indices(values: np.ndarray | int, max_points: int = MAX_DISPLAY_POINTS) -> np.ndarray:
    """Sorted indices of at most ~``max_points`` samples that draw like all of ``values``:
    in each of ``max_points / 4`` consecutive buckets the first, last, smallest and largest
    (an integer ``values`` gives evenly spaced indices of that many points). The first and last
    index are always kept."""
    if isinstance(values, (int, np.integer)):
        n = int(values)
        if n <= max_points:
            return np.arange(n, dtype=np.int64)
        return np.unique(np.linspace(0, n - 1, max_points).round().astype(np.int64))
    v = np.asarray(values, dtype=np.float64)
    n = len(v)
    if n <= max_points:
        return np.arange(n, dtype=np.int64)
    buckets = max(max_points // 4, 1)
    size = math.ceil(n / buckets)
    buckets = math.ceil(n / size)
    pad = buckets * size - n
    lo = np.concatenate([v, np.full(pad, np.inf)]).reshape(buckets, size)
    hi = np.concatenate([v, np.full(pad, -np.inf)]).reshape(buckets, size)
    lo = np.where(np.isnan(lo), np.inf, lo)
    hi = np.where(np.isnan(hi), -np.inf, hi)
    base = np.arange(buckets, dtype=np.int64) * size
    keep = np.concatenate([
        base,
        np.minimum(base + size - 1, n - 1),
        base + np.argmin(lo, axis=1),
        base + np.argmax(hi, axis=1),
        [n - 1],
    ])
    return np.unique(np.minimum(keep, n - 1))


def x_values(view: View, at: np.ndarray, x_axis: str, t0_ns: int | None = None) -> tuple[np.ndarray, str]:
    """x of the errors located at poses ``at``: seconds since ``t0_ns`` (default: the view's
    first stamp), metres travelled along the reference, or the pose index; and the axis label.
    Without timestamps (KITTI) time falls back to the index."""
    if x_axis not in X_AXES:
        raise SlamevalError(f"unknown --plot-x {x_axis!r}; choose one of {', '.join(X_AXES)}")
    if x_axis == "time" and view.stamps_ns is not None:
        t0 = view.stamps_ns[0] if t0_ns is None else t0_ns
        return (view.stamps_ns[at] - t0) / 1e9, "time (s)"
    if x_axis == "distance":
        return view.distances[at], "distance travelled (m)"
    return at.astype(np.float64), "pose index" + (" (no timestamps)" if x_axis == "time" else "")


def gap_starts(stamps_ns: np.ndarray | None, factor: float = GAP_FACTOR) -> np.ndarray:
    """Indices i >= 1 where a line must break: ``stamps[i] - stamps[i-1]`` longer than
    ``factor`` x the median of the positive periods (no stamps, or fewer than 3: none)."""
    if stamps_ns is None or len(stamps_ns) < 3:
        return np.zeros(0, dtype=np.int64)
    period = median_period(stamps_ns)
    if period == 0.0:  # no positive step
        return np.zeros(0, dtype=np.int64)
    return np.flatnonzero(np.diff(stamps_ns) > factor * period) + 1


def run_labels(stamps_ns: np.ndarray | None, n: int) -> np.ndarray:
    """The run of each of ``n`` poses (N,) int64, 0, 1, ...: a new run starts at each of
    :func:`gap_starts` of ``stamps_ns``; all 0 without stamps."""
    r = np.zeros(n, dtype=np.int64)
    r[gap_starts(stamps_ns)] = 1
    return np.cumsum(r)


def keep_run_ends(idx: np.ndarray, runs: np.ndarray) -> np.ndarray:
    """Display indices ``idx`` with the last pose before and the first pose after every run
    boundary of ``runs`` added, so a decimated line still ends and restarts at each gap."""
    edges = np.flatnonzero(np.diff(runs)) + 1
    if edges.size == 0:
        return idx
    return np.union1d(idx, np.concatenate([edges - 1, edges]))


def breaks_of(idx: np.ndarray, runs: np.ndarray) -> np.ndarray:
    """Positions k (>= 1) in the display indices ``idx`` where a new run starts (the line from
    ``idx[k-1]`` to ``idx[k]`` crosses a gap and is not drawn)."""
    if len(idx) < 2:
        return np.zeros(0, dtype=np.int64)
    return np.flatnonzero(np.diff(runs[idx]) != 0) + 1


def with_breaks(values: np.ndarray, breaks: np.ndarray) -> np.ndarray:
    """``values`` (M,) or (M, d) as floats with a NaN row inserted before each of ``breaks``,
    so a plotted line breaks there."""
    v = np.asarray(values, dtype=np.float64)
    return np.insert(v, breaks, np.nan, axis=0) if len(breaks) else v


def display_origin(points: np.ndarray) -> np.ndarray:
    """What is subtracted from positions (N, 3) before they are shown: nothing (zeros) while
    every coordinate is within :data:`SMALL_COORDINATE` m and the path spans more than a
    thousandth of its distance from the origin; else the first point rounded down to a
    multiple of the power of ten at or above the largest extent (UTM: e.g. (458000, 5429000,
    0)), so ticks stay short and exact, and the origin is stated beside them."""
    p = np.asarray(points, dtype=np.float64)
    p = p[np.all(np.isfinite(p), axis=1)]
    if len(p) == 0:
        return np.zeros(3)
    far = float(np.abs(p).max())
    extent = float((p.max(axis=0) - p.min(axis=0)).max())
    if far <= SMALL_COORDINATE and far <= 1e3 * max(extent, 1e-3):
        return np.zeros(3)
    step = 10.0 ** math.ceil(math.log10(max(extent, 1e-3)))
    return np.floor(p[0] / step) * step


def axis_label(axis: str, origin: np.ndarray) -> str:
    """The label of coordinate ``axis`` (x, y or z) shown relative to ``origin``: ``x (m)`` or
    ``x - 458000 (m)``."""
    o = float(origin["xyz".index(axis)])
    return f"{axis} (m)" if o == 0 else f"{axis} \u2212 {o:.15g} (m)"


def origin_note(origin: np.ndarray) -> str:
    """One line saying which coordinates are shown."""
    if not np.any(origin):
        return "absolute coordinates (m)"
    return "coordinates relative to the origin (" + ", ".join(f"{float(o):.15g}" for o in origin) + ") m"


def best_plane(points: np.ndarray) -> str:
    """The projection (xy, xz or yz) in which ``points`` (N, 3) span the largest area; xy unless
    another is 1.5 times larger (a car's camera frame, as KITTI's, moves in xz)."""
    if len(points) == 0:
        return "xy"
    ext = points.max(axis=0) - points.min(axis=0)
    best, area = "xy", ext[0] * ext[1]
    for name, a, b in (("xz", 0, 2), ("yz", 1, 2)):
        if ext[a] * ext[b] > 1.5 * area:
            best, area = name, ext[a] * ext[b]
    return best


def colour_range(views: list[View], plot_range: tuple[float, float] | None = None) -> tuple[float, float] | None:
    """The one colour scale (vmin, vmax) of every estimate coloured by its error in a figure:
    ``plot_range`` when given (``--plot-range MIN MAX``), else the smallest and largest finite
    value over all of them (:attr:`View.coloured`); None when none is coloured."""
    if plot_range is not None:
        return float(plot_range[0]), float(plot_range[1])
    lo, hi = math.inf, -math.inf
    for view in views:
        v = view.coloured
        if v is None:
            continue
        v = v[np.isfinite(v)]
        if v.size:
            lo, hi = min(lo, float(v.min())), max(hi, float(v.max()))
    return (lo, hi) if lo <= hi else None


def error_components(view: View) -> dict[str, np.ndarray]:
    """The signed components of a view's errors, in the order of its ``errors``: ape's
    ``ApeResult.breakdown()``; rpe's :func:`rpe_breakdown` (pairs in the order of their first
    pose, as the view holds them); {} for other kinds."""
    result = view.result
    if result.metric == "ape":
        parts: dict[str, np.ndarray] = result.breakdown()
        return parts
    if result.metric == "rpe":
        order = np.argsort(result.first, kind="stable")
        return {name: values[order] for name, values in rpe_breakdown(result).items()}
    return {}


def rpe_breakdown(result: RpeResult) -> dict[str, np.ndarray]:
    """The signed components of each relative error of ``result`` (pairs i = ``first``,
    j = ``second`` of the matched ``ref`` / ``est_aligned``), in the result's order: ``x``,
    ``y``, ``z`` (m), t(inv(E_i) E_j) - t(inv(G_i) G_j), the translation error in the frame of
    the pair's first pose (its norm is the trans error); ``roll``, ``pitch``, ``yaw`` (deg), the
    static x-y-z Euler angles (:func:`~slameval.core.rotations.euler_sxyz`) of the rotation
    error R(inv(G_i) G_j)^T R(inv(E_i) E_j), each in (-180, 180]."""
    i, j = result.first, result.second
    ref_r, ref_t = relative_motion_matrix(result.ref, i, j)
    est_r, est_t = relative_motion_matrix(result.est_aligned, i, j)
    d = est_t - ref_t
    rpy = np.degrees(euler_sxyz(np.swapaxes(ref_r, 1, 2) @ est_r))
    return {"x": d[:, 0], "y": d[:, 1], "z": d[:, 2], "roll": rpy[:, 0], "pitch": rpy[:, 1], "yaw": rpy[:, 2]}


def segment_lengths(views: list[View]) -> list[float]:
    """The segment lengths (m) of KITTI views, sorted."""
    return sorted({float(x) for v in views for x in np.unique(v.result.segments.length)})


def segment_errors(view: View, length: float, key: str = "t_err", scale: float = 100.0) -> np.ndarray:
    """The errors of a KITTI view's segments of ``length`` (all sequences): ``key`` t_err (m/m)
    or r_err (rad/m) times ``scale`` (default: t_err in %)."""
    seg = view.result.segments
    return scale * np.asarray(getattr(seg, key), dtype=np.float64)[np.asarray(seg.length, dtype=np.float64) == length]


def sub_lengths(views: list[View]) -> list[float]:
    """The sub-trajectory lengths (m) of rel views, sorted."""
    return sorted({float(x.length) for v in views for x in v.result.lengths})


def sub_errors(view: View, length: float, name: str) -> np.ndarray | None:
    """A rel view's errors ``name`` (one of :data:`REL_ERRORS`) of its sub-trajectories of
    ``length``; None where it has none of that length."""
    found = [x for x in view.result.lengths if float(x.length) == length and name in x.errors]
    return np.asarray(found[0].errors[name], dtype=np.float64) if found else None


def common_t0(views: list[View]) -> int | None:
    """Where the time axes count from: the reference's first stamp as read (the results'
    ``time_origin_ns``), else the earliest first matched stamp (None without stamps)."""
    origins = [o for v in views if (o := getattr(v.result, "time_origin_ns", None)) is not None]
    if origins:
        return int(min(origins))
    stamps = [v.stamps_ns[0] for v in views if v.stamps_ns is not None and v.n]
    return int(min(stamps)) if stamps else None


def box_summary(values: np.ndarray) -> dict | None:
    """Box-plot numbers of ``values``: quartiles (linear interpolation), whiskers at the last
    values within 1.5 IQR of the box, mean, min, max, n and the outliers beyond the whiskers
    (at most :data:`MAX_FLIERS` shown, always both extremes)."""
    v = np.sort(np.asarray(values, dtype=np.float64))
    v = v[np.isfinite(v)]
    if v.size == 0:
        return None
    q1, med, q3 = (float(x) for x in np.percentile(v, [25, 50, 75]))
    iqr = q3 - q1
    inside = v[(v >= q1 - 1.5 * iqr) & (v <= q3 + 1.5 * iqr)]
    lo, hi = (float(inside[0]), float(inside[-1])) if inside.size else (q1, q3)
    fliers = v[(v < lo) | (v > hi)]
    if len(fliers) > MAX_FLIERS:
        fliers = fliers[np.unique(np.linspace(0, len(fliers) - 1, MAX_FLIERS).round().astype(np.int64))]
    return {"q1": q1, "median": med, "q3": q3, "lo": lo, "hi": hi, "mean": float(v.mean()), "min": float(v[0]),
            "max": float(v[-1]), "n": int(v.size), "fliers": fliers.tolist()}


def histogram_edges(values: np.ndarray, max_bins: int = 80) -> np.ndarray:
    """Bin edges for a histogram of ``values``: numpy's 'auto' rule, at most ``max_bins``."""
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return np.array([0.0, 1.0])
    lo, hi = float(v.min()), float(v.max())
    if hi - lo <= 1e-9 * max(abs(lo), abs(hi)):  # equal up to rounding: one bin around the value
        hi = lo
    if hi <= lo:
        return np.array([lo - 0.5, lo + 0.5]) if lo == 0 else np.array([lo * 0.99, lo * 1.01]) if lo > 0 \
            else np.array([lo * 1.01, lo * 0.99])
    edges = np.histogram_bin_edges(v, bins="auto")
    if len(edges) - 1 > max_bins:
        edges = np.linspace(lo, hi, max_bins + 1)
    return edges
