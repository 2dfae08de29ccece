"""Benchmark tables: Markdown, CSV, LaTeX (booktabs) and JSON.

One table per metric: algorithms as rows, sequences as columns. A cell is, over the trials
of that (algorithm, sequence), the chosen value (``--stat``, default the metric's main one:
rmse, t_err_pct, trans_pct.mean) summarised by ``--cell``:

- ``rpg``: ``mean, median (min - max)`` as rpg_trajectory_evaluation prints it (a single
  trial: just the value);
- ``mean``, ``median``, ``min``, ``max``, ``std``: that statistic over the trials;
- ``pooled``: the statistic ``--stat`` of all trials' individual errors pooled (rmse, mean,
  median, std, min, max).

The best cell of each column is bold: the lowest error, the mean NEES nearest 3, the highest
coverage. A cell whose runs all failed reads
``failed``; one where some failed adds ``(k/n ok)``; an algorithm not configured for a
sequence reads ``n/a``.

With the config's ``robustness:`` key (:mod:`slameval.runs.robustness`), each ATE metric (ape,
relation trans) also gets a robustness table: per algorithm x sequence and per algorithm over
all its sequences, the success rate at each threshold, the threshold score and the AUC of the
cumulative error curve (the CSV gains those columns; JSON a ``robustness`` object). Without
it the tables are unchanged.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass

from slameval.core.coverage import COMPARABLE_POINTS, is_comparable
from slameval.core.errors import SlamevalError
from slameval.output.markup import csv_text, markdown_grid, md_text, tex_escape
from slameval.runs.bench_results import BenchResults
from slameval.runs.metric_specs import STAT_KEYS, MetricSpec
from slameval.runs.robustness import RobustnessOptions, Scores, success_header, tex_signs
from slameval.runs.robustness import describe as describe_robustness
from slameval.runs.trials import Summary

CELLS = ("rpg", "mean", "median", "min", "max", "std", "pooled")
FORMATS = ("md", "csv", "latex", "json")
EXTENSIONS = {".md": "md", ".markdown": "md", ".csv": "csv", ".tex": "latex", ".json": "json"}


def describe(spec: MetricSpec, results: BenchResults | None = None) -> str:
    """A short title of the metric and its options (alignments as actually used by its runs,
    which can differ per folder of an rpg tree)."""
    o = dict(spec.options_json)
    if results is not None and "align" in o:
        aligns = {a["method"] for r in results.outcomes if r.metric == spec.name and r.ok
                  and isinstance(a := r.options.get("align"), dict)}
        if aligns:
            o["align"] = {**o["align"], "method": "/".join(sorted(aligns))}
    return spec.metric.describe(o)


def default_stat(spec: MetricSpec, stat: str | None, cell: str = "rpg") -> str:
    """The value a table shows for ``spec``: ``stat`` when that metric has it, else its main
    one; for pooled cells a statistic of the pooled errors (rmse for ape/rpe, else mean)."""
    if cell == "pooled":
        if stat in STAT_KEYS:
            return stat
        return spec.metric.pooled_stat
    if stat and spec.metric.knows(stat):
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
        text = plus_minus(cell_value(summary, key, cell), interval_of(summary, key) if cell != "pooled" else None,
                          digits)
    return text


def interval_of(summary: Summary | None, key: str) -> tuple[float, float] | None:
    """The confidence interval (``KEY_ci_lo``, ``KEY_ci_hi``, e.g. ape's rmse with ``--ci``) of
    a cell of one successful trial; None otherwise (several trials show their spread)."""
    if summary is None or summary.n_ok != 1:
        return None
    lo, hi = summary.trials.get(f"{key}_ci_lo"), summary.trials.get(f"{key}_ci_hi")
    return None if lo is None or hi is None else (float(lo["mean"]), float(hi["mean"]))


WARNED = "†"  # the mark of a cell with warnings
NOT_COMPARABLE = "‡"  # the mark of a cell left out of the ranking for its coverage


@dataclass(frozen=True)
class Cell:
    """One cell of a bench table: its ``text`` (value, ``± half-width`` of a single trial's
    interval, coverage), whether it is the column's ``best``, ``partial`` (some trials failed),
    ``comparable`` (coverage within :data:`COMPARABLE_POINTS` of the column's best, or
    unknown), ``coverage`` (mean over trials, %, or None) and ``warnings`` (of its trials:
    (trial, message))."""

    text: str
    best: bool
    partial: bool
    comparable: bool = True
    coverage: float | None = None
    warnings: tuple[tuple[str, str], ...] = ()

    def marked(self) -> str:
        """The text with its marks (:data:`WARNED`, :data:`NOT_COMPARABLE`)."""
        return self.text + (WARNED if self.warnings else "") + ("" if self.comparable else NOT_COMPARABLE)


def _trial_mean(summary: Summary | None, key: str) -> float | None:
    t = summary.trials.get(key) if summary is not None and summary.n_ok else None
    return None if t is None else float(t["mean"])


def _cell_warnings(results: BenchResults, metric: str) -> dict[tuple[str, str], tuple[tuple[str, str], ...]]:
    """The warnings of each (algorithm, sequence) cell of ``metric``: (trial, message) of its
    successful runs, in run order (one pass over the runs for the whole table)."""
    out: dict[tuple[str, str], list[tuple[str, str]]] = {}
    for o in results.outcomes:
        if o.metric != metric or not o.ok:
            continue
        found = [(o.trial, str(w)) for w in o.warnings]
        n = (o.values or {}).get("n_warnings")
        if isinstance(n, int) and n and not o.warnings:
            found.append((o.trial, f"{n} result warning(s)"))
        if found:
            out.setdefault((o.algorithm, o.sequence), []).extend(found)
    return {cell: tuple(found) for cell, found in out.items()}


NEES_DOF = 3  # a consistent estimator's mean NEES, of each part (position, orientation, planar)


def badness(key: str, value: float) -> float:
    """How far ``value`` of ``key`` is from the best: the value itself (errors: lower is
    better), its distance from 3 for a mean NEES (consistent is best, neither over- nor
    underconfident), its negative for the coverage (more is better)."""
    if key.startswith("nees_") and key.endswith("_mean"):
        return abs(value - NEES_DOF)
    return -value if key == "coverage_pct" else value


def metric_grid(results: BenchResults, spec: MetricSpec, stat: str | None, cell: str, digits: int, latex: bool = False):
    """(key, rows [(label, [Cell])]). The best value of a column (:func:`badness`) is marked among the
    cells whose coverage is within :data:`COMPARABLE_POINTS` of the column's best coverage
    (cells without a coverage figure take part); the others are not comparable."""
    key = default_stat(spec, stat, cell)
    seqs = results.sequences
    cells: dict[tuple[str, str], Summary | None] = {}
    for alg, _ in results.algorithms:
        for seq, _ in seqs:
            cells[(alg, seq)] = results.summary(alg, seq, spec.name)
    best: dict[str, float] = {}
    top_coverage: dict[str, float] = {}
    n_values: dict[str, int] = {}
    for (_, seq), s in cells.items():
        cov = _trial_mean(s, "coverage_pct")
        if cell_value(s, key, cell) is not None:
            n_values[seq] = n_values.get(seq, 0) + 1
            if cov is not None:
                top_coverage[seq] = max(cov, top_coverage.get(seq, cov))

    def comparable(seq: str, cov: float | None) -> bool:
        return is_comparable(cov, top_coverage.get(seq))

    rank: dict[str, float] = {}
    for (_, seq), s in cells.items():
        v = cell_value(s, key, cell)
        if v is None or not comparable(seq, _trial_mean(s, "coverage_pct")):
            continue
        r = badness(key, v)
        if seq not in rank or r < rank[seq]:
            best[seq], rank[seq] = v, r
    warned = _cell_warnings(results, spec.name)
    rows = []
    for alg, alg_label in results.algorithms:
        row = []
        for seq, _ in seqs:
            s = cells[(alg, seq)]
            v = cell_value(s, key, cell)
            text = cell_text(s, key, cell, digits, latex)
            cov = _trial_mean(s, "coverage_pct")
            partial = False
            if s is not None and 0 < s.n_ok < s.n_trials:
                partial = True
                text += f" ({s.n_ok}/{s.n_trials} ok)"
            if cov is not None:
                text += f" [{fmt(cov, 3)} %]"
            ok = comparable(seq, cov)
            row.append(Cell(text, v is not None and ok and n_values.get(seq, 0) > 1 and v == best.get(seq), partial,
                            ok or v is None, cov, warned.get((alg, seq), ())))
        rows.append((alg_label or alg, row))
    return key, rows


def grid_notes(results: BenchResults, rows: list[tuple[str, list[Cell]]]) -> list[str]:
    """The lines below a table explaining its marks: coverage, each warning, cells left out."""
    names = [lab or name for name, lab in results.sequences]
    out: list[str] = []
    if any(c.coverage is not None for _, row in rows for c in row):
        out.append("[N %]: the part of the reference the matched estimate covers (mean over trials).")
    for label, row in rows:
        for seq, c in zip(names, row):
            for trial, message in dict.fromkeys(c.warnings):
                out.append(f"{WARNED} {label} on {seq}" + (f", trial {trial}" if trial != "-" else "") + f": {message}")
    for j, seq in enumerate(names):
        covered = [c.coverage for _, row in rows if (c := row[j]).coverage is not None]
        for label, row in rows:
            c = row[j]
            if not c.comparable and c.coverage is not None:
                top = max(covered)
                out.append(f"{NOT_COMPARABLE} {label} on {seq}: not comparable, it covers {fmt(c.coverage, 3)} % of "
                           f"the reference against {fmt(top, 3)} % (more than {COMPARABLE_POINTS:g} points less); "
                           "not ranked")
    return out


def title_of(spec: MetricSpec, key: str, cell: str, results: BenchResults | None = None) -> str:
    unit = spec.unit(key) if cell != "pooled" else "" if key == "n" else spec.pooled_unit()
    how = {"rpg": "mean, median (min - max) over trials", "pooled": spec.metric.pooled}.get(cell, f"{cell} over trials")
    return f"{spec.name}: {describe(spec, results)}; {key}" + (f" [{unit}]" if unit else "") + f", {how}"


def markdown(results: BenchResults, stat: str | None = None, cell: str = "rpg", digits: int = 4) -> str:
    out = []
    if results.title:
        out.append(f"## {md_text(results.title)}\n")
    for spec in results.metrics:
        key, rows = metric_grid(results, spec, stat, cell, digits)
        grid = [["algorithm"] + [lab or name for name, lab in results.sequences]]
        for label, row in rows:
            grid.append([label] + [f"**{c.marked()}**" if c.best else c.marked() for c in row])
        notes = grid_notes(results, rows)
        out.append(f"### {md_text(title_of(spec, key, cell, results))}\n\n{markdown_grid(grid)}\n"
                   + "".join(f"\n{md_text(n)}" for n in notes) + ("\n" if notes else ""))
    for name, scores in results.robustness_scores().items():
        assert results.robustness is not None
        grid = robustness_grid(results, scores, results.robustness, digits)
        out.append(f"### {md_text(robustness_title(name))}\n\n{markdown_grid(grid)}\n\n"
                   f"{md_text(describe_robustness(results.robustness))}.\n")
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
        key, rows = metric_grid(results, spec, stat, cell, digits, latex=True)
        cols = "l" + "c" * len(results.sequences)
        head = " & ".join(["Algorithm"] + [tex_escape(lab or name) for name, lab in results.sequences])
        body = []
        for label, row in rows:
            cells = []
            for c in row:
                t = (tex_escape(c.text).replace(r" -{}- ", " -- ").replace("±", r"$\pm$")
                     .replace(" \\%", "\\,\\%"))
                t += (r"$^\dagger$" if c.warnings else "") + ("" if c.comparable else r"$^\ddagger$")
                cells.append(rf"\textbf{{{t}}}" if c.best else t)
            body.append(" & ".join([tex_escape(label)] + cells) + r" \\")
        caption = tex_escape(title_of(spec, key, cell, results)).replace(" - max)", " -- max)")
        out += [r"\begin{table}[t]", r"\centering",
                rf"\caption{{{(tex_escape(results.title) + ': ') if results.title else ''}{caption}}}",
                rf"\label{{tab:{_label(spec.name)}}}",
                rf"\begin{{tabular}}{{{cols}}}", r"\toprule", head + r" \\", r"\midrule", *body,
                r"\bottomrule", r"\end{tabular}", r"\end{table}", ""]
    for name, scores in results.robustness_scores().items():
        assert results.robustness is not None
        head_row, *rows_ = robustness_grid(results, scores, results.robustness, digits)
        caption = tex_signs(tex_escape(robustness_title(name) + ". " + describe_robustness(results.robustness) + "."))
        out += [r"\begin{table}[t]", r"\centering",
                rf"\caption{{{(tex_escape(results.title) + ': ') if results.title else ''}{caption}}}",
                rf"\label{{tab:{_label(name)}-robustness}}",
                rf"\begin{{tabular}}{{ll{'r' * (len(head_row) - 2)}}}", r"\toprule",
                " & ".join(tex_signs(tex_escape(h)) for h in head_row) + r" \\",
                r"\midrule", *(" & ".join(tex_escape(c) for c in r) + r" \\" for r in rows_),
                r"\bottomrule", r"\end{tabular}", r"\end{table}", ""]
    return "\n".join(out)


def robustness_title(metric: str) -> str:
    """The heading of a metric's robustness table."""
    return f"{metric}: robustness over trials (ATE: rmse [m])"


def robustness_grid(results: BenchResults, scores: list[Scores], options: RobustnessOptions,
                    digits: int) -> list[list[str]]:
    """The rows of a robustness table, header first: algorithm, sequence (``all sequences`` for
    an algorithm's row over all of them), trials, counted, one success rate per threshold,
    points and AUC."""
    algorithm_label = {name: label or name for name, label in results.algorithms}
    sequence_label: dict[str | None, str] = {name: label or name for name, label in results.sequences}
    sequence_label[None] = "all sequences"
    head = ["algorithm", "sequence", "trials", "counted",
            *(f"success ≤ {t:g} m" for t in options.success_ate), "points", f"AUC ≤ {options.auc_limit:g} m"]
    rows = [[algorithm_label.get(x.algorithm, x.algorithm), sequence_label.get(x.sequence, str(x.sequence)),
             str(x.n_runs),
             str(x.n_counted), *(fmt(v, digits) for v in x.success), fmt(x.points, digits), fmt(x.auc, digits)]
            for x in scores]
    return [head, *rows]


def to_csv(results: BenchResults, stat: str | None = None, cell: str = "rpg", digits: int = 4) -> str:
    """Long format: one row per (metric, algorithm, sequence) with the trial statistics of
    the shown value, the pooled statistics and whether the cell is the column's best. Text
    cells that a spreadsheet would take for a formula get a leading ``'``; numbers stay."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["metric", "kind", "algorithm", "sequence", "value", "n_trials", "n_ok", "mean", "median", "min",
                "max", "std", "pooled_rmse", "pooled_mean", "pooled_median", "pooled_n", "best", "failures",
                "coverage_pct", "comparable", "n_warnings", "ci_lo", "ci_hi"]
               + ([] if results.robustness is None else robustness_columns(results.robustness)))
    robust = {(name, x.algorithm, x.sequence): x for name, scores in results.robustness_scores().items()
              for x in scores}
    for spec in results.metrics:
        key, rows = metric_grid(results, spec, stat, cell, digits)
        for (alg, _), (_, row) in zip(results.algorithms, rows):
            for (seq, _), c in zip(results.sequences, row):
                s = results.summary(alg, seq, spec.name)
                if s is None:
                    continue
                more = [] if results.robustness is None else robustness_cells(
                    robust.get((spec.name, alg, seq)), robust.get((spec.name, alg, None)), results.robustness)
                t = s.trials.get(key) or {}
                p = s.pooled or {}
                fails = "; ".join(f"{f['trial']}: {f['error']}" for f in s.failures)
                w.writerow([csv_text(x) for x in (spec.name, spec.kind, alg, seq, key)] + [s.n_trials, s.n_ok] +
                           [csv_number(t.get(k)) for k in ("mean", "median", "min", "max", "std")] +
                           [csv_number(p.get(k)) for k in ("rmse", "mean", "median", "n")] +
                           [int(c.best), csv_text(fails), csv_number(c.coverage), int(c.comparable), len(c.warnings)] +
                           [csv_number(x) for x in (interval_of(s, key) or (None, None))] + more)
    return buf.getvalue()


def robustness_columns(options: RobustnessOptions) -> list[str]:
    """The CSV columns of the robustness scores: a success rate per threshold, the points and
    AUC of the cell, and the points and AUC of the algorithm over all its sequences."""
    return [*(success_header(t) for t in options.success_ate), "score_points", "auc",
            "score_points_all_sequences", "auc_all_sequences"]


def robustness_cells(cell: Scores | None, overall: Scores | None, options: RobustnessOptions) -> list[str]:
    """The CSV cells of :func:`robustness_columns` (empty for a metric without ATE)."""
    if cell is None or overall is None:
        return [""] * len(robustness_columns(options))
    return [*(csv_number(v) for v in cell.success), csv_number(cell.points), csv_number(cell.auc),
            csv_number(overall.points), csv_number(overall.auc)]


def csv_number(v: object) -> str:
    """A CSV cell of an exact number: ``repr`` of a float (round-trips), empty for None."""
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
