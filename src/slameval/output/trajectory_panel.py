"""The trajectory panel of a metric figure (:mod:`slameval.output.figures`): the (aligned)
estimate over the reference in a 2D projection or in 3D, one estimate coloured by its error,
several as small multiples on one colour scale or in one panel with a colour each; thinned
error vectors joining matched poses, start and end, the diagnosis's jumps marked; equal axis
scale. Positions are drawn minus the display origin."""


from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from slameval.output.view import (
    MAX_DISPLAY_POINTS,
    Figures,
    View,
    axis_label,
    breaks_of,
    colour_range,
    decimate_indices,
    display_origin,
    jumps_of,
    keep_run_ends,
    with_breaks,
)

if TYPE_CHECKING:
    from matplotlib.figure import Figure
    from matplotlib.gridspec import SubplotSpec


CMAP = "viridis"
AXES = {"x": 0, "y": 1, "z": 2}
MAX_ERROR_VECTORS = 60
MAX_SMALL_MULTIPLES = 9  # several estimates: up to this many, one trajectory panel each, coloured by the error
JUMP_COLOURS = {"tracking_failure": "tab:red", "loop_closure": "tab:purple", "unknown": "tab:orange"}


def estimate_colour(i: int, n: int) -> str:
    return f"C{i % 10}"


def trajectory_panel(fig: Figure, spec: SubplotSpec, figs: Figures, mode: str,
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
    data = clim if plot_range is None else colour_range(views)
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
            ax.plot(*with_breaks(pts, breaks).T, color=estimate_colour(i, len(figs.views)), linewidth=1.3,
                    label=view.label, gid=f"est:{i}", zorder=2)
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


def _project(p: np.ndarray, mode: str) -> list[np.ndarray]:
    return [p[:, AXES[c]] for c in mode]


def _line(view: View, points: np.ndarray, values: np.ndarray | None, max_points: int) -> tuple[np.ndarray, np.ndarray]:
    """Display indices of a line through ``points`` of ``view`` (decimated by ``values`` or
    evenly, every gap's two ends kept) and the positions in them where the line breaks."""
    idx = keep_run_ends(decimate_indices(values if values is not None else len(points), max_points), view.runs)
    return idx, breaks_of(idx, view.runs)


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
        sc = ax.scatter(*pts, color=estimate_colour(i, 2), **kw)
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
