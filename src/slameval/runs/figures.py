"""Benchmark figures (``--plot DIR``) and the benchmark's HTML report (``--report FILE.html``).

Figures, per metric: one box plot per sequence with a box per algorithm (the individual
errors of all its trials pooled; whiskers at 1.5 IQR, outliers not drawn), and an overview:
for every sequence and algorithm the mean over trials of the table's value with the trials'
min..max as error bar. matplotlib is imported only here, without pyplot (no global state).
"""

from __future__ import annotations

import base64
import hashlib
import io
import os
import time
from typing import TYPE_CHECKING, Any

import numpy as np

from slameval.core.errors import SlamevalError
from slameval.formats.write import atomic_write, safe_filename
from slameval.output.markup import esc, figure_text, html_table, page
from slameval.runs.results import BenchResults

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


def _png(fig: Figure) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, metadata={"Software": "slameval"})
    return buf.getvalue()


def _box_png(metric: str, sequence: str) -> str:
    """The box plot's file name: the safe names of the metric and the sequence, and where that
    loses characters (``a b``, ``a/b`` and ``a_b`` are all ``a_b``) 6 hex digits of the sha256 of
    the names as given, so that sequences whose names differ never share a file."""
    name = f"{safe_filename(metric)}_{safe_filename(sequence)}"
    if name != f"{metric}_{sequence}":
        name += "-" + hashlib.sha256(f"{metric}\0{sequence}".encode()).hexdigest()[:6]
    return f"{name}_box.png"


def _overview_png(metric: str) -> str:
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
    from slameval.output.view import box_summary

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
        rest = {k: v for k, v in spec.options.items() if k != "delta"}
        groups.setdefault(repr(sorted(rest.items())), []).append(spec.name)
    delta = {spec.name: float(spec.options.get("delta", 0.0)) for spec in results.metrics}
    return [sorted(names, key=lambda n: delta[n]) for names in groups.values()
            if len({delta[n] for n in names}) > 1]


def _delta_box_png(metrics: list[str], sequence: str) -> str:
    return _box_png("_".join(metrics), sequence).replace("_box.png", "_by_delta_box.png")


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
    ax.set_xticks(range(len(specs)), [f"{float(s.options['delta']):g} {s.options.get('delta_unit', '')}".strip()
                                      for s in specs])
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
    from slameval.runs.tables import default_stat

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
        out.append((_overview_png(spec.name), overview_figure(results, spec.name, stat)))
        scale = value_range or box_range(results, [spec.name])
        for seq, _ in results.sequences:
            out.append((_box_png(spec.name, seq), box_figure(results, spec.name, seq, scale)))
    for metrics in delta_groups(results):
        scale = value_range or box_range(results, metrics)
        for seq, _ in results.sequences:
            out.append((_delta_box_png(metrics, seq), delta_box_figure(results, metrics, seq, scale)))
    return out


def figure_pngs(results: BenchResults, stat: str | None = None,
                value_range: tuple[float, float] | None = None) -> dict[str, bytes]:
    """{file name: PNG} of every figure (drawn once for both --plot and --report)."""
    return {name: _png(fig) for name, fig in figures(results, stat, value_range)}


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


# --------------------------------------------------------------------------------------
# HTML

CSS = """
body{font:14px/1.45 system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:2em auto;max-width:1200px;
padding:0 1em;color:#222}
h1{font-size:1.6em}h2{font-size:1.25em;margin-top:2em;border-bottom:1px solid #ddd}h3{font-size:1.05em}
table{border-collapse:collapse;margin:.6em 0 1.2em}th,td{padding:.25em .7em;border-bottom:1px solid #e3e3e3;
text-align:right}th:first-child,td:first-child{text-align:left}thead th{border-bottom:2px solid #999}
td.best{font-weight:700}td.failed,.bad{color:#b00020;font-weight:600}td.partial{color:#a65e00}
.meta{color:#555}img{max-width:100%;height:auto;border:1px solid #eee;margin:.3em 0}
code{background:#f4f4f4;padding:0 .25em}table.text td,table.text th{text-align:left}
"""


def _img(fig: Figure | bytes, alt: str) -> str:
    png = fig if isinstance(fig, bytes) else _png(fig)
    return f'<img alt="{esc(alt)}" src="data:image/png;base64,{base64.b64encode(png).decode()}">'


CSP = "default-src 'none'; img-src data:; style-src 'unsafe-inline'"


def _page(title: str, body: list[str]) -> str:
    return page(title, ["\n".join(body)], csp=CSP, css=CSS, sep="", viewport="width=device-width,initial-scale=1")


