"""``--report FILE.html``: one self-contained HTML page with the whole result.

The page holds a summary (statistics, alignment and its transform, association, the input
files with their sha256, the slameval version and command line: enough to reproduce every
number), an interactive trajectory view (pan, zoom, hover for the stamp and error of a pose,
xy / xz / yz projection), the error over time / distance / index, its distribution, the
metric's box plots and curves, and for several estimates a comparison table with overlaid
curves. Every number of ``--json`` is shown, each table cell carrying its JSON path and exact
value (``data-path``, ``data-value``).

It needs nothing but a browser: the renderer is a small hand-written canvas script in
``assets/`` inlined into the page, the data is embedded (typed arrays in base64, decimated for
display, :mod:`slameval.output.report_data`; statistics and histograms come from every value),
and a Content-Security-Policy (``default-src 'none'``, the script allowed by its hash) forbids
any network load (:mod:`slameval.output.report_page`). Every string from the user is escaped
(HTML text) or set with ``textContent``.

This module puts the page together: the result sections are :mod:`slameval.output.report_summary`'s,
what each metric kind adds is :mod:`slameval.output.report_kinds`'s.
"""

from __future__ import annotations

from typing import Any

from slameval.output.markup import esc
from slameval.output.progress import Progress
from slameval.output.report_cells import to_jsonable
from slameval.output.report_data import payload_of
from slameval.output.report_kinds import KINDS
from slameval.output.report_page import VIEWS_SECTION, input_hashes, inputs_section, report_page, write_page
from slameval.output.report_summary import alignment_section, summary_section, sync_section
from slameval.output.view import Figures, views_of


def write_report(results: list, path: str, *, ref_info: dict | None = None, argv: list[str] | None = None,
                 title: str | None = None, quiet: bool = False, json_obj: dict | None = None) -> None:
    """Write the report of ``results`` [(result, est_info), ...] to ``path`` atomically.

    ``argv`` is the command line shown for reproduction; ``json_obj`` the command's ``--json``
    object when it is more than :func:`json_object` rebuilds (e.g. pooled KITTI sequences)."""
    write_page(path, lambda: render_report(results, ref_info=ref_info, argv=argv, title=title, quiet=quiet,
                                           json_obj=json_obj))


def render_report(results: list, *, ref_info: dict | None = None, argv: list[str] | None = None,
                  title: str | None = None, quiet: bool = False, json_obj: dict | None = None) -> str:
    """The HTML text of the report (see :func:`write_report`)."""
    figs = views_of(results)
    with Progress(3, "writing the report", not quiet) as bar:
        hashes = input_hashes(ref_info, results)
        bar.set(1)
        payload = payload_of(figs, KINDS[figs.metric])
        bar.set(2)
        raw = to_jsonable(json_object(results, ref_info) if json_obj is None else json_obj)
        doc = _document(figs, results, ref_info, argv, title, hashes, payload, raw)
        bar.set(3)
    return doc


def json_object(results: list, ref_info: dict | None) -> dict:
    """The object ``--json`` prints for these results."""
    objs = []
    for res, info in results:
        d = dict(res.to_dict())
        if res.metric == "kitti":  # as ``slameval kitti --json``
            d["inputs"] = [{"ref": ref_info, "est": info}]
        else:
            if ref_info is not None:
                d["ref"] = ref_info
            d["est"] = info
        objs.append(d)
    return objs[0] if len(objs) == 1 else {"results": objs}


def _document(figs: Figures, results: list, ref_info: dict | None, argv: list[str] | None, title: str | None,
              hashes: dict[str, str | None], payload: dict, raw: Any) -> str:
    n = len(results)
    head_title = title or f"slameval report: {figs.title}"
    header = [f'<header><h1 id="title">{esc(head_title)}</h1>',
              f'<p class="sub">{esc(figs.alignment)}; {n} estimate{"s" if n > 1 else ""}'
              + (f"; reference {esc(ref_info.get('path'))}" if ref_info else "") + "</p></header>"]
    sections = [summary_section(figs, results), VIEWS_SECTION, inputs_section(ref_info, results, hashes),
                alignment_section(figs, results), sync_section(results)]
    return report_page(head_title, header, sections, payload, raw, argv)
