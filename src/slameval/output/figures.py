"""Figures of metric results: ``--plot FILE.png|pdf|svg``.

One figure holds the whole result of a command, for one or several estimates:

- the trajectory: the (aligned) estimate over the reference in a 2D projection or in 3D,
  thinned error vectors joining matched poses, start and end marked, equal axis scale; one
  estimate is coloured by its error (one ``LineCollection`` and a colorbar), several get one
  colour each and a legend;
- ape / rpe: the error over time, travelled distance or pose index with rmse, median and
  mean lines, and its distribution (histogram with box plots); rpe adds box plots against the
  delta;
- kitti: error per segment length and per speed (the devkit's curves) and box plots of the
  segment errors per length; rel: box plots of each error against the sub-trajectory length.

matplotlib is imported only by the functions that draw (never at import of this module), and
figures are drawn without pyplot on a non-interactive canvas (Agg for PNG), so no display is
needed and no window opens. Long inputs are decimated for display only (min / max / first /
last of every bucket, so spikes and extremes survive); statistics, histograms and box plots are
computed on every value.

The view model (:func:`views_of`, :func:`decimate_indices`, :func:`x_values`) is shared with
:mod:`slameval.report`.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np

from slameval.core.errors import SlamevalError

FIGURE_FORMATS = ("png", "pdf", "svg")
PLOT_MODES = ("xy", "xz", "yz", "xyz", "auto")  # auto: the plane the motion spans most (KITTI: xz)
X_AXES = ("time", "distance", "index")
MAX_DISPLAY_POINTS = 20_000  # beyond this a line is drawn from a decimated copy
MAX_ERROR_VECTORS = 60
MAX_FLIERS = 200
FIGSIZE = (14.0, 8.0)
DPI = 100
CMAP = "viridis"
AXES = {"x": 0, "y": 1, "z": 2}


# --------------------------------------------------------------------------- view model


@dataclass
class View:
    """What is drawn of one estimate, whatever the metric.

    ``ref`` / ``est`` (N, 3) matched positions (the estimate aligned), ``values`` (N,) the
    per-pose value the estimate is coloured by (None: no colouring), ``at`` (M,) the pose index
    each error belongs to and ``errors`` (M,) the errors themselves (M may be 0)."""

    label: str
    info: dict
    result: object
    ref: np.ndarray
    est: np.ndarray
    stamps_ns: np.ndarray | None
    values: np.ndarray | None
    at: np.ndarray
    errors: np.ndarray
    _distances: np.ndarray | None = field(default=None, repr=False)

    @property
    def n(self) -> int:
        return len(self.ref)

    @property
    def distances(self) -> np.ndarray:
        """Travelled distance along the matched reference at each pose (m)."""
        if self._distances is None:
            d = np.zeros(self.n)
            if self.n > 1:
                np.cumsum(np.linalg.norm(np.diff(self.ref, axis=0), axis=1), out=d[1:])
            self._distances = d
        return self._distances


@dataclass
class Figures:
    """Titles shared by every estimate of one command's results."""

    metric: str
    title: str  # e.g. "APE translation (m)"
    unit: str
    alignment: str  # e.g. "SE(3) Umeyama alignment"
    colour_label: str  # what the estimate's colour shows
    views: list[View]


def labels_for(paths: list[str]) -> list[str]:
    """Short legend names: the file names, or the whole paths where file names repeat."""
    names = [os.path.basename(p) or p for p in paths]
    if len(set(names)) == len(names):
        return names
    return [p if names.count(n) > 1 else n for p, n in zip(paths, names)]


def _metric(result) -> str:
    metric = getattr(result, "metric", None)
    if metric not in ("ape", "rpe", "kitti", "rel"):
        raise SlamevalError(f"cannot draw a result of kind {type(result).__name__} (metric {metric!r})")
    return metric


