"""Benchmark tables: Markdown, CSV, LaTeX (booktabs) and JSON.

One table per metric: algorithms as rows, sequences as columns. A cell is, over the trials
of that (algorithm, sequence), the chosen value (``--stat``, default the metric's main one:
rmse, t_err_pct, trans_pct.mean) summarised by ``--cell``:

- ``rpg``: ``mean, median (min - max)`` as rpg_trajectory_evaluation prints it (a single
  trial: just the value);
- ``mean``, ``median``, ``min``, ``max``, ``std``: that statistic over the trials;
- ``pooled``: the statistic ``--stat`` of all trials' individual errors pooled (rmse, mean,
  median, std, min, max).

The best (lowest) cell of each column is bold. A cell whose runs all failed reads
``failed``; one where some failed adds ``(k/n ok)``; an algorithm not configured for a
sequence reads ``n/a``.
"""

from __future__ import annotations

import csv
import io

from slameval.core.errors import SlamevalError
from slameval.output.markup import csv_text, markdown_grid, md_text, tex_escape
from slameval.runs.metrics import STAT_KEYS, MetricSpec
from slameval.runs.results import BenchResults
from slameval.runs.runner import Summary

CELLS = ("rpg", "mean", "median", "min", "max", "std", "pooled")
FORMATS = ("md", "csv", "latex", "json")
EXTENSIONS = {".md": "md", ".markdown": "md", ".csv": "csv", ".tex": "latex", ".json": "json"}


def describe(spec: MetricSpec, results: BenchResults | None = None) -> str:
    """A short title of the metric and its options (alignments as actually used by its runs,
    which can differ per folder of an rpg tree)."""
    o = dict(spec.options)
    if results is not None and "align" in o:
        aligns = {r.options.get("align") for r in results.outcomes if r.metric == spec.name and r.ok}
        used = sorted(a for a in aligns if a is not None)
        if used:
            o["align"] = "/".join(used)
    return spec.metric.describe(o)


def default_stat(spec: MetricSpec, stat: str | None, cell: str = "rpg") -> str:
    """The value a table shows for ``spec``: ``stat`` when that metric has it, else its main
    one; for pooled cells a statistic of the pooled errors (rmse for ape/rpe, else mean)."""
    from slameval.runs.metrics import known_value

    if cell == "pooled":
        if stat in STAT_KEYS:
            return stat
        return spec.metric.pooled_stat
    if stat and known_value(spec, stat):
        return stat
    return spec.primary


def cell_value(summary: Summary | None, key: str, cell: str) -> float | None:
    """The number a cell sorts by (the mean for rpg cells)."""
    if summary is None or summary.n_ok == 0:
        return None
    if cell == "pooled":
        return None if summary.pooled is None else summary.pooled.get(key)
    t = summary.trials.get(key)
    if t is None:
        return None
    return t["mean" if cell == "rpg" else cell]


def fmt(v: float | None, digits: int = 4) -> str:
    if v is None:
        return "-"
    if v == 0:
        return "0"
    return f"{v:.{digits}g}"


def plus_minus(v: float | None, ci: tuple[float, float] | list[float] | None, digits: int = 4) -> str:
    """``v`` and, with an interval ``ci`` (lo, hi), its half-width (hi - lo) / 2 to two
    digits fewer: ``0.1234 ± 0.0051`` (LaTeX tables write the sign as ``$\\pm$``)."""
    if ci is None or v is None:
        return fmt(v, digits)
    return f"{fmt(v, digits)} ± {fmt((ci[1] - ci[0]) / 2.0, max(1, digits - 2))}"


def cell_text(summary: Summary | None, key: str, cell: str, digits: int, latex: bool = False) -> str:
    if summary is None:
        return "n/a"
    if summary.n_ok == 0:
        return "failed"
    t = summary.trials.get(key)
    if cell == "rpg" and t is not None and t["n"] > 1:
        dash = " -- " if latex else " - "
        m, md, lo, hi = (fmt(t[k], digits) for k in ("mean", "median", "min", "max"))
        text = f"{m}, {md} ({lo}{dash}{hi})"
    else:
        text = fmt(cell_value(summary, key, cell), digits)
    return text


def _grid(results: BenchResults, spec: MetricSpec, stat: str | None, cell: str, digits: int, latex: bool = False):
    """(key, header, rows [(label, [(text, is_best, partial)])])."""
    key = default_stat(spec, stat, cell)
    seqs = results.sequences
    best: dict[str, float] = {}
    cells: dict[tuple[str, str], Summary | None] = {}
    for alg, _ in results.algorithms:
        for seq, _ in seqs:
            s = results.summary(alg, seq, spec.name)
            cells[(alg, seq)] = s
            v = cell_value(s, key, cell)
            if v is not None and (seq not in best or v < best[seq]):
                best[seq] = v
    rows = []
    for alg, alg_label in results.algorithms:
        row = []
        for seq, _ in seqs:
            s = cells[(alg, seq)]
            v = cell_value(s, key, cell)
            text = cell_text(s, key, cell, digits, latex)
            partial = False
            if s is not None and 0 < s.n_ok < s.n_trials:
                partial = True
                text += f" ({s.n_ok}/{s.n_trials} ok)"
            row.append((text, v is not None and len([1 for a, _ in results.algorithms
                                                     if cell_value(cells[(a, seq)], key, cell) is not None]) > 1
                        and v == best.get(seq), partial))
        rows.append((alg_label or alg, row))
    return key, rows


