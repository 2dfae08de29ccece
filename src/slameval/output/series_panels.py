"""The error series panels of a metric figure (:mod:`slameval.output.figures`): the error over
time, travelled distance or pose index with its rmse, median and mean lines and the diagnosis's
jumps, and the error's breakdown (position error per axis in the reference's frame, roll /
pitch / yaw of the rotation error) over the same axis. Long series are decimated for display
only, every gap's two ends kept."""


from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from slameval.output.trajectory_panel import JUMP_COLOURS, estimate_colour
from slameval.output.view import (
    MAX_DISPLAY_POINTS,
    Figures,
    View,
    breaks_of,
    common_t0,
    decimate_indices,
    error_components,
    jumps_of,
    keep_run_ends,
    result_note,
    with_breaks,
    x_values,
)

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure
    from matplotlib.gridspec import SubplotSpec
    from matplotlib.typing import LineStyleType


STAT_LINES: tuple[tuple[str, LineStyleType], ...] = (("rmse", "-"), ("median", "--"), ("mean", ":"))


def error_panel(ax: Axes, figs: Figures, x_axis: str) -> None:
    views = figs.views
    several = len(views) > 1
    t0 = common_t0(views)
    xlabel = ""
    for i, view in enumerate(views):
        if not len(view.errors):
            continue
        colour = estimate_colour(i, len(views))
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


def _trend_line(ax: Axes, view: View, x_axis: str, x: np.ndarray, colour: Any, i: int, several: bool) -> None:
    """On the error-over-distance panel of a trans ape result with a diagnosis: the least-squares
    line through the errors drawn there (:class:`~slameval.metrics.diagnosis_results.ErrorTrend`), dashed;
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


def breakdown_panels(fig: Figure, position: SubplotSpec, rotation: SubplotSpec, figs: Figures,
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
                colour = estimate_colour(i, len(views)) if several else ("tab:red", "tab:green", "tab:blue")[c]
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