def views_of(results: list) -> Figures:
    """The view model of ``results`` [(result, est_info), ...] (all of one metric)."""
    if not results:
        raise SlamevalError("nothing to draw: no result")
    metrics = {_metric(r) for r, _ in results}
    if len(metrics) != 1:
        raise SlamevalError(f"cannot draw results of different metrics together: {sorted(metrics)}")
    metric = metrics.pop()
    labels = labels_for([str(info.get("path", f"estimate {i + 1}")) for i, (_, info) in enumerate(results)])
    builder = {"ape": _ape_view, "rpe": _rpe_view, "kitti": _kitti_view, "rel": _rel_view}[metric]
    views = [builder(res, info, label) for (res, info), label in zip(results, labels)]
    first = results[0][0]
    from slameval.metrics.motion import RELATION_TITLES

    if metric in ("ape", "rpe"):
        title = f"{metric.upper()} {RELATION_TITLES[first.relation]} ({first.unit})"
        if metric == "rpe":
            title += f", delta {first.delta:g} {first.delta_unit}"
        return Figures(metric, title, first.unit, first.alignment.title, title, views)
    if metric == "kitti":
        proto = "" if first.is_kitti_protocol else " (custom segments)"
        return Figures(metric, "KITTI odometry segment errors" + proto, "%", "no alignment (as the devkit)",
                       "translation error of the segments starting here (%)", views)
    return Figures(metric, "relative error over sub-trajectories (rpg)", "", first.alignment.title,
                   "position difference after alignment (m)", views)


def _ape_view(res, info: dict, label: str) -> View:
    n = len(res.errors)
    return View(label, info, res, res.ref.positions, res.est_aligned.positions, res.ref.stamps_ns,
                res.errors, np.arange(n, dtype=np.int64), res.errors)


def _rpe_view(res, info: dict, label: str) -> View:
    order = np.argsort(res.first, kind="stable")
    first, errors = res.first[order], res.errors[order]
    # each pose takes the error of the last pair starting at or before it
    k = np.searchsorted(first, np.arange(len(res.ref)), side="right") - 1
    values = errors[np.maximum(k, 0)]
    return View(label, info, res, res.ref.positions, res.est_aligned.positions, res.ref.stamps_ns,
                values, first.astype(np.int64), errors)


def _kitti_view(res, info: dict, label: str) -> View:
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


def _rel_view(res, info: dict, label: str) -> View:
    ref, est = res.ref, res.est_aligned
    diff = np.linalg.norm(est.positions - ref.positions, axis=1)
    return View(label, info, res, ref.positions, est.positions, ref.stamps_ns, diff,
                np.zeros(0, dtype=np.int64), np.zeros(0))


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


def common_t0(views: list[View]) -> int | None:
    stamps = [v.stamps_ns[0] for v in views if v.stamps_ns is not None and v.n]
    return int(min(stamps)) if stamps else None


# --------------------------------------------------------------------------- drawing


def _require_matplotlib():
    try:
        import matplotlib  # noqa: F401
    except ImportError as e:  # pragma: no cover - depends on the installation
        raise SlamevalError("--plot needs matplotlib: pip install 'slameval[plot]'") from e
    from matplotlib.figure import Figure

    return Figure


def figure_format(path: str) -> str:
    ext = os.path.splitext(path)[1].lower().lstrip(".")
    if ext not in FIGURE_FORMATS:
        raise SlamevalError(f"--plot: cannot write a figure as {ext or 'a file without extension'!r}; "
                            "name it .png, .pdf or .svg", path)
    return ext


def plot_results(results: list, path: str, *, mode: str = "xy", x_axis: str = "time", dpi: int = DPI,
                 quiet: bool = False):
    """Draw ``results`` [(result, est_info), ...] into ``path`` (.png, .pdf, .svg); returns the
    matplotlib Figure (for tests). The file is written atomically."""
    import io

    from slameval.formats.write import atomic_write
    from slameval.output.progress import Progress

    fmt = figure_format(path)
    directory = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(directory):
        raise SlamevalError("--plot: cannot write: the folder does not exist", path)
    with Progress(2, f"drawing {os.path.basename(path)}", not quiet) as bar:
        fig = make_figure(results, mode=mode, x_axis=x_axis)
        bar.update(1)
        buf = io.BytesIO()
        fig.savefig(buf, format=fmt, dpi=dpi, metadata=_metadata(fmt))
        atomic_write(path, buf.getvalue())
        bar.update(1)
    return fig


def _metadata(fmt: str) -> dict:
    from slameval import __version__

    creator = f"slameval {__version__}"
    if fmt == "png":
        return {"Software": creator}
    return {"Creator": creator}


