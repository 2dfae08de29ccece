"""Markup shared by everything slameval writes for people: HTML escaping, the skeleton of a
self-contained page and its tables (the report of a command, :mod:`slameval.output.report`;
the benchmark and history pages, :mod:`slameval.runs.figures`), and the plain-text tables
(Markdown grids, LaTeX escaping) of the benchmark, gates, compare and history commands.

Every string from the user goes through :func:`esc` (HTML) or :func:`tex_escape` (LaTeX)."""

from __future__ import annotations

import html
from collections.abc import Iterable, Sequence

VIEWPORT = "width=device-width, initial-scale=1"


def esc(s: object) -> str:
    """``s`` as HTML text or attribute value (quotes escaped too)."""
    return html.escape(str(s), quote=True)


def header_cells(names: Iterable[object]) -> str:
    """One ``<th>`` per name, escaped."""
    return "".join(f"<th>{esc(h)}</th>" for h in names)


def html_table(header: Sequence[object], rows: Iterable[Sequence[tuple[object, str]]], cls: str = "") -> str:
    """A table of text cells: ``rows`` of (text, CSS class or "") under one header row."""
    out = [(f'<table class="{cls}">' if cls else "<table>") + f"<thead><tr>{header_cells(header)}</tr></thead><tbody>"]
    for row in rows:
        out.append("<tr>" + "".join(f'<td class="{c}">{esc(t)}</td>' if c else f"<td>{esc(t)}</td>"
                                    for t, c in row) + "</tr>")
    out.append("</tbody></table>")
    return "".join(out)


def page(title: str, body: Iterable[str], *, csp: str, css: str, head: Iterable[str] = (), sep: str = "\n",
         viewport: str = VIEWPORT) -> str:
    """A whole self-contained HTML page: its Content-Security-Policy ``csp`` (no user text in
    it), the escaped ``title``, the inline style ``css``, any further ``head`` elements, then
    the ``body`` parts; ``sep`` joins the parts."""
    parts = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
             f'<meta http-equiv="Content-Security-Policy" content="{csp}">',
             f'<meta name="viewport" content="{viewport}">', *head,
             f"<title>{esc(title)}</title>", f"<style>{css}</style></head><body>", *body, "</body></html>"]
    return sep.join(parts) + "\n"


# --------------------------------------------------------------------------- plain text


def markdown_grid(rows: list[list[str]]) -> str:
    """Rows of cells (the first is the header) as an aligned Markdown table."""
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["| " + " | ".join(c.ljust(w) for c, w in zip(rows[0], widths)) + " |",
             "|" + "|".join("-" * (w + 2) for w in widths) + "|"]
    for r in rows[1:]:
        lines.append("| " + " | ".join(c.ljust(w) for c, w in zip(r, widths)) + " |")
    return "\n".join(lines)


_LATEX_ESCAPES = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_",
                  "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}"}


def tex_escape(s: str) -> str:
    """``s`` as LaTeX text: its special characters escaped."""
    return "".join(_LATEX_ESCAPES.get(c, c) for c in s)
