"""The table of saved results (``slameval table``, evo_res's job) and its figure.

One row per result file, in the order given: ``label, metric, errors`` (what was measured and
how: the metric's description of the file's evaluation options), ``unit, rmse, mean, median,
std, min, max, n`` (the statistics of the file's individual errors: per pose for ape,
per pair for rpe, per segment t_err in % for kitti, per sub-trajectory trans_pct for rel), then
``rmse_ci`` (when a result has the RMSE's interval), ``coverage_pct`` (when a result knows its
coverage), ``warnings`` (how many the result carries; listed below the Markdown table) and
``reference`` (its file name).

With robustness options (``slameval table --robustness`` or any of its threshold flags, see
:mod:`slameval.runs.robustness`), each ape result of relation trans (one trial: a saved result
is a run that finished) also gets ``success_ate_T`` (1 when it covers at least
``success_min_coverage`` % and its rmse is at most T m, else 0) and ``score_points``, and below
the table the scores over all those results: success rates, points and the AUC of their
cumulative error curve. Without them the table is unchanged.
"""

from __future__ import annotations

import csv
import io
import json
import os
from typing import TYPE_CHECKING, Any

import numpy as np

from slameval.core.errors import SlamevalError
from slameval.metrics.registry import METRICS
from slameval.output.markup import csv_text, figure_text, markdown_grid, md_text, tex_escape
from slameval.runs.bench_tables import check_digits, csv_number, fmt
from slameval.runs.robustness import (
    RobustnessOptions,
    Scores,
    band_points,
    counted_runs,
    describe,
    run_successes,
    scores_of,
    success_header,
    tex_signs,
)
from slameval.runs.saved_results import SavedResult

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

FORMATS = ("md", "csv", "latex", "json")
STAT_COLUMNS = ("rmse", "mean", "median", "std", "min", "max", "n")


def labels_of(results: list[SavedResult], labels: list[str]) -> list[str]:
    """The row labels: ``labels`` (one per result, else SlamevalError) or each file's own
    label, followed by the file's name where two rows of one metric would read the same."""
    if labels:
        if len(labels) != len(results):
            raise SlamevalError(f"--label given {len(labels)} times for {len(results)} results: give one per result, "
                                "in order, or none")
        return list(labels)
    own = [(r.label, r.kind) for r in results]
    return [f"{r.label} ({os.path.basename(r.path)})" if own.count(key) > 1 else r.label
            for key, r in zip(own, results)]


def _setup(r: SavedResult) -> str:
    """What the result measured and how: its kind's description of its evaluation options
    (:attr:`MetricKind.describe <slameval.metrics.registry.MetricKind>` of
    :attr:`SavedResult.options`: relation, alignment, window, robust kernel...)."""
    return METRICS[r.kind].describe(r.options)


def is_ate_result(r: SavedResult) -> bool:
    """Whether ``r`` is an ATE in metres: an ape result of relation trans."""
    return r.kind == "ape" and r.options.get("relation", "trans") == "trans"


def robustness_scores(results: list[SavedResult], options: RobustnessOptions) -> tuple[np.ndarray, np.ndarray, Scores]:
    """(success per ATE result and threshold (n, thresholds) 0/1, points per ATE result, the
    scores over all ATE results) of the saved results, each one finished trial."""
    ate_results = [r for r in results if is_ate_result(r)]
    ate = np.array([float(r.stats.get("rmse", np.nan)) for r in ate_results], dtype=np.float64)
    coverage = np.array([np.nan if r.coverage_pct is None else r.coverage_pct for r in ate_results], dtype=np.float64)
    finished = np.ones(ate.size, dtype=bool)
    counted = counted_runs(finished, coverage, options.success_min_coverage)
    success = run_successes(ate, counted, options.success_ate)
    points = band_points(ate, counted, options.score_bands, options.score_points)
    return success.astype(np.float64), points, scores_of("all", None, ate, coverage, finished, options)