def bench_report_html(results: BenchResults, stat: str | None = None, cell: str = "rpg", digits: int = 4,
                      argv: list[str] | None = None, pngs: dict[str, bytes] | None = None) -> str:
    from slameval.runs.tables import grid_notes, metric_grid, title_of
    from slameval.version import __version__

    title = results.title or "slameval benchmark"
    n = len(results.outcomes)
    meta = [f"slameval {__version__}", time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(results.created)),
            f"{n} runs, {n - results.n_failed} ok, {results.n_failed} failed"]
    if results.config:
        meta.append(f"config {results.config}")
    if results.labels:
        meta.append("labels " + ", ".join(f"{k}={v}" for k, v in results.labels.items()))
    if results.bench_id is not None:
        meta.append(f"history entry {results.bench_id}")
    body = [f"<h1>{esc(title)}</h1>", f"<p class=\"meta\">{esc(' · '.join(meta))}</p>"]
    if argv:
        body.append(f"<p class=\"meta\"><code>slameval {esc(' '.join(argv))}</code></p>")
    if results.checks:
        bad = results.failed_checks
        body.append("<h2>Regression gates</h2>")
        body.append(f"<p class=\"{'bad' if bad else ''}\">{len(results.checks) - len(bad)} of "
                    f"{len(results.checks)} checks passed</p>")
        if bad:
            body.append(html_table(["gate", "metric", "algorithm", "sequence", "trial", "why"],
                                    [[(c.gate.text, ""), (c.metric, ""), (c.algorithm, ""), (c.sequence, ""),
                                      (c.trial, ""), (c.message, "failed")] for c in bad], "text"))
    for spec in results.metrics:
        key, rows = metric_grid(results, spec, stat, cell, digits)
        body.append(f"<h2>{esc(spec.name)}</h2><h3>{esc(title_of(spec, key, cell, results))}</h3>")
        hrows = []
        for label, row in rows:
            cells = [(label, "")]
            for c in row:
                cls = ("failed" if c.text == "failed" else "best" if c.best else "partial" if c.partial else
                       "" if c.comparable else "partial")
                cells.append((c.marked(), cls))
            hrows.append(cells)
        body.append(html_table(["algorithm"] + [lab or name for name, lab in results.sequences], hrows))
        body += [f'<p class="meta">{esc(n)}</p>' for n in grid_notes(results, rows)]
        pngs = pngs if pngs is not None else {}
        over = pngs.get(_overview_png(spec.name)) or overview_figure(results, spec.name, stat)
        body.append(_img(over, f"{spec.name} overview"))
        for seq, _ in results.sequences:
            box = pngs.get(_box_png(spec.name, seq)) or box_figure(results, spec.name, seq)
            body.append(_img(box, f"{spec.name} on {seq}"))
    for metrics in delta_groups(results):  # rpe metrics that differ in their delta, grouped by it
        body.append(f"<h2>{esc(', '.join(metrics))} by delta</h2>")
        for seq, _ in results.sequences:
            box = (pngs or {}).get(_delta_box_png(metrics, seq)) or delta_box_figure(results, metrics, seq)
            body.append(_img(box, f"{', '.join(metrics)} by delta on {seq}"))
    body += robustness_section(results, digits)
    failed = [o for o in results.outcomes if not o.ok]
    if failed:
        body.append("<h2>Failed runs</h2>")
        body.append(html_table(["algorithm", "sequence", "trial", "metric", "why it failed"],
                                [[(o.algorithm, ""), (o.sequence, ""), (o.trial, ""), (o.metric, ""),
                                  (o.error or "", "failed")] for o in failed], "text"))
    return _page(title, body)


def robustness_section(results: BenchResults, digits: int = 4) -> list[str]:
    """The report's robustness section (the config's ``robustness:`` key; nothing without it):
    per ATE metric the table of :func:`slameval.runs.tables.robustness_grid`, how it is
    computed, and the cumulative error curve of each algorithm over all its runs."""
    from slameval.runs.robustness import describe
    from slameval.runs.tables import robustness_grid, robustness_title

    options = results.robustness
    if options is None:
        return []
    body = []
    for name, scores in results.robustness_scores().items():
        head, *rows = robustness_grid(results, scores, options, digits)
        body.append(f"<h2>{esc(name)}: robustness</h2><h3>{esc(robustness_title(name))}</h3>")
        body.append(html_table(head, [[(c, "") for c in row] for row in rows]))
        body.append(f'<p class="meta">{esc(describe(options))}.</p>')
        body.append(_img(curve_figure(results, [x for x in scores if x.sequence is None], options.auc_limit),
                         f"{name} cumulative error curve"))
    return body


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


def write_bench_report(results: BenchResults, path: str, **kw: Any) -> None:
    atomic_write(path, bench_report_html(results, **kw))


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


def trend_report_html(rows: list[dict], metric: str, table_rows: list[list[str]]) -> str:
    header, body_rows = table_rows[0], table_rows[1:]
    body = [f"<h1>slameval history: {esc(metric)}</h1>",
            f"<p class=\"meta\">{len({r['bench_id'] for r in rows})} entries, {len(rows)} points</p>",
            "<section><h2>Trend</h2>", _img(trend_figure(rows, metric), "trend") if rows else "<p>no data</p>",
            html_table(header, [[(c, "failed" if c == "failed" else "") for c in r] for r in body_rows], "text"),
            "</section>"]
    return _page(f"slameval history {metric}", body)
