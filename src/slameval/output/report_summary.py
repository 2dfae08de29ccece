"""The result sections of the command report: the summary (the diagnosis line of each
result with its events, the statistics table with coverage, warnings and the "best" mark
among comparable estimates, the kind's own tables), the alignment (method, scale, R, t) and
the association of each estimate."""

from __future__ import annotations

import os
from typing import Any

from slameval.core.coverage import COMPARABLE_POINTS, is_comparable
from slameval.metrics.registry import STAT_KEYS
from slameval.output.markup import esc, header_cells
from slameval.output.report_cells import cell, result_prefix, to_jsonable
from slameval.output.report_data import jump_text
from slameval.output.report_kinds import KINDS
from slameval.output.view import Figures, jumps_of


def summary_section(figs: Figures, results: list) -> str:
    kind = KINDS[figs.metric]
    n = len(results)
    rows = []
    has_stats = all(hasattr(r, "stats") and hasattr(r.stats, "to_dict") for r, _ in results)
    out = ['<section id="summary"><h2>Summary</h2>', _diagnosis_lines(figs, results)]
    if has_stats:
        keys = list(STAT_KEYS)
        extra = kind.columns(results) if kind.columns else []
        ranked = comparable_results(results)
        best_of = [float(r.stats.rmse) for (r, _), ok in zip(results, ranked) if ok]
        best = min(best_of) if best_of else float("nan")
        with_cov = any(getattr(r, "coverage", None) is not None for r, _ in results)
        head = header_cells(keys[:1]) + ("<th>coverage</th><th>warnings</th>" if with_cov else "")
        head += header_cells(keys[1:]) + header_cells(t for _, t in extra)
        if n > 1:
            head += "<th>rmse / best</th>"
        out.append(f'<p class="what">{esc(figs.title)}, {esc(figs.alignment)}; values in {esc(figs.unit)}'
                   + ("; coverage: the part of the reference's time span the matched estimate covers" if with_cov
                      else "") + "</p>")
        out.append(f'<table id="stats" class="stats"><thead><tr><th>estimate</th>{head}</tr></thead><tbody>')
        for i, ((res, info), view, ok) in enumerate(zip(results, figs.views, ranked)):
            d = res.to_dict()
            p = result_prefix(i, n)
            cells = cell(d["stats"][keys[0]], f"{p}stats.{keys[0]}")
            if with_cov:
                cells += _coverage_cell(res) + _warnings_cell(res, i)
            cells += "".join(cell(d["stats"][k], f"{p}stats.{k}") for k in keys[1:])
            cells += "".join(cell(d.get(k), f"{p}{k}") for k, _ in extra)
            is_best = n > 1 and ok and float(res.stats.rmse) == best
            if n > 1:
                if not ok:
                    text = '<td class="not-comparable" title="its coverage is more than ' \
                           f'{COMPARABLE_POINTS:g} points below the best: not ranked">not comparable</td>'
                else:
                    ratio = float(res.stats.rmse) / best if best > 0 else float("nan")
                    text = f'<td class="num">{"best" if is_best else f"x{ratio:.3f}"}</td>'
                cells += text
            classes = " ".join(c for c, on in (("best", is_best), ("not-comparable", n > 1 and not ok)) if on)
            mark = f' class="{classes}"' if classes else ""
            rows.append(f'<tr{mark} data-est="{i}"><th class="label" title="{esc(info.get("path", ""))}">'
                        f'{esc(view.label)}</th>{cells}</tr>')
        out += rows
        out.append("</tbody></table>")
        if n > 1 and not all(ranked):
            out.append(f'<p class="hint" id="comparable-note">"best" ranks only the estimates whose coverage is '
                       f"within {COMPARABLE_POINTS:g} points of the best coverage; the others are not comparable.</p>")
    out.append(_warnings_list(results, figs))
    if kind.summary:
        out.append(kind.summary(figs, results))
    out.append("</section>")
    return "\n".join(out)


def _diagnosis_lines(figs: Figures, results: list) -> str:
    """The diagnosis line of each result (the summary opens with it) and its events, each a
    link to its place on the trajectory."""
    out = []
    n = len(results)
    for i, ((res, _), view) in enumerate(zip(results, figs.views)):
        diagnosis = getattr(res, "diagnosis", None)
        if diagnosis is None:
            continue
        who = f"<b>{esc(view.label)}</b>: " if n > 1 else ""
        out.append(f'<p class="diagnosis" data-est="{i}" data-dominant="{esc(diagnosis.dominant or "")}">'
                   f"{who}{esc(diagnosis.line())}</p>")
        if diagnosis.jumps:
            marked = jumps_of(view)
            items = "".join(
                f'<li><a href="#panel-trajectory" class="event" data-est="{i}" data-jump="{k}" '
                f'data-index="{j.index}" data-kind="{esc(j.kind)}">J{k + 1} {esc(jump_text(j))}</a></li>'
                for k, j in enumerate(marked))
            out.append(f'<ol class="events" data-est="{i}">{items}</ol>')
            rest = [j for j in diagnosis.jumps if j not in marked]
            if rest:
                more = "".join(f"<li>{esc(jump_text(j))}</li>" for j in rest)
                out.append(f'<details class="more-events" data-est="{i}"><summary>{len(rest)} smaller jump'
                           f'{"s" if len(rest) > 1 else ""}, not marked</summary><ul>{more}</ul></details>')
    return f'<div id="diagnosis">{"".join(out)}</div>' if out else ""