def table_rows(results: list[SavedResult], labels: list[str],
               robustness: RobustnessOptions | None = None) -> list[dict[str, Any]]:
    """One dict per result: the table's columns with their exact values, plus ``file`` and
    the ``warnings`` themselves (``n_warnings`` their count); with ``robustness`` each ATE
    result's ``success_ate_T`` (1.0 or 0.0) and ``score_points`` (None for other results)."""
    if robustness is not None:
        success, points, _ = robustness_scores(results, robustness)
        columns = [success_header(t) for t in robustness.success_ate]
        ate_index = np.cumsum([is_ate_result(r) for r in results]) - 1
    rows = []
    for r, label in zip(results, labels_of(results, labels)):
        ref = r.ref_path
        rows.append({
            "label": label, "metric": r.kind, "errors": _setup(r), "unit": r.unit,
            **{k: r.stats.get(k) for k in STAT_COLUMNS},
            "rmse_ci": list(r.rmse_ci) if r.rmse_ci is not None else None,
            "coverage_pct": r.coverage_pct,
            "n_warnings": len(r.warnings), "warnings": r.warnings,
            "reference": os.path.basename(ref) if ref else None, "file": r.path,
        })
        if robustness is not None:
            i = int(ate_index[len(rows) - 1])
            scored = is_ate_result(r)
            rows[-1].update({c: float(success[i, k]) if scored else None for k, c in enumerate(columns)})
            rows[-1]["score_points"] = float(points[i]) if scored else None
    return rows


def _columns(rows: list[dict[str, Any]]) -> list[str]:
    cols = ["label", "metric", "errors", "unit", *STAT_COLUMNS]
    if any(r["rmse_ci"] is not None for r in rows):
        cols.insert(cols.index("rmse") + 1, "rmse_ci")
    if any(r["coverage_pct"] is not None for r in rows):
        cols.append("coverage_pct")
    robust = [k for k in (rows[0] if rows else {}) if k.startswith("success_ate_") or k == "score_points"]
    return cols + robust + ["warnings", "reference"]


def robustness_note(overall: Scores, options: RobustnessOptions, digits: int) -> str:
    """The line below the table: the scores over all ATE results."""
    rates = ", ".join(f"success ≤ {t:g} m {fmt(v, digits)}" for t, v in zip(options.success_ate, overall.success))
    return (f"robustness over the {overall.n_runs} ape results ({overall.n_counted} counted): {rates}; points "
            f"{fmt(overall.points, digits)}; AUC ≤ {options.auc_limit:g} m {fmt(overall.auc, digits)}. "
            f"{describe(options)}.")


def _text(row: dict[str, Any], col: str, digits: int) -> str:
    v = row["n_warnings"] if col == "warnings" else row[col]
    if col == "rmse_ci":
        return "-" if v is None else f"{fmt(v[0], digits)} .. {fmt(v[1], digits)}"
    if col == "warnings":
        return str(v) if v else ""
    if v is None:
        return "-"
    if isinstance(v, float):
        return fmt(v, digits)
    return str(v)


def markdown(rows: list[dict[str, Any]], digits: int = 4, note: str = "") -> str:
    """The Markdown table, the ``note`` (the robustness over all results) and each result's warnings."""
    cols = _columns(rows)
    grid = [cols] + [[_text(r, c, digits) for c in cols] for r in rows]
    out = [markdown_grid(grid)]
    if note:
        out.append("\n" + md_text(note))
    notes = [f"- {md_text(r['label'])}: {md_text(w.get('code', 'warning'))}: {md_text(w.get('message', ''))}"
             for r in rows for w in r["warnings"]]
    if notes:
        out.append("\nwarnings:\n" + "\n".join(notes))
    return "\n".join(out) + "\n"


