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

What is drawn (:func:`~slameval.output.view.views_of`) comes from :mod:`slameval.output.view`,
which the HTML report shares; the panels of each metric kind are declared once, in
:data:`PANELS`.
"""

from __future__ import annotations

import io
import math
import os
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from slameval.core.errors import SlamevalError
from slameval.output.markup import figure_text
from slameval.output.view import (
    MAX_DISPLAY_POINTS,
    REL_ERRORS,
    X_AXES,
    Figures,
    View,
    axis_label,
    best_plane,
    box_summary,
    breaks_of,
    colour_range,
    common_t0,
    decimate_indices,
    display_origin,
    error_components,
    histogram_edges,
    jumps_of,
    keep_run_ends,
    result_note,
    segment_errors,
    segment_lengths,
    sub_errors,
    sub_lengths,
    views_of,
    with_breaks,
    x_values,
)

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure
    from matplotlib.gridspec import GridSpec, SubplotSpec
    from matplotlib.typing import LineStyleType

    from slameval.metrics.kitti import GroupError

FIGURE_FORMATS = ("png", "pdf", "svg")
PLOT_MODES = ("xy", "xz", "yz", "xyz", "auto")  # auto: the plane the motion spans most (KITTI: xz)
MAX_ERROR_VECTORS = 60
FIGSIZE = (14.0, 8.0)
DPI = 100
CMAP = "viridis"
AXES = {"x": 0, "y": 1, "z": 2}
STAT_LINES: tuple[tuple[str, LineStyleType], ...] = (("rmse", "-"), ("median", "--"), ("mean", ":"))
ROWS = {"ape": 3, "rpe": 3}  # rows of the figure's grid where not 2


# --------------------------------------------------------------------------- drawing


def require_matplotlib() -> type[Figure]:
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
                 quiet: bool = False, plot_range: tuple[float, float] | None = None) -> Figure:
    """Draw ``results`` [(result, est_info), ...] into ``path`` (.png, .pdf, .svg); returns the
    matplotlib Figure (for tests). The file is written atomically. ``plot_range`` (vmin, vmax)
    fixes the error colour scale (default: the smallest and largest error drawn)."""
    return write_figure(path, lambda: make_figure(results, mode=mode, x_axis=x_axis, plot_range=plot_range), dpi=dpi,
                        quiet=quiet)


def write_figure(path: str, draw: Callable[[], Figure], *, dpi: int = DPI, quiet: bool = False) -> Figure:
    """The figure ``draw()`` makes, written to ``path`` (.png, .pdf, .svg) atomically, with a
    progress bar; the path is checked before the work of drawing. Returns the Figure."""
    from slameval.formats.write import atomic_write, check_output
    from slameval.output.progress import Progress

    fmt = figure_format(path)
    check_output(path, "the figure")
    with Progress(2, f"drawing {os.path.basename(path)}", not quiet) as bar:
        fig = draw()
        bar.update(1)
        buf = io.BytesIO()
        fig.savefig(buf, format=fmt, dpi=dpi, metadata=figure_metadata(fmt))
        atomic_write(path, buf.getvalue())
        bar.update(1)
    return fig


def figure_metadata(fmt: str) -> dict:
    """The metadata a figure file of format ``fmt`` records: slameval and its version as the
    creator (PNG ``Software``, PDF and SVG ``Creator``)."""
    from slameval.version import __version__

    creator = f"slameval {__version__}"
    if fmt == "png":
        return {"Software": creator}
    return {"Creator": creator}


def make_figure(results: list, *, mode: str = "xy", x_axis: str = "time",
                plot_range: tuple[float, float] | None = None) -> Figure:
    """The matplotlib Figure of ``results`` (not saved); ``plot_range`` (vmin, vmax): the error
    colour scale of every estimate (default: over all the errors drawn)."""
    if mode not in PLOT_MODES:
        raise SlamevalError(f"unknown --plot-mode {mode!r}; choose one of {', '.join(PLOT_MODES)}")
    if x_axis not in X_AXES:
        raise SlamevalError(f"unknown --plot-x {x_axis!r}; choose one of {', '.join(X_AXES)}")
    if plot_range is not None:
        check_plot_range(plot_range)
    Figure = require_matplotlib()
    figs = views_of(results)
    for view in figs.views:  # as drawn: every title, legend and tick below shows it so
        view.label = figure_text(view.label)
    if mode == "auto":
        mode = best_plane(max(figs.views, key=lambda v: v.n).ref)
    rows = ROWS.get(figs.metric, 2)
    fig = Figure(figsize=figure_size(figs.metric), layout="constrained")
    several = len(figs.views) > 1
    note = result_note(figs.views[0].result) if not several else ""
    fig.suptitle(f"{figs.title}, {figs.alignment}: {figure_text(figs.subject)}" + (f" ({note})" if note else ""))
    grid = fig.add_gridspec(rows, 3, width_ratios=(1.35, 1, 1))
    _trajectory_panel(fig, grid[:2, 0], figs, mode, plot_range)
    PANELS[figs.metric](fig, grid, figs, x_axis)
    return fig


def check_plot_range(plot_range: tuple[float, float]) -> tuple[float, float]:
    """``--plot-range MIN MAX`` checked: two finite numbers, MIN below MAX."""
    lo, hi = (float(x) for x in plot_range)
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise SlamevalError(f"--plot-range {lo:g} {hi:g}: give two finite numbers")
    if not lo < hi:
        raise SlamevalError(f"--plot-range {lo:g} {hi:g}: MIN must be below MAX")
    return lo, hi


def figure_size(metric: str) -> tuple[float, float]:
    """The figure's size (inches) for a metric kind: :data:`FIGSIZE`, taller by a third row
    where the kind has one (ape, rpe: the error's breakdown)."""
    rows = ROWS.get(metric, 2)
    return (FIGSIZE[0], FIGSIZE[1] * rows / 2)


def _ape_panels(fig: Figure, grid: GridSpec, figs: Figures, x_axis: str) -> None:
    """The error over x above, its distribution below, the error's breakdown in the third row
    (position per axis under the trajectory, roll / pitch / yaw beside it)."""
    _error_panel(fig.add_subplot(grid[0, 1:]), figs, x_axis)
    _distribution_panel(fig, grid[1, 1:], figs)
    _breakdown_panels(fig, grid[2, 0], grid[2, 1:], figs, x_axis)


def _rpe_panels(fig: Figure, grid: GridSpec, figs: Figures, x_axis: str) -> None:
    """As ape, the distribution beside box plots against the delta (one group per delta, a box
    per estimate); the error's breakdown in the third row."""
    _error_panel(fig.add_subplot(grid[0, 1:]), figs, x_axis)
    _distribution_panel(fig, grid[1, 1], figs)
    _rpe_delta_panel(fig.add_subplot(grid[1, 2]), figs)
    _breakdown_panels(fig, grid[2, 0], grid[2, 1:], figs, x_axis)


def _colour(i: int, n: int) -> str:
    return f"C{i % 10}"


def _project(p: np.ndarray, mode: str) -> list[np.ndarray]:
    return [p[:, AXES[c]] for c in mode]


def _line(view: View, points: np.ndarray, values: np.ndarray | None, max_points: int) -> tuple[np.ndarray, np.ndarray]:
    """Display indices of a line through ``points`` of ``view`` (decimated by ``values`` or
    evenly, every gap's two ends kept) and the positions in them where the line breaks."""
    idx = keep_run_ends(decimate_indices(values if values is not None else len(points), max_points), view.runs)
    return idx, breaks_of(idx, view.runs)


MAX_SMALL_MULTIPLES = 9  # several estimates: up to this many, one trajectory panel each, coloured by the error


def _trajectory_panel(fig: Figure, spec: SubplotSpec, figs: Figures, mode: str,
                      plot_range: tuple[float, float] | None = None) -> None:
    """The trajectory: one estimate coloured by its error; 2 to :data:`MAX_SMALL_MULTIPLES`
    estimates (each coloured by its error) one panel each, all on one colour scale
    (:func:`~slameval.output.view.colour_range`) with one colorbar and the same axes; more, one
    panel with a colour per estimate."""
    from matplotlib.colors import Normalize

    views = figs.views
    clim = colour_range(views, plot_range)
    norm = None if clim is None else Normalize(*clim)
    # a fixed --plot-range that the errors leave: the colorbar's ends say it (an arrow each way)
    data = colour_range(views)
    extend = "neither" if clim is None or data is None else {
        (False, False): "neither", (True, False): "min", (False, True): "max", (True, True): "both"}[
        (data[0] < clim[0], data[1] > clim[1])]
    several = len(views) > 1
    if not several or norm is None or len(views) > MAX_SMALL_MULTIPLES:
        ax = _trajectory_axes(fig, spec, mode, "trajectory")
        mappable = _draw_trajectory(ax, figs, list(enumerate(views)), mode, None if several else norm)
        if mappable is not None:
            fig.colorbar(mappable, ax=ax, label=figs.colour_label, shrink=0.85, extend=extend)
        return
    rows = math.ceil(math.sqrt(len(views)))
    cols = math.ceil(len(views) / rows)
    sub = spec.subgridspec(rows, cols)
    axes: list[Any] = []
    mappable = None
    for i, view in enumerate(views):
        ax = _trajectory_axes(fig, sub[i // cols, i % cols], mode, f"trajectory:{i}", axes[0] if axes else None)
        axes.append(ax)
        mappable = _draw_trajectory(ax, figs, [(i, view)], mode, norm, title=view.label, legend=i == 0) or mappable
    if mappable is not None:
        fig.colorbar(mappable, ax=axes, label=figs.colour_label, shrink=0.85, extend=extend)


def _trajectory_axes(fig: Figure, spec: SubplotSpec, mode: str, label: str, share: Any = None) -> Any:
    """A trajectory axes (2D, or 3D for xyz) labelled ``label``; sharing ``share``'s x and y
    (2D) so that small multiples show the same ground."""
    if mode == "xyz":
        ax: Any = fig.add_subplot(spec, projection="3d")  # mpl_toolkits' Axes3D
    else:
        ax = fig.add_subplot(spec, sharex=share, sharey=share)
    ax.set_label(label)
    return ax


def _draw_trajectory(ax: Any, figs: Figures, members: list[tuple[int, View]], mode: str, norm: Any,
                     title: str | None = None, legend: bool = True) -> Any:
    """The reference and the estimates ``members`` [(view index, view)] into ``ax``: coloured
    by their error on ``norm`` (a shared ``Normalize``), or one colour each when ``norm`` is
    None; returns the colour-mapped artist (for the colorbar), None without one."""
    from matplotlib.collections import LineCollection

    three_d = mode == "xyz"
    views = [v for _, v in members]
    coloured = norm is not None
    ref_view = max(views, key=lambda v: v.n)
    origin = display_origin(max(figs.views, key=lambda v: v.n).ref)  # one origin for every panel
    r_idx, r_breaks = _line(ref_view, ref_view.ref, None, MAX_DISPLAY_POINTS)
    ax.plot(*_project(with_breaks(ref_view.ref[r_idx] - origin, r_breaks), mode), color="0.45", linestyle="--",
            linewidth=1.0, label="reference", gid="ref", zorder=1)
    starts, ends = [ref_view.ref[0]], [ref_view.ref[-1]]
    mappable = None
    for i, view in members:
        if view.n == 0:
            continue
        if view.on_path:
            mappable = _errors_on_path(ax, view, i, norm, origin, mode) or mappable
            continue
        starts.append(view.est[0])
        ends.append(view.est[-1])
        values = view.coloured
        idx, breaks = _line(view, view.est, view.values, MAX_DISPLAY_POINTS)
        pts = np.stack(_project(view.est[idx] - origin, mode), axis=1)
        if coloured and values is not None:  # coloured by its error
            whole = np.ones(len(idx) - 1, dtype=bool)
            whole[breaks - 1] = False  # no segment across a gap
            segs = list(np.stack([pts[:-1], pts[1:]], axis=1)[whole])
            vals = values[idx]
            seg_vals = np.maximum(vals[:-1], vals[1:])[whole]
            if three_d:
                from mpl_toolkits.mplot3d.art3d import Line3DCollection

                lc = Line3DCollection(segs, cmap=CMAP, norm=norm, linewidths=1.6, zorder=2)
            else:
                lc = LineCollection(segs, cmap=CMAP, norm=norm, linewidths=1.6, zorder=2)
            lc.set_array(seg_vals)
            lc.set_gid(f"est:{i}")
            lc.set_label(view.label)
            (ax.add_collection3d(lc) if three_d else ax.add_collection(lc))
            mappable = lc
        else:
            ax.plot(*with_breaks(pts, breaks).T, color=_colour(i, len(figs.views)), linewidth=1.3, label=view.label,
                    gid=f"est:{i}", zorder=2)
        if view.vectors:
            _error_vectors(ax, view, mode, three_d, origin)
        _jump_marks(ax, view, i, origin, mode)
    st, en = np.array(starts) - origin, np.array(ends) - origin
    ax.plot(*_project(st, mode), linestyle="none", marker="o", markersize=7, markerfacecolor="tab:green",
            markeredgecolor="k", label="start", gid="start", zorder=4)
    ax.plot(*_project(en, mode), linestyle="none", marker="s", markersize=7, markerfacecolor="tab:red",
            markeredgecolor="k", label="end", gid="end", zorder=4)
    if three_d:
        equal_3d_axes(ax, np.concatenate([ref_view.ref] + [v.est for v in views if v.n and not v.on_path]) - origin,
                      origin)
    else:
        ax.margins(0.03)
        ax.autoscale_view()
        ax.set_aspect("equal", adjustable="box" if title is not None else "datalim")
        ax.grid(True, linewidth=0.4, alpha=0.5)
        ax.ticklabel_format(useOffset=False, style="plain")
    ax.set_xlabel(axis_label(mode[0], origin))
    ax.set_ylabel(axis_label(mode[1], origin))
    if title is not None:
        ax.set_title(f"{mode}: {title}", fontsize=9)
    else:
        if all(v.on_path for v in views):
            what = f"{figs.title.split(',')[0]} at each pair's start on the reference"
        else:
            what = ("estimate" if len(views) == 1 else "estimates") + " over the reference"
        ax.set_title(f"trajectory ({mode}): {what}{figs.trajectory_note}", fontsize=10)
    if legend:
        ax.legend(loc="best", fontsize=8 if title is None else 7)
    return mappable


JUMP_COLOURS = {"tracking_failure": "tab:red", "loop_closure": "tab:purple", "unknown": "tab:orange"}


def _jump_marks(ax: Any, view: View, i: int, origin: np.ndarray, mode: str) -> None:
    """The diagnosis's jumps (:func:`~slameval.output.view.jumps_of`) on the trajectory: a cross
    at the estimate's first pose after each, coloured by its kind, numbered J1, J2, ..."""
    for kind in JUMP_COLOURS:
        mine = [(k, j) for k, j in enumerate(jumps_of(view)) if j.kind == kind]
        if not mine:
            continue
        pts = view.est[[j.index for _, j in mine]] - origin
        ax.plot(*_project(pts, mode), linestyle="none", marker="X", markersize=9, markerfacecolor=JUMP_COLOURS[kind],
                markeredgecolor="k", zorder=5, label=f"jump: {kind.replace('_', ' ')}", gid=f"jumps:{i}:{kind}")
        if mode != "xyz":
            for (k, _), p in zip(mine, pts):
                a, b = (p["xyz".index(c)] for c in mode)
                ax.annotate(f"J{k + 1}", (a, b), xytext=(4, 4), textcoords="offset points", fontsize=8)


def _errors_on_path(ax: Any, view: View, i: int, norm: Any, origin: np.ndarray, mode: str) -> Any:
    """The view's errors as dots on the reference at their poses (rpe: each pair's start),
    coloured by the error on ``norm`` (returned, for the colorbar), else (``norm`` None) in
    the estimate's colour."""
    k = decimate_indices(view.errors, MAX_DISPLAY_POINTS)
    pts = _project(view.ref[view.at[k]] - origin, mode)
    kw: dict[str, Any] = {"s": 6, "zorder": 3, "label": view.label, "linewidths": 0}
    if norm is None:
        sc = ax.scatter(*pts, color=_colour(i, 2), **kw)
    else:
        sc = ax.scatter(*pts, c=view.errors[k], cmap=CMAP, norm=norm, **kw)
    sc.set_gid(f"est:{i}")
    return None if norm is None else sc


def _error_vectors(ax: Any, view: View, mode: str, three_d: bool, origin: np.ndarray) -> None:
    from matplotlib.collections import LineCollection

    n = view.n
    if n < 2:
        return
    k = decimate_indices(n, MAX_ERROR_VECTORS)
    a = np.stack(_project(view.ref[k] - origin, mode), axis=1)
    b = np.stack(_project(view.est[k] - origin, mode), axis=1)
    segs = list(np.stack([a, b], axis=1))
    if three_d:
        from mpl_toolkits.mplot3d.art3d import Line3DCollection

        lc = Line3DCollection(segs, colors="tab:red", linewidths=0.7, alpha=0.6, zorder=3)
        ax.add_collection3d(lc)
    else:
        lc = LineCollection(segs, colors="tab:red", linewidths=0.7, alpha=0.6, zorder=3)
        ax.add_collection(lc)
    lc.set_gid("error-vectors")


def equal_3d_axes(ax: Any, points: np.ndarray, origin: np.ndarray) -> None:
    """A 3-D trajectory axis with one scale on x, y and z: a cube around ``points`` (N, 3),
    already relative to ``origin`` (which the z label states), and no offset text."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    half, mid = max(float((hi - lo).max()) / 2, 1e-9), (lo + hi) / 2
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_zlim(mid[2] - half, mid[2] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.set_zlabel(axis_label("z", origin))
    ax.ticklabel_format(useOffset=False)


def _trend_line(ax: Axes, view: View, x_axis: str, x: np.ndarray, colour: Any, i: int, several: bool) -> None:
    """On the error-over-distance panel of a trans ape result with a diagnosis: the least-squares
    line through the errors drawn there (:class:`~slameval.metrics.diagnosis.ErrorTrend`), dashed;
    not drawn when the trend is weak (R^2 under 0.3)."""
    diagnosis = getattr(view.result, "diagnosis", None)
    if x_axis != "distance" or diagnosis is None or getattr(view.result, "relation", None) != "trans":
        return
    trend = diagnosis.drift.trend
    if trend.weak:
        return
    label = None if several else f"least-squares line {100 * trend.slope_m_per_m:+.2g} m per 100 m (R^2 {trend.r2:.2f})"
    ax.plot(x, trend.fitted(x), color=colour, linestyle=(0, (5, 2)), linewidth=1.2, alpha=0.9, label=label,
            gid=f"trend-line:{i}")


def _error_panel(ax: Axes, figs: Figures, x_axis: str) -> None:
    views = figs.views
    several = len(views) > 1
    t0 = common_t0(views)
    xlabel = ""
    for i, view in enumerate(views):
        if not len(view.errors):
            continue
        colour = _colour(i, len(views))
        x, y, xlabel = _series(view, view.errors, x_axis, t0)
        note = result_note(view.result)
        ax.plot(x, y, color=colour, linewidth=0.9,
                label=(view.label + (f" ({note})" if note else "")) if several else figs.title.split(",")[0],
                gid=f"error:{i}")
        _isolated(ax, x, y, colour, f"error-isolated:{i}")
        _trend_line(ax, view, x_axis, x, colour, i, several)
        for k, jump in enumerate(jumps_of(view)):
            jx = x_values(view, np.array([jump.index]), x_axis, t0)[0][0]
            ax.axvline(jx, color=JUMP_COLOURS.get(jump.kind, "tab:orange"), linewidth=1.0, alpha=0.8,
                       gid=f"jump:{i}:{k}")
            ax.annotate(f"J{k + 1}", (jx, 1.0), xycoords=("data", "axes fraction"), xytext=(2, -10),
                        textcoords="offset points", fontsize=8)
        st = view.result.stats
        for name, ls in STAT_LINES:
            value = getattr(st, name)
            ax.axhline(value, color="k" if not several else colour, linestyle=ls, linewidth=1.0, alpha=0.8,
                       label=f"{name} {value:.4g}" if not several else None, gid=f"{name}:{i}")
    if several:
        from matplotlib.lines import Line2D

        handles, labels = ax.get_legend_handles_labels()
        for name, ls in STAT_LINES:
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


def _series(view: View, values: np.ndarray, x_axis: str, t0: int | None) -> tuple[np.ndarray, np.ndarray, str]:
    """(x, y, x label) of ``values`` located at the view's poses ``at``, decimated, in x
    order, with a NaN before each gap in the stamps (the line breaks there)."""
    runs = view.runs[view.at]
    idx = keep_run_ends(decimate_indices(values, MAX_DISPLAY_POINTS), runs)
    x, xlabel = x_values(view, view.at[idx], x_axis, t0)
    order = np.argsort(x, kind="stable")
    idx, x = idx[order], x[order]
    breaks = breaks_of(idx, runs)
    return with_breaks(x, breaks), with_breaks(values[idx], breaks), xlabel


def _isolated(ax: Axes, x: np.ndarray, y: np.ndarray, colour: str, gid: str) -> None:
    """Dots for the points of a broken line (:func:`_series`) that stand alone between two
    gaps, which a line alone would not show."""
    ok = np.isfinite(y)
    alone = ok & ~np.concatenate([[False], ok[:-1]]) & ~np.concatenate([ok[1:], [False]])
    if alone.any():
        ax.plot(x[alone], y[alone], linestyle="none", marker="o", markersize=2.5, color=colour, gid=gid)


def _breakdown_panels(fig: Figure, position: SubplotSpec, rotation: SubplotSpec, figs: Figures,
                      x_axis: str) -> None:
    """The error's components over x (:func:`~slameval.output.view.error_components`): ape, x,
    y, z of the position error (m, reference frame); rpe, of the relative translation error (m,
    frame of the pair's first pose); and roll, pitch, yaw of the rotation error (deg)."""
    views = figs.views
    several = len(views) > 1
    t0 = common_t0(views)
    parts = [error_components(v) for v in views]
    styles: tuple[LineStyleType, ...] = ("-", "--", ":")
    moved = ("relative translation error per axis (pair's first pose frame)" if figs.metric == "rpe"
             else "position error per axis (reference frame)")
    for spec, names, unit, label, what in (
            (position, ("x", "y", "z"), "m", "breakdown-position", moved),
            (rotation, ("roll", "pitch", "yaw"), "deg", "breakdown-rotation", "rotation error: roll, pitch, yaw")):
        ax = fig.add_subplot(spec)
        ax.set_label(label)
        xlabel = ""
        for i, (view, part) in enumerate(zip(views, parts)):
            for c, name in enumerate(names):
                if name not in part:
                    continue
                x, y, xlabel = _series(view, part[name], x_axis, t0)
                colour = _colour(i, len(views)) if several else ("tab:red", "tab:green", "tab:blue")[c]
                ax.plot(x, y, color=colour, linestyle=styles[c] if several else "-", linewidth=0.8,
                        label=f"{view.label} {name}" if several else name, gid=f"{name}:{i}")
                _isolated(ax, x, y, colour, f"{name}-isolated:{i}")
        if not ax.lines:
            ax.text(0.5, 0.5, "no orientations", ha="center", va="center", transform=ax.transAxes)
        else:
            ax.legend(fontsize=8, loc="upper left", ncols=1 if several else 3)  # one column: cut labels fit
        ax.axhline(0.0, color="k", linewidth=0.6)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(f"error ({unit})")
        ax.set_title(f"{what} over {xlabel.split(' (')[0]}" if xlabel else what, fontsize=10)
        ax.grid(True, linewidth=0.4, alpha=0.5)


def bxp_stats(values: np.ndarray, label: str) -> dict | None:
    """:func:`box_summary` in the form matplotlib's ``bxp`` draws (figure and report agree);
    None without a finite value."""
    b = box_summary(values)
    if b is None:
        return None
    return {"label": label, "med": b["median"], "q1": b["q1"], "q3": b["q3"], "whislo": b["lo"],
            "whishi": b["hi"], "mean": b["mean"], "fliers": np.asarray(b["fliers"])}


def _distribution_panel(fig: Figure, spec: SubplotSpec, figs: Figures) -> None:
    """The histogram of the errors with their box plots above it, in ``spec``."""
    sub = spec.subgridspec(2, 1, height_ratios=(1, 3))
    box_ax = fig.add_subplot(sub[0])
    hist_ax = fig.add_subplot(sub[1], sharex=box_ax)
    n = len(figs.views)
    drawn = [(i, v) for i, v in enumerate(figs.views) if len(v.errors)]
    several = n > 1
    edges = histogram_edges(np.concatenate([v.errors for _, v in drawn]))
    for i, view in drawn:
        counts, _ = np.histogram(view.errors, bins=edges)
        hist_ax.stairs(counts, edges, fill=not several, alpha=0.75 if not several else 1.0,
                       color=_colour(i, n), label=view.label, gid=f"hist:{i}")
    if not several:
        st = drawn[0][1].result.stats
        for name, ls in STAT_LINES:
            hist_ax.axvline(getattr(st, name), color="k", linestyle=ls, linewidth=1.0, label=name)
    hist_ax.legend(fontsize=8)
    hist_ax.set_xlabel(f"error ({figs.unit})")
    hist_ax.set_ylabel("count")
    hist_ax.set_label("histogram")
    boxes = [(i, b) for i, v in drawn if (b := bxp_stats(v.errors, v.label)) is not None]
    bp = box_ax.bxp([b for _, b in boxes], widths=0.6, patch_artist=True,
                    flierprops={"markersize": 2, "alpha": 0.5}, **_horizontal())
    for (i, _), patch in zip(boxes, bp["boxes"]):
        patch.set_facecolor(_colour(i, n))
        patch.set_alpha(0.6)
    box_ax.set_label("box")
    box_ax.set_yticks([])
    box_ax.tick_params(labelbottom=False)
    box_ax.set_title(f"distribution of {figs.title.split(',')[0]}", fontsize=10)


def _horizontal() -> dict:
    import matplotlib

    major, minor = (int(x) for x in matplotlib.__version__.split(".")[:2])
    return {"orientation": "horizontal"} if (major, minor) >= (3, 10) else {"vert": False}


def _grouped_boxes(ax: Axes, groups: list[tuple[str, list[tuple[int, np.ndarray]]]], n_members: int,
                   ylabel: str, title: str, xlabel: str) -> None:
    """Box plots as rpg draws them: for each group (label, [(member index, values), ...]) one
    box per member (an estimate), at the member's place in the group and in its colour; each
    box's patch has gid ``box:GROUP:MEMBER``."""
    width = 0.8 / max(n_members, 1)
    for c, (_, members) in enumerate(groups):
        for m, values in members:
            pos = c + (m - (n_members - 1) / 2) * width
            box = bxp_stats(values, "")
            if box is None:
                continue
            bp = ax.bxp([box], positions=[pos], widths=width * 0.85, patch_artist=True,
                        flierprops={"markersize": 2, "alpha": 0.5}, manage_ticks=False)
            bp["boxes"][0].set_facecolor(_colour(m, n_members))
            bp["boxes"][0].set_alpha(0.6)
            bp["boxes"][0].set_gid(f"box:{c}:{m}")
    ax.set_xticks(range(len(groups)), [g[0] for g in groups])
    ax.set_xlim(-0.6, len(groups) - 0.4)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(True, axis="y", linewidth=0.4, alpha=0.5)


def _legend_patches(ax: Axes, names: list[str], always: bool = False) -> None:
    """A legend of the box colours: member i, ``names[i]`` (not for one member unless ``always``)."""
    if len(names) < 2 and not always:
        return
    from matplotlib.patches import Patch

    ax.legend([Patch(facecolor=_colour(i, len(names)), alpha=0.6) for i in range(len(names))], names, fontsize=8)


def _rpe_delta_panel(ax: Axes, figs: Figures) -> None:
    """Box plots grouped by delta (the deltas as given), one box per estimate in its colour."""
    estimates = figs.estimates
    by_delta: dict[str, list[tuple[int, np.ndarray]]] = {}
    for v in figs.views:
        r = v.result
        by_delta.setdefault(f"{r.delta:g} {r.delta_unit}", []).append((estimates.index(v.estimate or v.label),
                                                                        v.errors))
    _grouped_boxes(ax, list(by_delta.items()), len(estimates), f"error ({figs.unit})",
                   f"{figs.title.split(',')[0]} against delta", "delta")
    ax.set_label("by-delta")
    _legend_patches(ax, [figure_text(e) for e in estimates], always=True)


def _group_xy(groups: list[GroupError], attr: str) -> tuple[np.ndarray, np.ndarray]:
    """(keys, values) of KITTI per-length / per-speed groups; None (fewer than 3 segments) is NaN."""
    x = np.array([float(g.key) for g in groups])
    y = np.array([np.nan if getattr(g, attr) is None else float(getattr(g, attr)) for g in groups])
    return x, y


def _kitti_panels(fig: Figure, grid: GridSpec, figs: Figures, x_axis: str) -> None:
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
    groups = [(f"{length:g}", [(i, segment_errors(v, length)) for i, v in enumerate(figs.views)])
              for length in segment_lengths(figs.views)]
    _grouped_boxes(ax_bx, groups, n, "translation error (%)", "segment translation errors per length",
                   "segment length (m)")
    ax_bx.set_label("by-length")


def _rel_panels(fig: Figure, grid: GridSpec, figs: Figures, x_axis: str) -> None:
    n = len(figs.views)
    cells = (grid[0, 1], grid[0, 2], grid[1, 1], grid[1, 2])
    lengths = sub_lengths(figs.views)
    for (name, ylabel), cell in zip(REL_ERRORS, cells):
        ax = fig.add_subplot(cell)
        groups = []
        for length in lengths:
            members = [(i, e) for i, v in enumerate(figs.views) if (e := sub_errors(v, length, name)) is not None]
            groups.append((f"{length:g}", members))
        _grouped_boxes(ax, groups, n, ylabel, ylabel.split(" (")[0] + " per sub-trajectory length",
                       "sub-trajectory length (m)")
        ax.set_label(f"by-length:{name}")
        if cell is cells[0]:
            _legend_patches(ax, [v.label for v in figs.views])


# the panels right of the trajectory, per metric kind: (figure, its 2 x 3 grid, views, x axis)
PANELS: dict[str, Callable[[Figure, GridSpec, Figures, str], None]] = {
    "ape": _ape_panels,
    "rpe": _rpe_panels,
    "kitti": _kitti_panels,
    "rel": _rel_panels,
}