def title_of(spec: MetricSpec, key: str, cell: str, results: BenchResults | None = None) -> str:
    unit = spec.unit(key) if cell != "pooled" else "" if key == "n" else spec.pooled_unit()
    how = {"rpg": "mean, median (min - max) over trials", "pooled": spec.metric.pooled}.get(cell, f"{cell} over trials")
    return f"{spec.name}: {describe(spec, results)}; {key}" + (f" [{unit}]" if unit else "") + f", {how}"


def markdown(results: BenchResults, stat: str | None = None, cell: str = "rpg", digits: int = 4) -> str:
    out = []
    if results.title:
        out.append(f"## {md_text(results.title)}\n")
    for spec in results.metrics:
        key, rows = _grid(results, spec, stat, cell, digits)
        grid = [["algorithm"] + [lab or name for name, lab in results.sequences]]
        for label, row in rows:
            grid.append([label] + [f"**{t}**" if b else t for t, b, _ in row])
        out.append(f"### {md_text(title_of(spec, key, cell, results))}\n\n{markdown_grid(grid)}\n")
    n = len(results.outcomes)
    out.append(f"{n} runs, {n - results.n_failed} ok, {results.n_failed} failed"
               + (f", in {results.seconds:.1f} s" if results.seconds else "") + ".")
    failed = [o for o in results.outcomes if not o.ok]
    if failed:
        grid = [["algorithm", "sequence", "trial", "metric", "why it failed"]]
        grid += [[o.algorithm, o.sequence, o.trial, o.metric, o.error or ""] for o in failed]
        out.append("\n### Failed runs\n\n" + markdown_grid(grid))
    return "\n".join(out) + "\n"


def latex(results: BenchResults, stat: str | None = None, cell: str = "rpg", digits: int = 4) -> str:
    """One booktabs table per metric (needs \\usepackage{booktabs}); nothing is compiled."""
    out = ["% slameval bench tables; needs \\usepackage{booktabs}"]
    for spec in results.metrics:
        key, rows = _grid(results, spec, stat, cell, digits, latex=True)
        cols = "l" + "c" * len(results.sequences)
        head = " & ".join(["Algorithm"] + [tex_escape(lab or name) for name, lab in results.sequences])
        body = []
        for label, row in rows:
            cells = []
            for text, is_best, _ in row:
                t = tex_escape(text).replace(r" -{}- ", " -- ")
                cells.append(rf"\textbf{{{t}}}" if is_best else t)
            body.append(" & ".join([tex_escape(label)] + cells) + r" \\")
        caption = tex_escape(title_of(spec, key, cell, results)).replace(" - max)", " -- max)")
        out += [r"\begin{table}[t]", r"\centering",
                rf"\caption{{{(tex_escape(results.title) + ': ') if results.title else ''}{caption}}}",
                rf"\label{{tab:{_label(spec.name)}}}",
                rf"\begin{{tabular}}{{{cols}}}", r"\toprule", head + r" \\", r"\midrule", *body,
                r"\bottomrule", r"\end{tabular}", r"\end{table}", ""]
    return "\n".join(out)


def to_csv(results: BenchResults, stat: str | None = None, cell: str = "rpg", digits: int = 4) -> str:
    """Long format: one row per (metric, algorithm, sequence) with the trial statistics of
    the shown value, the pooled statistics and whether the cell is the column's best. Text
    cells that a spreadsheet would take for a formula get a leading ``'``; numbers stay."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["metric", "kind", "algorithm", "sequence", "value", "n_trials", "n_ok", "mean", "median", "min",
                "max", "std", "pooled_rmse", "pooled_mean", "pooled_median", "pooled_n", "best", "failures"])
    for spec in results.metrics:
        key, rows = _grid(results, spec, stat, cell, digits)
        for (alg, _), (_, row) in zip(results.algorithms, rows):
            for (seq, _), (_, is_best, _) in zip(results.sequences, row):
                s = results.summary(alg, seq, spec.name)
                if s is None:
                    continue
                t = s.trials.get(key) or {}
                p = s.pooled or {}
                fails = "; ".join(f"{f['trial']}: {f['error']}" for f in s.failures)
                w.writerow([csv_text(x) for x in (spec.name, spec.kind, alg, seq, key)] + [s.n_trials, s.n_ok] +
                           [_num(t.get(k)) for k in ("mean", "median", "min", "max", "std")] +
                           [_num(p.get(k)) for k in ("rmse", "mean", "median", "n")] +
                           [int(is_best), csv_text(fails)])
    return buf.getvalue()


def _num(v) -> str:
    return "" if v is None else repr(v) if isinstance(v, float) else str(v)


MAX_DIGITS = 17  # a float64 never needs more significant digits


def check_digits(digits: int, what: str = "digits") -> None:
    """Significant digits of the tables: 1..17; SlamevalError naming ``what`` otherwise."""
    if isinstance(digits, bool) or not isinstance(digits, int) or not 1 <= digits <= MAX_DIGITS:
        raise SlamevalError(f"{what} must be 1..{MAX_DIGITS} (significant digits), got {digits!r}")


def render(results: BenchResults, fmt_name: str, stat: str | None = None, cell: str = "rpg", digits: int = 4) -> str:
    check_digits(digits)
    if fmt_name == "md":
        return markdown(results, stat, cell, digits)
    if fmt_name == "csv":
        return to_csv(results, stat, cell, digits)
    if fmt_name == "latex":
        return latex(results, stat, cell, digits)
    if fmt_name == "json":
        return results.dumps()
    raise ValueError(fmt_name)


def _label(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-:." else "-" for c in name)
