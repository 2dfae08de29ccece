"""The distribution panels of a metric figure (:mod:`slameval.output.figures`): the error's
histogram with its box plots and statistics lines, and box plots grouped by a category (rpe's
delta, kitti's segment length, rel's sub-trajectory length), one box per estimate in its
colour; box statistics (whiskers at 1.5 IQR) from every value."""


from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from slameval.output.markup import figure_text
from slameval.output.series_panels import STAT_LINES
from slameval.output.trajectory_panel import estimate_colour
from slameval.output.view import (
    Figures,
    box_summary,
    histogram_edges,
)

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure
    from matplotlib.gridspec import SubplotSpec


def distribution_panel(fig: Figure, spec: SubplotSpec, figs: Figures) -> None:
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
                       color=estimate_colour(i, n), label=view.label, gid=f"hist:{i}")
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
        patch.set_facecolor(estimate_colour(i, n))
        patch.set_alpha(0.6)
    box_ax.set_label("box")
    box_ax.set_yticks([])
    box_ax.tick_params(labelbottom=False)
    box_ax.set_title(f"distribution of {figs.title.split(',')[0]}", fontsize=10)


def bxp_stats(values: np.ndarray, label: str) -> dict | None:
    """:func:`box_summary` in the form matplotlib's ``bxp`` draws (figure and report agree);
    None without a finite value."""
    b = box_summary(values)
    if b is None:
        return None
    return {"label": label, "med": b["median"], "q1": b["q1"], "q3": b["q3"], "whislo": b["lo"],
            "whishi": b["hi"], "mean": b["mean"], "fliers": np.asarray(b["fliers"])}


def _horizontal() -> dict:
    import matplotlib

    major, minor = (int(x) for x in matplotlib.__version__.split(".")[:2])
    return {"orientation": "horizontal"} if (major, minor) >= (3, 10) else {"vert": False}


def grouped_boxes(ax: Axes, groups: list[tuple[str, list[tuple[int, np.ndarray]]]], n_members: int,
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
            bp["boxes"][0].set_facecolor(estimate_colour(m, n_members))
            bp["boxes"][0].set_alpha(0.6)
            bp["boxes"][0].set_gid(f"box:{c}:{m}")
    ax.set_xticks(range(len(groups)), [g[0] for g in groups])
    ax.set_xlim(-0.6, len(groups) - 0.4)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(True, axis="y", linewidth=0.4, alpha=0.5)


def legend_patches(ax: Axes, names: list[str], always: bool = False) -> None:
    """A legend of the box colours: member i, ``names[i]`` (not for one member unless ``always``)."""
    if len(names) < 2 and not always:
        return
    from matplotlib.patches import Patch

    ax.legend([Patch(facecolor=estimate_colour(i, len(names)), alpha=0.6) for i in range(len(names))], names,
              fontsize=8)


def rpe_delta_panel(ax: Axes, figs: Figures) -> None:
    """Box plots grouped by delta (the deltas as given), one box per estimate in its colour."""
    estimates = figs.estimates
    by_delta: dict[str, list[tuple[int, np.ndarray]]] = {}
    for v in figs.views:
        r = v.result
        by_delta.setdefault(f"{r.delta:g} {r.delta_unit}", []).append((estimates.index(v.estimate or v.label),
                                                                        v.errors))
    grouped_boxes(ax, list(by_delta.items()), len(estimates), f"error ({figs.unit})",
                  f"{figs.title.split(',')[0]} against delta", "delta")
    ax.set_label("by-delta")
    legend_patches(ax, [figure_text(e) for e in estimates], always=True)
