"""Trajectories drawn on their own (``slameval plot FILE...``, as ``evo_traj -p``): several
trajectories in one figure, optionally aligned to a reference first.

:func:`plotted_trajectories` makes the typed result (:class:`PlottedSet`): each trajectory
whole, moved by the alignment estimated from its poses associated with the reference (as
``ape`` associates and aligns); :func:`trajectory_figure` draws it: the path in a projection
(or 3D), x / y / z and roll / pitch / yaw over time. Lines break at gaps in the stamps
(:func:`~slameval.output.view.gap_starts`); large coordinates are shown from a stated origin
(:func:`~slameval.output.view.display_origin`). :func:`write_trajectory_figure` saves it as
PNG, PDF or SVG.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from slameval.core.alignment import Alignment, align_with
from slameval.core.alignment import first_stamp as reference_start
from slameval.core.associate import SyncInfo, SyncOptions, synchronize
from slameval.core.errors import SlamevalError
from slameval.core.rotations import euler_sxyz
from slameval.core.trajectory import Trajectory
from slameval.output.markup import figure_text
from slameval.output.plot_options import TRAJECTORY_MODES, TrajectoryPlotOptions
from slameval.output.view import (
    MAX_DISPLAY_POINTS,
    axis_label,
    best_plane,
    breaks_of,
    decimate_indices,
    display_origin,
    keep_run_ends,
    labels_for,
    origin_note,
    run_labels,
    with_breaks,
)

if TYPE_CHECKING:
    from matplotlib.figure import Figure



@dataclass(frozen=True)
class PlottedTrajectory:
    """One trajectory as drawn: ``trajectory`` whole (aligned when a reference was given),
    its ``label``, the input's description ``info``, and the ``alignment`` and association
    ``sync`` it was aligned by (None without a reference)."""

    label: str
    info: dict
    trajectory: Trajectory
    alignment: Alignment | None = None
    sync: SyncInfo | None = None

    def to_dict(self) -> dict[str, Any]:
        t = self.trajectory
        span = None
        if t.stamps_ns is not None and len(t):
            span = float((int(t.stamps_ns[-1]) - int(t.stamps_ns[0])) / 1e9)
        return {"label": self.label, **self.info, "n": len(t), "duration_s": span, "path_length": t.path_length(),
                "alignment": None if self.alignment is None else self.alignment.to_dict(),
                "sync": None if self.sync is None else self.sync.to_dict()}


@dataclass(frozen=True)
class PlottedSet:
    """What ``slameval plot`` draws: the trajectories and the reference (None: none given)."""

    trajectories: tuple[PlottedTrajectory, ...]
    reference: PlottedTrajectory | None
    options: TrajectoryPlotOptions

    metric = "trajectories"

    @property
    def all(self) -> list[PlottedTrajectory]:
        """The reference (when given) first, then the trajectories."""
        return ([self.reference] if self.reference is not None else []) + list(self.trajectories)

    @property
    def plane(self) -> str:
        """The projection drawn: ``options.plot_mode``, or for auto the plane the reference (else
        the longest trajectory) spans most (:func:`~slameval.output.view.best_plane`, as ape's
        figures pick it)."""
        if self.options.plot_mode != "auto":
            return self.options.plot_mode
        longest = max(self.trajectories, key=lambda p: len(p.trajectory))
        basis = self.reference if self.reference is not None else longest
        return best_plane(basis.trajectory.positions)

    @property
    def title(self) -> str:
        if self.reference is None:
            return "trajectories as given"
        titles = {a.title for p in self.trajectories if (a := p.alignment) is not None}
        return f"trajectories, {', '.join(sorted(titles))} to {self.reference.label}"

    def to_dict(self) -> dict[str, Any]:
        return {"metric": self.metric, "align": self.options.align.method if self.reference is not None else "none",
                "plot_mode": self.plane,
                "reference": None if self.reference is None else self.reference.to_dict(),
                "trajectories": [p.to_dict() for p in self.trajectories]}


def plotted_trajectories(trajectories: list[tuple[Trajectory, dict]], reference: tuple[Trajectory, dict] | None = None,
                         options: TrajectoryPlotOptions = TrajectoryPlotOptions(), *,
                         sync: SyncOptions = SyncOptions()) -> PlottedSet:
    """The trajectories [(trajectory, info), ...] ready to draw: with a ``reference``, each
    associated with it by ``sync`` and moved whole by the ``options.align`` alignment estimated
    from the associated poses (:func:`slameval.core.alignment.align`, as ``ape``)."""
    if not trajectories:
        raise SlamevalError("nothing to plot: give at least one trajectory")
    infos = ([reference[1]] if reference is not None else []) + [info for _, info in trajectories]
    labels = labels_for([str(info.get("path", f"trajectory {i + 1}")) for i, info in enumerate(infos)])
    ref_item = None
    if reference is not None:
        ref_item = PlottedTrajectory(labels.pop(0), reference[1], reference[0])
    out = []
    for (traj, info), label in zip(trajectories, labels):
        if ref_item is None:
            out.append(PlottedTrajectory(label, info, traj))
            continue
        ref_m, est_m, found = synchronize(ref_item.trajectory, traj, sync)
        alignment = align_with(options.align, ref_m, est_m, time_origin_ns=reference_start(ref_item.trajectory))
        out.append(PlottedTrajectory(label, info, alignment.apply(traj), alignment, found))
    return PlottedSet(tuple(out), ref_item, options)


# --------------------------------------------------------------------------- drawing


def series_of(item: PlottedTrajectory, t0_ns: int | None) -> dict[str, np.ndarray]:
    """What is drawn over time of one trajectory: ``t`` (s since ``t0_ns``, or the pose
    index without stamps), ``x``, ``y``, ``z`` (m) and, with orientations, ``roll``,
    ``pitch``, ``yaw`` (deg, static x-y-z Euler angles of the orientation)."""
    t = item.trajectory
    if t.stamps_ns is not None and t0_ns is not None:
        x = (t.stamps_ns - t0_ns) / 1e9
    else:
        x = np.arange(len(t), dtype=np.float64)
    out = {"t": x, "x": t.positions[:, 0], "y": t.positions[:, 1], "z": t.positions[:, 2]}
    if t.orientations_xyzw is not None:
        rpy = np.degrees(euler_sxyz(t.rotations()))
        out.update(roll=rpy[:, 0], pitch=rpy[:, 1], yaw=rpy[:, 2])
    return out


CURVES = ("x", "y", "z", "roll", "pitch", "yaw")  # what is drawn over time of each trajectory


def curve(series: dict[str, np.ndarray], name: str, runs: np.ndarray, origin: np.ndarray,
          max_points: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x, y, breaks) of the curve ``name`` (one of :data:`CURVES`) of a trajectory's
    :func:`series_of`: at most about ``max_points`` display points (every gap's two ends kept),
    x, y and z relative to ``origin``; ``breaks`` are the positions where the curve breaks, at
    gaps in the stamps (``runs``) and, for an angle (deg), where it wraps around +-180 (a step
    over 180 deg)."""
    values = series[name]
    idx = keep_run_ends(decimate_indices(values, max_points), runs)
    b = breaks_of(idx, runs)
    if name not in "xyz" and len(idx) > 1:
        b = np.union1d(b, np.flatnonzero(np.abs(np.diff(values[idx])) > 180.0) + 1)
    shift = float(origin["xyz".index(name)]) if name in "xyz" else 0.0
    return series["t"][idx], values[idx] - shift, b


