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
:data:`PANELS`. This module lays the figure out and writes it; the panels are drawn by
:mod:`slameval.output.trajectory_panel` (the trajectory), :mod:`slameval.output.series_panels`
(the error over time / distance / index and its breakdown) and
:mod:`slameval.output.box_panels` (distributions and box plots).
"""

from __future__ import annotations

import io
import math
import os
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from slameval.core.errors import SlamevalError
from slameval.formats.output_paths import atomic_write, check_output
from slameval.output.box_panels import distribution_panel, grouped_boxes, legend_patches, rpe_delta_panel
from slameval.output.markup import figure_text
from slameval.output.plot_options import PLOT_MODES, X_AXES
from slameval.output.progress import Progress
from slameval.output.series_panels import breakdown_panels, error_panel
from slameval.output.trajectory_panel import estimate_colour, trajectory_panel
from slameval.output.view import (
    REL_ERRORS,
    Figures,
    best_plane,
    result_note,
    segment_errors,
    segment_lengths,
    sub_errors,
    sub_lengths,
    views_of,
)
from slameval.version import __version__

if TYPE_CHECKING:
    from matplotlib.figure import Figure
    from matplotlib.gridspec import GridSpec

    from slameval.metrics.kitti import GroupError


FIGURE_FORMATS = ("png", "pdf", "svg")
FIGSIZE = (14.0, 8.0)
DPI = 100
ROWS = {"ape": 3, "rpe": 3}  # rows of the figure's grid where not 2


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
    trajectory_panel(fig, grid[:2, 0], figs, mode, plot_range)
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
    error_panel(fig.add_subplot(grid[0, 1:]), figs, x_axis)
    distribution_panel(fig, grid[1, 1:], figs)
    breakdown_panels(fig, grid[2, 0], grid[2, 1:], figs, x_axis)


def _rpe_panels(fig: Figure, grid: GridSpec, figs: Figures, x_axis: str) -> None:
    """As ape, the distribution beside box plots against the delta (one group per delta, a box
    per estimate); the error's breakdown in the third row."""
    error_panel(fig.add_subplot(grid[0, 1:]), figs, x_axis)
    distribution_panel(fig, grid[1, 1], figs)
    rpe_delta_panel(fig.add_subplot(grid[1, 2]), figs)
    breakdown_panels(fig, grid[2, 0], grid[2, 1:], figs, x_axis)


def _kitti_panels(fig: Figure, grid: GridSpec, figs: Figures, x_axis: str) -> None:
    n = len(figs.views)
    ax_lt = fig.add_subplot(grid[0, 1])
    ax_lr = fig.add_subplot(grid[0, 2])
    ax_st = fig.add_subplot(grid[1, 1])
    ax_bx = fig.add_subplot(grid[1, 2])
    for i, v in enumerate(figs.views):
        r, c = v.result, estimate_colour(i, n)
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
    grouped_boxes(ax_bx, groups, n, "translation error (%)", "segment translation errors per length",
                  "segment length (m)")
    ax_bx.set_label("by-length")


def _group_xy(groups: list[GroupError], attr: str) -> tuple[np.ndarray, np.ndarray]:
    """(keys, values) of KITTI per-length / per-speed groups; None (fewer than 3 segments) is NaN."""
    x = np.array([float(g.key) for g in groups])
    y = np.array([np.nan if getattr(g, attr) is None else float(getattr(g, attr)) for g in groups])
    return x, y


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
        grouped_boxes(ax, groups, n, ylabel, ylabel.split(" (")[0] + " per sub-trajectory length",
                      "sub-trajectory length (m)")
        ax.set_label(f"by-length:{name}")
        if cell is cells[0]:
            legend_patches(ax, [v.label for v in figs.views])


# the panels right of the trajectory, per metric kind: (figure, its 2 x 3 grid, views, x axis)
PANELS: dict[str, Callable[[Figure, GridSpec, Figures, str], None]] = {
    "ape": _ape_panels,
    "rpe": _rpe_panels,
    "kitti": _kitti_panels,
    "rel": _rel_panels,
}
