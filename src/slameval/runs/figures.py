"""Benchmark and history figures: ``bench --plot DIR``, the figures of ``bench --report`` (whose page
:mod:`slameval.runs.report` composes) and ``history --plot``.

Figures, per metric: one box plot per sequence with a box per algorithm (the individual
errors of all its trials pooled; whiskers at 1.5 IQR, outliers not drawn), and an overview:
for every sequence and algorithm the mean over trials of the table's value with the trials'
min..max as error bar. matplotlib is imported only here, without pyplot (no global state).
"""

from __future__ import annotations

import hashlib
import io
import os
from typing import TYPE_CHECKING

import numpy as np

from slameval.core.errors import SlamevalError
from slameval.formats.output_paths import atomic_write, safe_filename
from slameval.output.markup import figure_text
from slameval.output.view import box_summary
from slameval.runs.bench_results import BenchResults
from slameval.runs.bench_tables import default_stat

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from slameval.runs.robustness import Scores

DPI = 110


def _figure(size: tuple[float, float]) -> Figure:
    try:
        from matplotlib.figure import Figure
    except ImportError:
        raise SlamevalError("figures need matplotlib: pip install matplotlib") from None
    return Figure(figsize=size, layout="constrained")


def png_bytes(fig: Figure) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, metadata={"Software": "slameval"})
    return buf.getvalue()


def box_png_name(metric: str, sequence: str) -> str:
    """The box plot's file name: the safe names of the metric and the sequence, and where that
    loses characters (``a b``, ``a/b`` and ``a_b`` are all ``a_b``) 6 hex digits of the sha256 of
    the names as given, so that sequences whose names differ never share a file."""
    name = f"{safe_filename(metric)}_{safe_filename(sequence)}"
    if name != f"{metric}_{sequence}":
        name += "-" + hashlib.sha256(f"{metric}\0{sequence}".encode()).hexdigest()[:6]
    return f"{name}_box.png"


def overview_png_name(metric: str) -> str:
    return f"{safe_filename(metric)}_overview.png"


def _colours(n: int) -> list[tuple[float, float, float, float]]:
    from matplotlib import colormaps

    cmap = colormaps["tab10" if n <= 10 else "tab20"]
    return [cmap(i % cmap.N) for i in range(n)]


def _pooled_errors(results: BenchResults, algorithm: str, sequence: str, metric: str) -> tuple[np.ndarray, str]:
    """The individual errors of ``algorithm`` on ``sequence`` under ``metric``, all its
    successful trials pooled ([nan] when none), and the note the box gets: n/a (no run),
    failed (none succeeded), N failed, or ""."""
    runs = [o for o in results.outcomes if (o.algorithm, o.sequence, o.metric) == (algorithm, sequence, metric)]
    ok = [o.errors for o in runs if o.ok and o.errors is not None and len(o.errors)]
    n_fail = sum(1 for o in runs if not o.ok)
    note = "n/a" if not runs else "failed" if not ok else f"{n_fail} failed" if n_fail else ""
    return (np.concatenate(ok) if ok else np.array([np.nan])), note


def box_range(results: BenchResults, metrics: list[str]) -> tuple[float, float] | None:
    """The one value scale of the box plots of ``metrics`` on every sequence: from the lowest
    to the highest whisker (1.5 IQR, as drawn; outliers are not), with a 5 % margin; None
    without a finite error."""
    lo, hi = np.inf, -np.inf
    for metric in metrics:
        for seq, _ in results.sequences:
            for alg, _ in results.algorithms:
                b = box_summary(_pooled_errors(results, alg, seq, metric)[0])
                if b is not None:
                    lo, hi = min(lo, b["lo"]), max(hi, b["hi"])
    if not lo <= hi:
        return None
    pad = 0.05 * (hi - lo) if hi > lo else 0.05 * max(abs(hi), 1e-12)
    return float(lo - pad), float(hi + pad)