def to_csv(rows: list[dict[str, Any]]) -> str:
    """Every column with exact numbers (``rmse_ci`` as ``rmse_ci_lo`` and ``rmse_ci_hi``);
    text cells that a spreadsheet would take for a formula get a leading ``'``."""
    cols = _columns(rows)
    head = [c for col in cols for c in (("rmse_ci_lo", "rmse_ci_hi") if col == "rmse_ci" else
                                        ("n_warnings",) if col == "warnings" else (col,))]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(head)
    for r in rows:
        cells = []
        for c in head:
            if c in ("rmse_ci_lo", "rmse_ci_hi"):
                ci = r["rmse_ci"]
                cells.append("" if ci is None else csv_number(ci[c == "rmse_ci_hi"]))
            elif isinstance(r[c], str):
                cells.append(csv_text(r[c]))
            else:
                cells.append(csv_number(r[c]))
        w.writerow(cells)
    return buf.getvalue()


def latex(rows: list[dict[str, Any]], digits: int = 4, note: str = "") -> str:
    """A booktabs table (needs \\usepackage{booktabs}), captioned with the ``note`` when given;
    nothing is compiled."""
    cols = [c for c in _columns(rows) if c != "reference"]
    body = [" & ".join(tex_escape(_text(r, c, digits)) for c in cols) + r" \\" for r in rows]
    caption = [rf"\caption{{{tex_signs(tex_escape(note))}}}"] if note else []
    return "\n".join(["% slameval table; needs \\usepackage{booktabs}", r"\begin{table}[t]", r"\centering", *caption,
                      rf"\begin{{tabular}}{{{'l' * 4 + 'r' * (len(cols) - 4)}}}", r"\toprule",
                      " & ".join(tex_escape(c) for c in cols) + r" \\", r"\midrule", *body, r"\bottomrule",
                      r"\end{tabular}", r"\end{table}", ""])


def render(results: list[SavedResult], fmt_name: str, labels: list[str] | None = None, digits: int = 4,
           robustness: RobustnessOptions | None = None) -> str:
    """The table of ``results`` as ``fmt_name`` (md, csv, latex or json), with the robustness
    scores of :mod:`slameval.runs.robustness` when ``robustness`` is given (CSV: the per-result
    columns only; JSON: also ``robustness`` with the options and the scores over all results)."""
    check_digits(digits, "--digits")
    rows = table_rows(results, labels or [], robustness)
    overall = None if robustness is None else robustness_scores(results, robustness)[2]
    note = "" if overall is None or robustness is None else robustness_note(overall, robustness, digits)
    if fmt_name == "md":
        return markdown(rows, digits, note)
    if fmt_name == "csv":
        return to_csv(rows)
    if fmt_name == "latex":
        return latex(rows, digits, note)
    if fmt_name == "json":
        extra = {} if overall is None or robustness is None else {
            "robustness": {"options": robustness.to_dict(), "all": overall.to_dict()}}
        return json.dumps({"results": rows, **extra}, indent=1, allow_nan=False) + "\n"
    raise ValueError(fmt_name)


# --------------------------------------------------------------------------- the figure


SEGMENT_KINDS = ("kitti", "rel")  # errors of overlapping segments: drawn as dots at each segment's start


def curve(r: SavedResult) -> tuple[np.ndarray, np.ndarray, str]:
    """(x, y, x label) of a result's errors over time, decimated for display: seconds since its
    first stamp (else kitti's segment start frame, else the error's index), in x order. For ape
    and rpe a NaN marks each gap in the stamps (:func:`slameval.output.view.gap_starts`), so a
    line is not drawn across it; kitti and rel errors (segments of several lengths starting at
    one pose) are drawn as dots, each at its segment's start."""
    from slameval.output.view import breaks_of, decimate_indices, keep_run_ends, run_labels, with_breaks

    first_frame = r.raw["errors"].get("columns", {}).get("first_frame")
    if r.stamps_ns is not None and len(r.stamps_ns):
        order = np.argsort(r.stamps_ns, kind="stable")
        stamps = r.stamps_ns[order]
        x, label = (stamps - stamps[0]) / 1e9, "time since the first pose (s)"
    elif isinstance(first_frame, list) and len(first_frame) == len(r.errors):
        stamps = None
        frames = np.asarray(first_frame, dtype=np.float64)
        order = np.argsort(frames, kind="stable")
        x, label = frames[order], "segment start frame"
    else:
        stamps = None
        order = np.arange(len(r.errors))
        x, label = order.astype(np.float64), "index"
    y = r.errors[order]
    if r.kind in SEGMENT_KINDS:
        return x, y, label
    runs = run_labels(stamps, len(y))
    idx = keep_run_ends(decimate_indices(y), runs)
    breaks = breaks_of(idx, runs)
    return with_breaks(x[idx], breaks), with_breaks(y[idx], breaks), label