def make_figure(results: list, *, mode: str = "xy", x_axis: str = "time"):
    """The matplotlib Figure of ``results`` (not saved)."""
    if mode not in PLOT_MODES:
        raise SlamevalError(f"unknown --plot-mode {mode!r}; choose one of {', '.join(PLOT_MODES)}")
    if x_axis not in X_AXES:
        raise SlamevalError(f"unknown --plot-x {x_axis!r}; choose one of {', '.join(X_AXES)}")
    Figure = _require_matplotlib()
    figs = views_of(results)
    if mode == "auto":
        mode = best_plane(max(figs.views, key=lambda v: v.n).ref)
    fig = Figure(figsize=FIGSIZE, layout="constrained")
    several = len(figs.views) > 1
    fig.suptitle(f"{figs.title}, {figs.alignment}: " + (f"{len(figs.views)} estimates" if several
                                                        else figs.views[0].label))
    grid = fig.add_gridspec(2, 3, width_ratios=(1.35, 1, 1))
    _trajectory_panel(fig, grid[:, 0], figs, mode)
    if figs.metric in ("ape", "rpe"):
        _error_panel(fig.add_subplot(grid[0, 1:]), figs, x_axis)
        if figs.metric == "ape":
            sub = grid[1, 1:].subgridspec(2, 1, height_ratios=(1, 3))
            box_ax = fig.add_subplot(sub[0])
            hist_ax = fig.add_subplot(sub[1], sharex=box_ax)
            _distribution_panel(hist_ax, box_ax, figs)
        else:
            sub = grid[1, 1].subgridspec(2, 1, height_ratios=(1, 3))
            box_ax = fig.add_subplot(sub[0])
            hist_ax = fig.add_subplot(sub[1], sharex=box_ax)
            _distribution_panel(hist_ax, box_ax, figs)
            _rpe_delta_panel(fig.add_subplot(grid[1, 2]), figs)
    elif figs.metric == "kitti":
        _kitti_panels(fig, grid, figs)
    else:
        _rel_panels(fig, grid, figs)
    return fig


def _colour(i: int, n: int) -> str:
    return f"C{i % 10}"


def _project(p: np.ndarray, mode: str) -> list[np.ndarray]:
    return [p[:, AXES[c]] for c in mode]


def _trajectory_panel(fig, spec, figs: Figures, mode: str) -> None:
    from matplotlib.collections import LineCollection

    views = figs.views
    three_d = mode == "xyz"
    ax = fig.add_subplot(spec, projection="3d" if three_d else None)
    ax.set_label("trajectory")
    several = len(views) > 1
    ref_view = max(views, key=lambda v: v.n)
    r_idx = decimate_indices(ref_view.n)
    ax.plot(*_project(ref_view.ref[r_idx], mode), color="0.45", linestyle="--", linewidth=1.0,
            label="reference", gid="ref", zorder=1)
    starts, ends = [ref_view.ref[0]], [ref_view.ref[-1]]
    mappable = None
    for i, view in enumerate(views):
        if view.n == 0:
            continue
        starts.append(view.est[0])
        ends.append(view.est[-1])
        colour_by_error = not several and view.values is not None and view.n > 1
        idx = decimate_indices(view.values if view.values is not None else view.n)
        pts = np.stack(_project(view.est[idx], mode), axis=1)
        if colour_by_error:
            segs = np.stack([pts[:-1], pts[1:]], axis=1)
            vals = view.values[idx]
            seg_vals = np.maximum(vals[:-1], vals[1:])
            if three_d:
                from mpl_toolkits.mplot3d.art3d import Line3DCollection

                lc = Line3DCollection(segs, cmap=CMAP, linewidths=1.6, zorder=2)
            else:
                lc = LineCollection(segs, cmap=CMAP, linewidths=1.6, zorder=2)
            lc.set_array(seg_vals)
            lc.set_clim(float(np.min(view.values)), float(np.max(view.values)))
            lc.set_gid(f"est:{i}")
            lc.set_label(view.label)
            (ax.add_collection3d(lc) if three_d else ax.add_collection(lc))
            mappable = lc
        else:
            ax.plot(*pts.T, color=_colour(i, len(views)), linewidth=1.3, label=view.label, gid=f"est:{i}", zorder=2)
        _error_vectors(ax, view, mode, three_d)
    st, en = np.array(starts), np.array(ends)
    ax.plot(*_project(st, mode), linestyle="none", marker="o", markersize=7, markerfacecolor="tab:green",
            markeredgecolor="k", label="start", gid="start", zorder=4)
    ax.plot(*_project(en, mode), linestyle="none", marker="s", markersize=7, markerfacecolor="tab:red",
            markeredgecolor="k", label="end", gid="end", zorder=4)
    allp = np.concatenate([ref_view.ref] + [v.est for v in views if v.n])
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    if three_d:
        half = max(float((hi - lo).max()) / 2, 1e-9)
        mid = (lo + hi) / 2
        ax.set_xlim(mid[0] - half, mid[0] + half)
        ax.set_ylim(mid[1] - half, mid[1] + half)
        ax.set_zlim(mid[2] - half, mid[2] + half)
        ax.set_box_aspect((1, 1, 1))
        ax.set_zlabel("z (m)")
    else:
        ax.margins(0.03)
        ax.autoscale_view()
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, linewidth=0.4, alpha=0.5)
    ax.set_xlabel(f"{mode[0]} (m)")
    ax.set_ylabel(f"{mode[1]} (m)")
    what = "estimate" if not several else "estimates"
    note = ""
    if figs.metric == "kitti" and len(getattr(views[0].result, "refs", [])) > 1:
        note = f" (sequence 1 of {len(views[0].result.refs)})"
    ax.set_title(f"trajectory ({mode}): {what} over the reference{note}", fontsize=10)
    if mappable is not None:
        fig.colorbar(mappable, ax=ax, label=figs.colour_label, shrink=0.85)
    ax.legend(loc="best", fontsize=8)