def box_figure(results: BenchResults, metric: str, sequence: str,
               value_range: tuple[float, float] | None = None) -> Figure:
    """The box plot of ``metric`` on ``sequence``: a box per algorithm (trials pooled), on the
    scale ``value_range`` (default: :func:`box_range` of the metric, shared by its figures of
    every sequence)."""
    spec = next(m for m in results.metrics if m.name == metric)
    fig = _figure((max(4.0, 1.1 * len(results.algorithms) + 2), 4.0))
    ax = fig.add_subplot()
    data, labels, notes = [], [], []
    for alg, label in results.algorithms:
        errors, note = _pooled_errors(results, alg, sequence, metric)
        data.append(errors)
        labels.append(figure_text(label or alg))
        notes.append(note)
    colours = _colours(len(data))
    bp = ax.boxplot(data, showfliers=False, patch_artist=True, medianprops={"color": "black"})
    ax.set_xticks(range(1, len(labels) + 1), labels, rotation=30 if len(labels) > 4 else 0, ha="right"
                  if len(labels) > 4 else "center")
    for patch, c in zip(bp["boxes"], colours):
        patch.set_facecolor(c)
        patch.set_alpha(0.7)
    for i, note in enumerate(notes):
        if note:
            ax.annotate(note, (i + 1, 0.98), xycoords=("data", "axes fraction"), ha="center", va="top",
                        fontsize=8, color="firebrick")
    unit = spec.pooled_unit()
    ax.set_ylabel(spec.metric.title + (f" [{unit}]" if unit else ""))
    ax.set_title(f"{figure_text(metric)} on {figure_text(results_label(results, sequence))} (trials pooled)")
    ax.grid(axis="y", alpha=0.3)
    scale = value_range if value_range is not None else box_range(results, [metric])
    if scale is not None:
        ax.set_ylim(*scale)
    ax.set_label("box")
    return fig


def delta_groups(results: BenchResults) -> list[list[str]]:
    """The rpe metrics that differ only in their delta, each group (of two or more) in the
    config's order, sorted by delta within: what :func:`delta_box_figure` draws together."""
    groups: dict[str, list[str]] = {}
    for spec in results.metrics:
        if spec.kind != "rpe":
            continue
        rest = {k: v for k, v in spec.options_json.items() if k != "delta"}
        groups.setdefault(repr(sorted(rest.items())), []).append(spec.name)
    delta = {spec.name: float(spec.options_json.get("delta", 0.0)) for spec in results.metrics}
    return [sorted(names, key=lambda n: delta[n]) for names in groups.values()
            if len({delta[n] for n in names}) > 1]


def delta_box_png_name(metrics: list[str], sequence: str) -> str:
    return box_png_name("_".join(metrics), sequence).replace("_box.png", "_by_delta_box.png")


def delta_box_figure(results: BenchResults, metrics: list[str], sequence: str,
                     value_range: tuple[float, float] | None = None) -> Figure:
    """Box plots grouped as rpg draws them: one group per delta (the rpe ``metrics``, which
    differ only in it), one box per algorithm in its colour (trials pooled, whiskers at 1.5
    IQR, outliers not drawn), a legend of the algorithms; the scale ``value_range`` (default:
    :func:`box_range` of the metrics). Each box's patch has gid ``box:GROUP:ALGORITHM``."""
    from matplotlib.patches import Patch

    specs = [next(m for m in results.metrics if m.name == name) for name in metrics]
    n_alg = len(results.algorithms)
    fig = _figure((max(5.0, 0.45 * n_alg * len(specs) + 3), 4.2))
    ax = fig.add_subplot()
    ax.set_label("by-delta")
    colours = _colours(n_alg)
    width = 0.8 / max(n_alg, 1)
    for g, spec in enumerate(specs):
        for a, (alg, _) in enumerate(results.algorithms):
            errors, note = _pooled_errors(results, alg, sequence, spec.name)
            pos = g + (a - (n_alg - 1) / 2) * width
            if note in ("n/a", "failed"):
                ax.annotate(note, (pos, 0.02), xycoords=("data", "axes fraction"), rotation=90, fontsize=7,
                            color="firebrick", ha="center", va="bottom")
                continue
            bp = ax.boxplot([errors], positions=[pos], widths=width * 0.85, showfliers=False, patch_artist=True,
                            medianprops={"color": "black"}, manage_ticks=False)
            bp["boxes"][0].set_facecolor(colours[a])
            bp["boxes"][0].set_alpha(0.7)
            bp["boxes"][0].set_gid(f"box:{g}:{alg}")
    ax.set_xticks(range(len(specs)), [f"{s.options.delta:g} {s.options.delta_unit}" for s in specs])
    ax.set_xlim(-0.6, len(specs) - 0.4)
    ax.set_xlabel("delta")
    unit = specs[0].pooled_unit()
    ax.set_ylabel(specs[0].metric.title + (f" [{unit}]" if unit else ""))
    ax.set_title(f"{figure_text(', '.join(metrics))} on {figure_text(results_label(results, sequence))} "
                 "by delta (trials pooled)")
    ax.grid(axis="y", alpha=0.3)
    scale = value_range if value_range is not None else box_range(results, metrics)
    if scale is not None:
        ax.set_ylim(*scale)
    ax.legend([Patch(facecolor=c, alpha=0.7) for c in colours],
              [figure_text(label or alg) for alg, label in results.algorithms], fontsize=8)
    return fig