def table_figure(results: list[SavedResult], labels: list[str]) -> Figure:
    """One row of panels per error unit: the errors over time (or index), their box plots
    side by side, and their histograms."""
    from slameval.output.box_panels import bxp_stats
    from slameval.output.figures import require_matplotlib
    from slameval.output.view import histogram_edges

    Figure = require_matplotlib()
    names = [figure_text(name) for name in labels_of(results, labels)]
    units: dict[tuple[str, str], list[int]] = {}
    for i, r in enumerate(results):
        units.setdefault((r.kind, r.unit), []).append(i)
    fig = Figure(figsize=(15.0, 4.2 * len(units)), layout="constrained")
    grid = fig.add_gridspec(len(units), 3, width_ratios=(1.6, 1, 1))
    for row, ((kind, unit), members) in enumerate(units.items()):
        curves: Axes = fig.add_subplot(grid[row, 0])
        boxes: Axes = fig.add_subplot(grid[row, 1])
        hist: Axes = fig.add_subplot(grid[row, 2])
        ylabel = f"{kind} error" + (f" ({figure_text(unit)})" if unit else "")
        drawn = [i for i in members if len(results[i].errors)]
        xlabel = "index"
        for i in drawn:
            cx, cy, xlabel = curve(results[i])
            style = {"linestyle": "none", "marker": ".", "markersize": 3} if kind in SEGMENT_KINDS else \
                {"linewidth": 0.9}
            curves.plot(cx, cy, color=f"C{i % 10}", label=names[i], **style)
        curves.set_xlabel(xlabel)
        curves.set_ylabel(ylabel)
        curves.set_title(f"{kind} error over {xlabel.split(' (')[0]}", fontsize=10)
        curves.grid(True, linewidth=0.4, alpha=0.5)
        if drawn:
            curves.legend(fontsize=8)
        stats = [(i, b) for i in drawn if (b := bxp_stats(results[i].errors, names[i])) is not None]
        if stats:
            bp = boxes.bxp([s for _, s in stats], widths=0.6, patch_artist=True,
                           flierprops={"markersize": 2, "alpha": 0.5})
            for (i, _), patch in zip(stats, bp["boxes"]):
                patch.set_facecolor(f"C{i % 10}")
                patch.set_alpha(0.6)
            if len(stats) > 3:
                boxes.tick_params(axis="x", labelrotation=30)
        boxes.set_ylabel(ylabel)
        boxes.set_title(f"{kind} error distribution", fontsize=10)
        boxes.grid(True, axis="y", linewidth=0.4, alpha=0.5)
        if drawn:
            edges = histogram_edges(np.concatenate([results[i].errors for i in drawn]))
            for i in drawn:
                counts, _ = np.histogram(results[i].errors, bins=edges)
                hist.stairs(counts, edges, color=f"C{i % 10}", label=names[i], fill=len(drawn) == 1, alpha=0.8)
            hist.legend(fontsize=8)
        hist.set_xlabel(ylabel)
        hist.set_ylabel("count")
        hist.set_title(f"{kind} error histogram", fontsize=10)
    return fig


def write_table_figure(results: list[SavedResult], labels: list[str], path: str) -> None:
    """:func:`table_figure` into ``path`` (.png, .pdf or .svg), written atomically
    (:func:`slameval.output.figures.write_figure`)."""
    from slameval.output.figures import write_figure

    write_figure(path, lambda: table_figure(results, labels))