def _error_vectors(ax, view: View, mode: str, three_d: bool) -> None:
    from matplotlib.collections import LineCollection

    n = view.n
    if n < 2:
        return
    k = decimate_indices(n, MAX_ERROR_VECTORS)
    a = np.stack(_project(view.ref[k], mode), axis=1)
    b = np.stack(_project(view.est[k], mode), axis=1)
    segs = np.stack([a, b], axis=1)
    if three_d:
        from mpl_toolkits.mplot3d.art3d import Line3DCollection

        lc = Line3DCollection(segs, colors="tab:red", linewidths=0.7, alpha=0.6, zorder=3)
        ax.add_collection3d(lc)
    else:
        lc = LineCollection(segs, colors="tab:red", linewidths=0.7, alpha=0.6, zorder=3)
        ax.add_collection(lc)
    lc.set_gid("error-vectors")


def _error_panel(ax, figs: Figures, x_axis: str) -> None:
    views = figs.views
    several = len(views) > 1
    t0 = common_t0(views)
    xlabel = ""
    styles = (("rmse", "-"), ("median", "--"), ("mean", ":"))
    for i, view in enumerate(views):
        if not len(view.errors):
            continue
        colour = _colour(i, len(views))
        idx = decimate_indices(view.errors)
        x, xlabel = x_values(view, view.at[idx], x_axis, t0)
        order = np.argsort(x, kind="stable")
        ax.plot(x[order], view.errors[idx][order], color=colour, linewidth=0.9,
                label=view.label if several else figs.title.split(",")[0], gid=f"error:{i}")
        st = view.result.stats
        for name, ls in styles:
            value = getattr(st, name)
            ax.axhline(value, color="k" if not several else colour, linestyle=ls, linewidth=1.0, alpha=0.8,
                       label=f"{name} {value:.4g}" if not several else None, gid=f"{name}:{i}")
    if several:
        from matplotlib.lines import Line2D

        handles, labels = ax.get_legend_handles_labels()
        for name, ls in styles:
            handles.append(Line2D([], [], color="k", linestyle=ls))
            labels.append(name)
        ax.legend(handles, labels, fontsize=8, loc="upper left", ncols=2)
    else:
        ax.legend(fontsize=8, loc="upper left")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(f"error ({figs.unit})")
    ax.set_title(f"{figs.title} over {xlabel.split(' (')[0]}", fontsize=10)
    ax.set_label("errors")
    ax.grid(True, linewidth=0.4, alpha=0.5)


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


def _box_stats(values: np.ndarray, label: str) -> dict:
    """:func:`box_summary` in the form matplotlib's ``bxp`` draws (figure and report agree)."""
    b = box_summary(values)
    return {"label": label, "med": b["median"], "q1": b["q1"], "q3": b["q3"], "whislo": b["lo"],
            "whishi": b["hi"], "mean": b["mean"], "fliers": np.asarray(b["fliers"])}


