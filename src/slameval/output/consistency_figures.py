"""Figures of estimator consistency (``slameval nees --plot``, ``--plot-envelope``).

- :func:`anees_figure`: the ANEES of N runs over time (s from the first common timestep, on
  the reference's clock; the timestep index for index-matched runs), one panel per part
  (position, orientation, planar), with the two-sided 95 % chi-square bounds for N runs and
  the value d of a consistent estimator, on a log scale; timesteps outside the bounds marked.
- :func:`envelope_figure`: one run's error per axis over time (x, y, z in m, in the
  reference frame; roll, pitch, yaw in deg, the body-frame rotation error) with the +-3 sigma
  envelope of the covariance it reported (:func:`slameval.core.nees.axis_errors`); an axis of
  zero variance throughout (a planar localiser's z, roll, pitch) is named, not drawn.

matplotlib is imported only to draw; the files are written atomically (as every figure).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from slameval.core.nees import AXES, axis_errors
from slameval.output.figures import require_matplotlib, write_figure
from slameval.output.markup import figure_text

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from slameval.metrics.absolute import ApeResult
    from slameval.metrics.consistency import ConsistencyResult

PART_TITLES = {"position": "position", "orientation": "orientation", "planar": "planar (x, y, yaw)"}


def _seconds(stamps_ns: np.ndarray | None, index: np.ndarray) -> tuple[np.ndarray, str]:
    """The x axis: seconds from the first stamp, or the index without stamps."""
    if stamps_ns is None or stamps_ns.size == 0:
        return index.astype(np.float64), "timestep (pose index)"
    return (stamps_ns - stamps_ns[0]) / 1e9, "time (s, reference clock)"


def anees_figure(result: ConsistencyResult) -> Figure:
    """The ANEES per timestep of every part of ``result`` with its bounds."""
    figure_class = require_matplotlib()
    from matplotlib.ticker import LogLocator, NullFormatter, ScalarFormatter

    parts = list(result.parts.values())
    fig = figure_class(figsize=(12.0, 3.2 * len(parts) + 0.6), layout="constrained")
    for i, part in enumerate(parts):
        ax = fig.add_subplot(len(parts), 1, i + 1)
        x, label = _seconds(part.stamps_ns, part.index)
        lo, hi = part.bounds
        runs = f"{part.n_runs} run{'s' if part.n_runs > 1 else ''}"
        ax.plot(x, part.anees, lw=0.9, color="C0", label=f"ANEES over {runs}")
        out = (part.anees < lo) | (part.anees > hi)
        ax.plot(x[out], part.anees[out], ".", ms=3, color="C3", label=f"outside ({100 * part.frac_outside:.1f} %)")
        ax.axhspan(lo, hi, color="C2", alpha=0.12, lw=0)
        for y, style, text in ((lo, "--", f"95 % bounds {lo:.3g} .. {hi:.3g}"), (hi, "--", None),
                               (part.dof, ":", f"consistent: {part.dof}")):
            ax.axhline(y, ls=style, color="C2" if text != f"consistent: {part.dof}" else "k", lw=1.0, label=text)
        ax.set_yscale("log")
        ax.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
        ax.yaxis.set_major_formatter(ScalarFormatter())
        ax.yaxis.set_minor_formatter(NullFormatter())
        ax.set_ylabel("ANEES")
        ax.set_xlabel(label)
        ax.set_title(f"{PART_TITLES[part.name]}: mean {part.mean:.3g} (d = {part.dof}), "
                     f"{100 * part.frac_outside:.1f} % outside: {part.verdict}", fontsize=10)
        ax.legend(fontsize=8, loc="upper right")
    fig.suptitle(f"NEES over {result.n_runs} runs: {result.verdict}")
    return fig


def envelope_figure(run: ApeResult, label: str = "") -> Figure:
    """The error of each axis of ``run`` over time with +-3 sigma of its covariance."""
    figure_class = require_matplotlib()
    found = axis_errors(run.ref, run.est_aligned, run.alignment.rotation, run.alignment.scale)
    axes = [a for a in AXES if a in found and found[a][1].any()]
    without = [a for a in AXES if a in found and a not in axes]  # a planar localiser's z, roll, pitch
    fig = figure_class(figsize=(12.0, 2.2 * len(axes) + 0.6), layout="constrained")
    x, x_label = _seconds(run.ref.stamps_ns, np.arange(len(run.ref)))
    for i, name in enumerate(axes):
        error, sigma = found[name]
        degrees = name in ("roll", "pitch", "yaw")
        k = 180.0 / np.pi if degrees else 1.0
        ax = fig.add_subplot(len(axes), 1, i + 1)
        ax.fill_between(x, -3 * sigma * k, 3 * sigma * k, color="C1", alpha=0.25, lw=0, label="+-3 sigma")
        ax.plot(x, error * k, lw=0.8, color="C0", label="error")
        inside = float((np.abs(error) <= 3 * sigma).mean()) if error.size else float("nan")
        ax.set_ylabel(f"{name} ({'deg' if degrees else 'm'})")
        ax.set_title(f"{name}: {100 * inside:.1f} % within 3 sigma", fontsize=9, loc="left")
        if i == 0:
            ax.legend(fontsize=8, loc="upper right")
        if i == len(axes) - 1:
            ax.set_xlabel(x_label)
    fig.suptitle(f"error and covariance per axis{': ' + figure_text(label) if label else ''} "
                 "(x y z: reference frame; roll pitch yaw: body-frame rotation error)"
                 + (f"; no variance reported for {', '.join(without)}" if without else ""))
    return fig


def plot_anees(result: ConsistencyResult, path: str, quiet: bool = False) -> Figure:
    """:func:`anees_figure` written to ``path`` (.png, .pdf, .svg)."""
    return write_figure(path, lambda: anees_figure(result), quiet=quiet)


def plot_envelope(run: ApeResult, path: str, label: str = "", quiet: bool = False) -> Figure:
    """:func:`envelope_figure` written to ``path`` (.png, .pdf, .svg)."""
    return write_figure(path, lambda: envelope_figure(run, label), quiet=quiet)