def results_label(results: BenchResults, sequence: str) -> str:
    for name, label in results.sequences:
        if name == sequence:
            return label or name
    return sequence


def overview_figure(results: BenchResults, metric: str, stat: str | None = None) -> Figure:
    spec = next(m for m in results.metrics if m.name == metric)
    key = default_stat(spec, stat)
    n_s, n_a = len(results.sequences), len(results.algorithms)
    fig = _figure((max(5.0, 0.5 * n_s * max(n_a, 1) * 0.6 + 3), 4.2))
    ax = fig.add_subplot()
    width = 0.8 / max(n_a, 1)
    colours = _colours(n_a)
    x = np.arange(n_s)
    for ai, (alg, label) in enumerate(results.algorithms):
        mean, lo, hi = [], [], []
        for si, (seq, _) in enumerate(results.sequences):
            s = results.summary(alg, seq, metric)
            t = s.trials.get(key) if s is not None and s.n_ok else None
            if t is None:
                mean.append(np.nan)
                lo.append(0.0)
                hi.append(0.0)
                if s is not None and s.n_ok == 0:
                    ax.annotate("failed", (x[si] - 0.4 + width * (ai + 0.5), 0.02), xycoords=("data", "axes fraction"),
                                rotation=90, fontsize=7, color="firebrick", ha="center", va="bottom")
                continue
            mean.append(t["mean"])
            lo.append(t["mean"] - t["min"])
            hi.append(t["max"] - t["mean"])
        pos = x - 0.4 + width * (ai + 0.5)
        ax.bar(pos, mean, width, yerr=[lo, hi], capsize=2, label=figure_text(label or alg), color=colours[ai],
               alpha=0.85)
    ax.set_xticks(x, [figure_text(lab or name) for name, lab in results.sequences], rotation=30 if n_s > 4 else 0,
                  ha="right" if n_s > 4 else "center")
    unit = spec.unit(key)
    ax.set_ylabel(key + (f" [{unit}]" if unit else ""))
    ax.set_title(f"{figure_text(metric)}: {key}, mean over trials (bars: min..max)")
    ax.grid(axis="y", alpha=0.3)
    if n_a > 1:
        ax.legend(fontsize=8)
    return fig


def figures(results: BenchResults, stat: str | None = None,
            value_range: tuple[float, float] | None = None) -> list[tuple[str, Figure]]:
    """[(file name, Figure)] of the whole benchmark: per metric the overview and a box plot per
    sequence (one scale for the metric's box plots: ``value_range`` when given, ``--plot-range``),
    and per group of rpe metrics that differ in their delta (:func:`delta_groups`) a box plot per
    sequence grouped by delta."""
    out = []
    for spec in results.metrics:
        out.append((overview_png_name(spec.name), overview_figure(results, spec.name, stat)))
        scale = value_range or box_range(results, [spec.name])
        for seq, _ in results.sequences:
            out.append((box_png_name(spec.name, seq), box_figure(results, spec.name, seq, scale)))
    for metrics in delta_groups(results):
        scale = value_range or box_range(results, metrics)
        for seq, _ in results.sequences:
            out.append((delta_box_png_name(metrics, seq), delta_box_figure(results, metrics, seq, scale)))
    return out