def _distribution_panel(hist_ax, box_ax, figs: Figures) -> None:
    views = [v for v in figs.views if len(v.errors)]
    several = len(figs.views) > 1
    allv = np.concatenate([v.errors for v in views])
    edges = histogram_edges(allv)
    for i, view in enumerate(figs.views):
        if not len(view.errors):
            continue
        counts, _ = np.histogram(view.errors, bins=edges)
        colour = _colour(i, len(figs.views))
        hist_ax.stairs(counts, edges, fill=not several, alpha=0.75 if not several else 1.0,
                       color=colour, label=view.label, gid=f"hist:{i}")
    if not several:
        st = views[0].result.stats
        for name, ls in (("rmse", "-"), ("median", "--"), ("mean", ":")):
            hist_ax.axvline(getattr(st, name), color="k", linestyle=ls, linewidth=1.0, label=name)
    hist_ax.legend(fontsize=8)
    hist_ax.set_xlabel(f"error ({figs.unit})")
    hist_ax.set_ylabel("count")
    hist_ax.set_label("histogram")
    stats = [_box_stats(v.errors, v.label) for v in views]
    bp = box_ax.bxp(stats, widths=0.6, patch_artist=True, flierprops={"markersize": 2, "alpha": 0.5},
                    **_horizontal())
    for i, patch in enumerate(bp["boxes"]):
        patch.set_facecolor(_colour(figs.views.index(views[i]), len(figs.views)))
        patch.set_alpha(0.6)
    box_ax.set_label("box")
    box_ax.set_yticks([])
    box_ax.tick_params(labelbottom=False)
    box_ax.set_title(f"distribution of {figs.title.split(',')[0]}", fontsize=10)


def _horizontal() -> dict:
    import matplotlib

    major, minor = (int(x) for x in matplotlib.__version__.split(".")[:2])
    return {"orientation": "horizontal"} if (major, minor) >= (3, 10) else {"vert": False}


def histogram_edges(values: np.ndarray, max_bins: int = 80) -> np.ndarray:
    """Bin edges for a histogram of ``values``: numpy's 'auto' rule, at most ``max_bins``."""
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return np.array([0.0, 1.0])
    lo, hi = float(v.min()), float(v.max())
    if hi <= lo:
        return np.array([lo - 0.5, lo + 0.5]) if lo == 0 else np.array([lo * 0.99, lo * 1.01]) if lo > 0 \
            else np.array([lo * 1.01, lo * 0.99])
    edges = np.histogram_bin_edges(v, bins="auto")
    if len(edges) - 1 > max_bins:
        edges = np.linspace(lo, hi, max_bins + 1)
    return edges


def _grouped_boxes(ax, groups: list[tuple[str, list[tuple[int, np.ndarray]]]], n_views: int,
                   ylabel: str, title: str, xlabel: str) -> None:
    """Box plots: for each category (label, [(view index, values), ...]) one box per view."""
    width = 0.8 / max(n_views, 1)
    for c, (_, members) in enumerate(groups):
        for vi, values in members:
            if len(values) == 0:
                continue
            pos = c + (vi - (n_views - 1) / 2) * width
            bp = ax.bxp([_box_stats(values, "")], positions=[pos], widths=width * 0.85, patch_artist=True,
                        flierprops={"markersize": 2, "alpha": 0.5}, manage_ticks=False)
            bp["boxes"][0].set_facecolor(_colour(vi, n_views))
            bp["boxes"][0].set_alpha(0.6)
    ax.set_xticks(range(len(groups)), [g[0] for g in groups])
    ax.set_xlim(-0.6, len(groups) - 0.4)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(True, axis="y", linewidth=0.4, alpha=0.5)


def _legend_patches(ax, figs: Figures) -> None:
    if len(figs.views) < 2:
        return
    from matplotlib.patches import Patch

    ax.legend([Patch(facecolor=_colour(i, len(figs.views)), alpha=0.6) for i in range(len(figs.views))],
              [v.label for v in figs.views], fontsize=8)


def _rpe_delta_panel(ax, figs: Figures) -> None:
    by_delta: dict[str, list] = {}
    for i, v in enumerate(figs.views):
        r = v.result
        by_delta.setdefault(f"{r.delta:g} {r.delta_unit}", []).append((i, v.errors))
    _grouped_boxes(ax, list(by_delta.items()), len(figs.views), f"error ({figs.unit})",
                   f"{figs.title.split(',')[0]} against delta", "delta")
    ax.set_label("by-delta")
    _legend_patches(ax, figs)