def comparable_results(results: list) -> list[bool]:
    """Which of ``results`` [(result, info), ...] the "best" mark may rank: those whose
    coverage (``coverage.percent``, % of the reference's time span) is within
    :data:`COMPARABLE_POINTS` of the best coverage among them; a result without a coverage
    figure takes part."""
    covs = [_coverage_pct(r) for r, _ in results]
    known = [c for c in covs if c is not None]
    top = max(known) if known else None
    return [is_comparable(c, top) for c in covs]


def _coverage_pct(res: Any) -> float | None:
    cov = getattr(res, "coverage", None)
    return None if cov is None else cov.percent


def _coverage_cell(res: Any) -> str:
    """The coverage beside the number: % of the reference's time span (and of its path, and
    the matched pairs, on hover)."""
    cov = getattr(res, "coverage", None)
    if cov is None or cov.percent is None:
        return '<td class="none">—</td>'
    path = "" if cov.ref_path_fraction is None else f", {100 * cov.ref_path_fraction:.3g} % of its path"
    gaps = f", {len(cov.gaps)} gap{'s' if len(cov.gaps) != 1 else ''}" if cov.gaps else ""
    what = f"{cov.n_matched} of {cov.n_ref} reference poses matched{path}{gaps}"
    return f'<td class="num coverage" title="{esc(what)}">{cov.percent:.3g} %</td>'


def _warnings_cell(res: Any, i: int) -> str:
    found = tuple(getattr(res, "warnings", ()))
    if not found:
        return '<td class="none">—</td>'
    codes = ", ".join(dict.fromkeys(w.code for w in found))
    return (f'<td class="warned"><a href="#warnings-{i}" title="{esc("; ".join(w.message for w in found))}">'
            f"&#9888; {esc(codes)}</a></td>")


def _warnings_list(results: list, figs: Figures) -> str:
    items = []
    for i, ((res, _), view) in enumerate(zip(results, figs.views)):
        for k, w in enumerate(getattr(res, "warnings", ())):
            anchor = f' id="warnings-{i}"' if k == 0 else ""
            items.append(f'<li{anchor} class="warning" data-est="{i}" data-code="{esc(w.code)}">'
                         f"<b>{esc(view.label)}</b>: <code>{esc(w.code)}</code> {esc(w.message)}</li>")
    return f'<ul id="warnings" class="warnings">{"".join(items)}</ul>' if items else ""


def alignment_section(figs: Figures, results: list) -> str:
    if not all(hasattr(r, "alignment") for r, _ in results):
        return ""
    n = len(results)
    out = ['<section id="alignment"><h2>Alignment</h2>',
           '<p class="hint">p &rarr; s R p + t applied to the estimate.</p><div class="cards">']
    for i, ((res, _), view) in enumerate(zip(results, figs.views)):
        a = to_jsonable(res.alignment.to_dict())
        p = result_prefix(i, n) + "alignment."
        rot = "".join("<tr>" + "".join(cell(a["rotation"][r][c], f"{p}rotation[{r}][{c}]") for c in range(3))
                      + "</tr>" for r in range(3))
        trans = "<tr>" + "".join(cell(a["translation"][c], f"{p}translation[{c}]") for c in range(3)) + "</tr>"
        out.append(
            f'<div class="card"><h3>{esc(view.label)}</h3><table class="kv">'
            f"<tr><th>method</th><td>{esc(a['method'])} ({esc(res.alignment.title)})</td></tr>"
            f"<tr><th>poses used</th>{cell(a['n_used'], p + 'n_used')}</tr>"
            f"<tr><th>scale s</th>{cell(a['scale'], p + 'scale')}</tr>"
            + (f"<tr><th>extrinsic X</th><td>{esc(res.extrinsic.line())}</td></tr>"
               if getattr(res, "extrinsic", None) is not None else "") + "</table>"
            f'<table class="matrix"><caption>rotation R</caption>{rot}</table>'
            f'<table class="matrix"><caption>translation t (m)</caption>{trans}</table></div>'
        )
    out.append("</div></section>")
    return "\n".join(out)


def sync_section(results: list) -> str:
    n = len(results)
    keys = ("method", "max_dt", "offset", "n_matched", "n_ref", "n_est", "dt_mean", "dt_max")
    heads = ("method", "max dt (s)", "offset (s)", "matched", "reference poses", "estimate poses",
             "mean |dt| (s)", "max |dt| (s)")
    out = ['<section id="sync"><h2>Association</h2><table class="stats"><thead><tr><th>estimate</th>'
           + header_cells(heads) + "</tr></thead><tbody>"]
    labels = [str(info.get("label") or os.path.basename(str(info.get("path", "")))) for _, info in results]
    for i, (res, _) in enumerate(results):
        d = to_jsonable(res.to_dict())
        syncs = d.get("sync")
        if isinstance(syncs, dict):
            syncs, paths = [syncs], [result_prefix(i, n) + "sync."]
        elif isinstance(syncs, list):  # kitti: one per sequence
            paths = [result_prefix(i, n) + f"sync[{q}]." for q in range(len(syncs))]
        else:
            continue
        for q, (s, p) in enumerate(zip(syncs, paths)):
            name = labels[i] + (f" (sequence {q + 1})" if len(syncs) > 1 else "")
            out.append(f'<tr><th class="label">{esc(name)}</th>'
                       + "".join(cell(s.get(k), p + k) for k in keys) + "</tr>")
    out.append("</tbody></table></section>")
    return "\n".join(out)