def curve_label(name: str, origin: np.ndarray) -> str:
    """The value axis label of curve ``name``: ``x (m)`` (relative to ``origin``), ``roll (deg)``."""
    return axis_label(name, origin) if name in "xyz" else f"{name} (deg)"


def first_stamp(items: list[PlottedTrajectory]) -> int | None:
    stamps = [int(p.trajectory.stamps_ns[0]) for p in items if p.trajectory.stamps_ns is not None and len(p.trajectory)]
    return min(stamps) if stamps else None


def shown_origin(plotted: PlottedSet) -> np.ndarray:
    """The origin subtracted from every position shown (the reference's, else the first
    trajectory's :func:`display_origin`)."""
    return display_origin(plotted.all[0].trajectory.positions)


def as_drawn(plotted: PlottedSet) -> PlottedSet:
    """``plotted`` with each label as a figure shows it (:func:`~slameval.output.markup.figure_text`)."""

    def drawn(item: PlottedTrajectory) -> PlottedTrajectory:
        return replace(item, label=figure_text(item.label))

    return replace(plotted, trajectories=tuple(map(drawn, plotted.trajectories)),
                   reference=None if plotted.reference is None else drawn(plotted.reference))


def trajectory_figure(plotted: PlottedSet) -> Figure:
    """The matplotlib Figure of ``plotted`` (not saved): the trajectories in the projection
    ``plot_mode`` on the left, x / y / z over time in the middle, roll / pitch / yaw on the right."""
    from slameval.output.figures import DPI, require_matplotlib
    from slameval.output.trajectory_panel import equal_3d_axes

    Figure = require_matplotlib()
    plotted = as_drawn(plotted)
    mode = plotted.plane
    if mode not in TRAJECTORY_MODES:
        raise SlamevalError(f"unknown --plot-mode {mode!r}; choose one of {', '.join(TRAJECTORY_MODES)}")
    items = plotted.all
    origin = shown_origin(plotted)
    t0 = first_stamp(items)
    fig = Figure(figsize=(15.0, 8.0), dpi=DPI, layout="constrained")
    fig.suptitle(plotted.title)
    grid = fig.add_gridspec(3, 3, width_ratios=(1.4, 1, 1))
    three_d = mode == "xyz"
    ax: Any = fig.add_subplot(grid[:, 0], projection="3d" if three_d else None)
    ax.set_label("trajectory")
    series = [series_of(p, t0) for p in items]
    runs = [run_labels(p.trajectory.stamps_ns, len(p.trajectory)) for p in items]
    for i, (item, run) in enumerate(zip(items, runs)):
        is_ref = item is plotted.reference
        t = item.trajectory
        if len(t) == 0:
            continue
        idx = keep_run_ends(decimate_indices(len(t), MAX_DISPLAY_POINTS), run)
        pts = with_breaks(t.positions[idx] - origin, breaks_of(idx, run))
        style: dict[str, Any] = ({"color": "0.45", "linestyle": "--", "linewidth": 1.0} if is_ref
                                 else {"color": _colour(i, plotted), "linewidth": 1.3})
        ax.plot(*[pts[:, "xyz".index(c)] for c in mode], label=item.label, gid=f"traj:{i}", **style)
    starts = np.array([p.trajectory.positions[0] for p in items if len(p.trajectory)]) - origin
    ends = np.array([p.trajectory.positions[-1] for p in items if len(p.trajectory)]) - origin
    ax.plot(*[starts[:, "xyz".index(c)] for c in mode], linestyle="none", marker="o", markersize=6,
            markerfacecolor="tab:green", markeredgecolor="k", label="start", gid="start")
    ax.plot(*[ends[:, "xyz".index(c)] for c in mode], linestyle="none", marker="s", markersize=6,
            markerfacecolor="tab:red", markeredgecolor="k", label="end", gid="end")
    if three_d:
        equal_3d_axes(ax, np.concatenate([p.trajectory.positions for p in items]) - origin, origin)
    else:
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, linewidth=0.4, alpha=0.5)
        ax.ticklabel_format(useOffset=False, style="plain")
    ax.set_xlabel(axis_label(mode[0], origin))
    ax.set_ylabel(axis_label(mode[1], origin))
    ax.set_title(f"trajectory ({mode}); {origin_note(origin)}", fontsize=10)
    ax.legend(fontsize=8, loc="best")
    xlabel = "time (s)" if t0 is not None else "pose index"
    for k, name in enumerate(CURVES):
        row, col = k % 3, 1 + k // 3  # x, y, z in the middle column, roll, pitch, yaw on the right
        sub = fig.add_subplot(grid[row, col])
        sub.set_label(name)
        for i, (item, s, run) in enumerate(zip(items, series, runs)):
            if name not in s or len(s[name]) == 0:
                continue
            x, y, b = curve(s, name, run, origin, MAX_DISPLAY_POINTS)
            is_ref = item is plotted.reference
            sub.plot(with_breaks(x, b), with_breaks(y, b),
                     color="0.45" if is_ref else _colour(i, plotted), linestyle="--" if is_ref else "-",
                     linewidth=0.9, gid=f"{name}:{i}")
        sub.set_ylabel(curve_label(name, origin))
        sub.ticklabel_format(axis="y", useOffset=False, style="plain")
        sub.grid(True, linewidth=0.4, alpha=0.5)
        if not sub.lines:
            sub.text(0.5, 0.5, "no orientations", ha="center", va="center", transform=sub.transAxes)
        if row == 2:
            sub.set_xlabel(xlabel)
        else:
            sub.tick_params(labelbottom=False)
    return fig


def _colour(i: int, plotted: PlottedSet) -> str:
    """The i-th item's colour; the reference (item 0 when given) is grey, so the trajectories
    take C0, C1, ... in order."""
    return f"C{(i - (plotted.reference is not None)) % 10}"


def write_trajectory_figure(plotted: PlottedSet, path: str, *, quiet: bool = False) -> Figure:
    """Draw ``plotted`` into ``path`` (.png, .pdf or .svg), atomically; returns the Figure."""
    from slameval.output.figures import write_figure

    return write_figure(path, lambda: trajectory_figure(plotted), quiet=quiet)