def figure_pngs(results: BenchResults, stat: str | None = None,
                value_range: tuple[float, float] | None = None) -> dict[str, bytes]:
    """{file name: PNG} of every figure (drawn once for both --plot and --report)."""
    return {name: png_bytes(fig) for name, fig in figures(results, stat, value_range)}


def write_plots(results: BenchResults, directory: str, stat: str | None = None,
                pngs: dict[str, bytes] | None = None) -> list[str]:
    """Write every figure into ``directory`` (created when missing) as PNG; returns the paths."""
    try:
        os.makedirs(directory, exist_ok=True)
    except OSError as e:
        raise SlamevalError(f"--plot: cannot create the folder: {e.strerror}", directory) from None
    paths = []
    for name, png in (pngs if pngs is not None else figure_pngs(results, stat)).items():
        p = os.path.join(directory, name)
        atomic_write(p, png)
        paths.append(p)
    return paths


def curve_figure(results: BenchResults, overall: list[Scores], limit: float) -> Figure:
    """The cumulative error curves F(e) of :class:`~slameval.runs.robustness.Scores` (one per
    algorithm, over all its runs) from 0 to ``limit`` m, with each AUC in the legend."""
    fig = _figure((6.5, 4.0))
    ax = fig.add_subplot()
    labels = {name: label or name for name, label in results.algorithms}
    for x, colour in zip(overall, _colours(len(overall))):
        ate = np.asarray(x.curve_ate, dtype=np.float64)
        e = np.concatenate([[0.0], ate[ate <= limit], [limit]])
        share = np.searchsorted(ate, e, side="right") / max(x.n_runs, 1)
        ax.step(e, share, where="post", color=colour,
                label=f"{figure_text(labels.get(x.algorithm, x.algorithm))} (AUC {x.auc:.3g})")
    ax.set_xlim(0.0, limit)
    ax.set_ylim(0.0, 1.02)
    ax.set_xlabel("ATE e [m]")
    ax.set_ylabel("share of runs with ATE <= e")
    ax.set_title("cumulative error curve (all sequences and trials)")
    ax.grid(alpha=0.3)
    if overall:
        ax.legend(fontsize=8)
    return fig


# --------------------------------------------------------------------------------------
# history trend


def trend_figure(rows: list[dict], metric: str) -> Figure:
    fig = _figure((7.5, 4.0))
    ax = fig.add_subplot()
    series: dict[tuple, list[dict]] = {}
    for r in rows:
        series.setdefault((r["algorithm"], r["sequence"], r["metric"]), []).append(r)
    entries = sorted({r["bench_id"] for r in rows})
    pos = {b: i for i, b in enumerate(entries)}
    colours = _colours(len(series))
    for (alg, seq, name), pts, c in zip(series.keys(), series.values(), colours):
        x = [pos[p["bench_id"]] for p in pts if p["mean"] is not None]
        y = [p["mean"] for p in pts if p["mean"] is not None]
        lo = [p["mean"] - p["min"] for p in pts if p["mean"] is not None]
        hi = [p["max"] - p["mean"] for p in pts if p["mean"] is not None]
        ax.errorbar(x, y, yerr=[lo, hi], marker="o", ms=4, capsize=2, color=c,
                    label=f"{figure_text(alg)} / {figure_text(seq)}: {figure_text(name)}")
        bad = [pos[p["bench_id"]] for p in pts if p["mean"] is None]
        if bad:
            ax.plot(bad, [0] * len(bad), "x", color=c)
    ax.set_xticks(range(len(entries)), [str(e) for e in entries])
    ax.set_xlabel("history entry")
    ax.set_ylabel(metric)
    ax.set_title(f"{metric} over the history (mean over trials, bars min..max; x: failed)")
    ax.grid(alpha=0.3)
    if len(series) <= 12:
        ax.legend(fontsize=8)
    return fig


def write_trend_plot(rows: list[dict], metric: str, path: str) -> None:
    ext = os.path.splitext(path)[1].lower()
    if ext not in (".png", ".svg", ".pdf"):
        raise SlamevalError("--plot: name the figure .png, .svg or .pdf", path)
    fig = trend_figure(rows, metric)
    buf = io.BytesIO()
    fig.savefig(buf, format=ext[1:], dpi=DPI)
    atomic_write(path, buf.getvalue())
