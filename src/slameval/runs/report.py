"""What the pages of ``bench --report`` and ``history --report`` show, as blocks of a
:class:`~slameval.output.plain_page.PlainPage` (which renders them as HTML): the benchmark's
meta line and command, its regression gates, per metric the table of :mod:`slameval.runs.bench_tables`
with its overview and box plots (:mod:`slameval.runs.figures`), the rpe metrics grouped by
delta, the robustness scores and the failed runs; the history's trend figure and table."""

from __future__ import annotations

import time
from typing import Any

from slameval.formats.output_paths import atomic_write
from slameval.output.plain_page import Block, Figure, Heading, Note, PlainPage, Section, Table
from slameval.runs.bench_results import BenchResults
from slameval.runs.bench_tables import grid_notes, metric_grid, robustness_grid, robustness_title, title_of
from slameval.runs.figures import (
    box_figure,
    box_png_name,
    curve_figure,
    delta_box_figure,
    delta_box_png_name,
    delta_groups,
    overview_figure,
    overview_png_name,
    png_bytes,
    trend_figure,
)
from slameval.runs.robustness import describe
from slameval.version import __version__


def bench_page(results: BenchResults, stat: str | None = None, cell: str = "rpg", digits: int = 4,
               argv: list[str] | None = None, pngs: dict[str, bytes] | None = None) -> PlainPage:
    """The benchmark's report page; ``pngs`` the figures already drawn ({file name: PNG},
    :func:`~slameval.runs.figures.figure_pngs`), the others are drawn here."""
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
    body: list[Block] = [Heading(title, 1), Note(" · ".join(meta))]
    if argv:
        body.append(Note(f"slameval {' '.join(argv)}", code=True))
    if results.checks:
        bad = results.failed_checks
        body.append(Heading("Regression gates"))
        body.append(Note(f"{len(results.checks) - len(bad)} of {len(results.checks)} checks passed",
                         "bad" if bad else ""))
        if bad:
            body.append(Table(["gate", "metric", "algorithm", "sequence", "trial", "why"],
                              [[(c.gate.text, ""), (c.metric, ""), (c.algorithm, ""), (c.sequence, ""),
                                (c.trial, ""), (c.message, "failed")] for c in bad], "text"))
    drawn = pngs if pngs is not None else {}
    for spec in results.metrics:
        key, rows = metric_grid(results, spec, stat, cell, digits)
        body += [Heading(spec.name), Heading(title_of(spec, key, cell, results), 3)]
        hrows = []
        for label, row in rows:
            cells: list[tuple[object, str]] = [(label, "")]
            for c in row:
                cls = ("failed" if c.text == "failed" else "best" if c.best else "partial" if c.partial else
                       "" if c.comparable else "partial")
                cells.append((c.marked(), cls))
            hrows.append(cells)
        body.append(Table(["algorithm"] + [lab or name for name, lab in results.sequences], hrows))
        body += [Note(note) for note in grid_notes(results, rows)]
        over = drawn.get(overview_png_name(spec.name)) or png_bytes(overview_figure(results, spec.name, stat))
        body.append(Figure(over, f"{spec.name} overview"))
        for seq, _ in results.sequences:
            box = drawn.get(box_png_name(spec.name, seq)) or png_bytes(box_figure(results, spec.name, seq))
            body.append(Figure(box, f"{spec.name} on {seq}"))
    for metrics in delta_groups(results):  # rpe metrics that differ in their delta, grouped by it
        body.append(Heading(f"{', '.join(metrics)} by delta"))
        for seq, _ in results.sequences:
            box = (drawn.get(delta_box_png_name(metrics, seq))
                   or png_bytes(delta_box_figure(results, metrics, seq)))
            body.append(Figure(box, f"{', '.join(metrics)} by delta on {seq}"))
    body += robustness_blocks(results, digits)
    failed = [o for o in results.outcomes if not o.ok]
    if failed:
        body.append(Heading("Failed runs"))
        body.append(Table(["algorithm", "sequence", "trial", "metric", "why it failed"],
                          [[(o.algorithm, ""), (o.sequence, ""), (o.trial, ""), (o.metric, ""),
                            (o.error or "", "failed")] for o in failed], "text"))
    return PlainPage(title, body)


def robustness_blocks(results: BenchResults, digits: int = 4) -> list[Block]:
    """The report's robustness section (the config's ``robustness:`` key; nothing without it):
    per ATE metric the table of :func:`slameval.runs.bench_tables.robustness_grid`, how it is
    computed, and the cumulative error curve of each algorithm over all its runs."""
    options = results.robustness
    if options is None:
        return []
    body: list[Block] = []
    for name, scores in results.robustness_scores().items():
        head, *rows = robustness_grid(results, scores, options, digits)
        body += [Heading(f"{name}: robustness"), Heading(robustness_title(name), 3)]
        body.append(Table(head, [[(c, "") for c in row] for row in rows]))
        body.append(Note(f"{describe(options)}."))
        curve = curve_figure(results, [x for x in scores if x.sequence is None], options.auc_limit)
        body.append(Figure(png_bytes(curve), f"{name} cumulative error curve"))
    return body


def write_bench_report(results: BenchResults, path: str, **kw: Any) -> None:
    """Write the benchmark's report page (:func:`bench_page`, ``kw`` its options) to ``path`` atomically."""
    atomic_write(path, bench_page(results, **kw).html())


def trend_page(rows: list[dict], metric: str, table_rows: list[list[str]]) -> PlainPage:
    """The history's report page of ``metric``: the trend figure of the history's ``rows``
    and the table ``table_rows`` (its first row the header)."""
    header, body_rows = table_rows[0], table_rows[1:]
    trend: Block = Figure(png_bytes(trend_figure(rows, metric)), "trend") if rows else Note("no data", None)
    body: list[Block] = [
        Heading(f"slameval history: {metric}", 1),
        Note(f"{len({r['bench_id'] for r in rows})} entries, {len(rows)} points"),
        Section([Heading("Trend"), trend,
                 Table(header, [[(c, "failed" if c == "failed" else "") for c in r] for r in body_rows], "text")]),
    ]
    return PlainPage(f"slameval history {metric}", body)