def _group_xy(groups, attr: str) -> tuple[np.ndarray, np.ndarray]:
    """(keys, values) of KITTI per-length / per-speed groups; None (fewer than 3 segments) is NaN."""
    x = np.array([float(g.key) for g in groups])
    y = np.array([np.nan if getattr(g, attr) is None else float(getattr(g, attr)) for g in groups])
    return x, y


def _kitti_panels(fig, grid, figs: Figures) -> None:
    n = len(figs.views)
    ax_lt = fig.add_subplot(grid[0, 1])
    ax_lr = fig.add_subplot(grid[0, 2])
    ax_st = fig.add_subplot(grid[1, 1])
    ax_bx = fig.add_subplot(grid[1, 2])
    for i, v in enumerate(figs.views):
        r, c = v.result, _colour(i, n)
        ax_lt.plot(*_group_xy(r.lengths, "t_err_pct"), "o-", color=c, label=v.label, gid=f"length-t:{i}")
        ax_lr.plot(*_group_xy(r.lengths, "r_err_deg_per_100m"), "o-", color=c, label=v.label, gid=f"length-r:{i}")
        ax_st.plot(*_group_xy(r.speeds, "t_err_pct"), "o-", color=c, label=v.label, gid=f"speed-t:{i}")
        ax_lt.axhline(r.t_err_pct, color=c, linestyle="--", linewidth=1, label=f"all segments {r.t_err_pct:.4g} %")
        ax_lr.axhline(r.r_err_deg_per_100m, color=c, linestyle="--", linewidth=1,
                      label=f"all segments {r.r_err_deg_per_100m:.4g}")
    ax_lt.set(xlabel="segment length (m)", ylabel="translation error (%)", label="length-t")
    ax_lt.set_title("translation error per segment length", fontsize=10)
    ax_lr.set(xlabel="segment length (m)", ylabel="rotation error (deg / 100 m)", label="length-r")
    ax_lr.set_title("rotation error per segment length", fontsize=10)
    ax_st.set(xlabel="speed (m/s)", ylabel="translation error (%)", label="speed-t")
    ax_st.set_title("translation error per speed (groups of at least 3 segments)", fontsize=10)
    for ax in (ax_lt, ax_lr, ax_st):
        ax.grid(True, linewidth=0.4, alpha=0.5)
        ax.legend(fontsize=8)
    lengths = sorted({float(x) for v in figs.views for x in np.unique(v.result.segments.length)})
    groups = []
    for length in lengths:
        members = []
        for i, v in enumerate(figs.views):
            seg = v.result.segments
            members.append((i, 100.0 * np.asarray(seg.t_err, dtype=np.float64)[np.asarray(seg.length) == length]))
        groups.append((f"{length:g}", members))
    _grouped_boxes(ax_bx, groups, n, "translation error (%)", "segment translation errors per length",
                   "segment length (m)")
    ax_bx.set_label("by-length")


REL_ERRORS = (
    ("trans_pct", "translation error (%)"),
    ("rot_per_m", "rotation error (deg / m)"),
    ("yaw", "yaw error (deg)"),
    ("gravity", "gravity direction error (deg)"),
)


def _rel_panels(fig, grid, figs: Figures) -> None:
    n = len(figs.views)
    cells = (grid[0, 1], grid[0, 2], grid[1, 1], grid[1, 2])
    lengths = sorted({float(x.length) for v in figs.views for x in v.result.lengths})
    for (name, ylabel), cell in zip(REL_ERRORS, cells):
        ax = fig.add_subplot(cell)
        groups = []
        for length in lengths:
            members = []
            for i, v in enumerate(figs.views):
                for x in v.result.lengths:
                    if float(x.length) == length and name in x.errors:
                        members.append((i, np.asarray(x.errors[name], dtype=np.float64)))
            groups.append((f"{length:g}", members))
        _grouped_boxes(ax, groups, n, ylabel, ylabel.split(" (")[0] + " per sub-trajectory length",
                       "sub-trajectory length (m)")
        ax.set_label(f"by-length:{name}")
        if cell is cells[0]:
            _legend_patches(ax, figs)
