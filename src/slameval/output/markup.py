"""Markup shared by everything slameval writes for people: HTML escaping, the skeleton of a
self-contained page and its tables (the report of a command, :mod:`slameval.output.report`;
the benchmark and history pages, :mod:`slameval.runs.figures`), and the plain-text tables
(Markdown grids, LaTeX escaping) of the benchmark, gates, compare and history commands.

Every string from the user goes through :func:`esc` (HTML), :func:`tex_escape` (LaTeX),
:func:`md_cell` (a Markdown table cell, done by :func:`markdown_grid`), :func:`csv_text` (a
CSV cell) or :func:`xml_attr` (JUnit): what its reader would misread is neutralised there.
Bidirectional controls (U+202A..U+202E, U+2066..U+2069, U+200E, U+200F), which make text
display in another order than it is written, are numeric character references in HTML, XML
and Markdown (visible in the source and on a terminal; a browser still applies them) and a
visible ``<U+202E>`` in TeX."""

from __future__ import annotations

import html
import re
from collections.abc import Iterable, Sequence

VIEWPORT = "width=device-width, initial-scale=1"

BIDI_CONTROLS = "\u200e\u200f\u202a\u202b\u202c\u202d\u202e\u2066\u2067\u2068\u2069"
_BIDI_REFS = {ord(c): f"&#x{ord(c):04X};" for c in BIDI_CONTROLS}


def esc(s: object) -> str:
    """``s`` as HTML text or attribute value (quotes escaped too; bidirectional controls as
    numeric character references)."""
    return html.escape(str(s), quote=True).translate(_BIDI_REFS)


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


# what ends a line to str.splitlines, or to a Markdown or TeX reader
_LINE_BREAK_RE = re.compile("\r\n|[\n\r\v\f\x1c\x1d\x1e\x85\u2028\u2029]")
_PIPE_RE = re.compile(r"(\\*)\|")


def one_line(s: object) -> str:
    """``s`` with every line break (\\n, \\r, U+2028, ...) a space: a Markdown heading or
    table row stays one line."""
    return _LINE_BREAK_RE.sub(" ", str(s))


def md_text(s: object) -> str:
    """``s`` as Markdown text of one line (a heading): line breaks spaces, bidirectional
    controls numeric character references (shown as such on a terminal)."""
    return one_line(s).translate(_BIDI_REFS)


def md_cell(s: object) -> str:
    """``s`` as the text of a Markdown table cell: :func:`md_text`, and ``|`` escaped
    (``\\|``, any backslashes before it doubled so that they do not escape the escape)."""
    return _PIPE_RE.sub(lambda m: m.group(1) * 2 + "\\|", md_text(s))


def markdown_grid(rows: list[list[str]]) -> str:
    """Rows of cells (the first is the header) as an aligned Markdown table; every cell goes
    through :func:`md_cell`."""
    rows = [[md_cell(c) for c in r] for r in rows]
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["| " + " | ".join(c.ljust(w) for c, w in zip(rows[0], widths)) + " |",
             "|" + "|".join("-" * (w + 2) for w in widths) + "|"]
    for r in rows[1:]:
        lines.append("| " + " | ".join(c.ljust(w) for c, w in zip(r, widths)) + " |")
    return "\n".join(lines)


_LATEX_ESCAPES = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_",
                  "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}",
                  # | < > print as other glyphs in the default (OT1) font encoding; a [ first in a row
                  # would be read as the optional argument of the previous row's \\
                  "|": r"\textbar{}", "<": r"\textless{}", ">": r"\textgreater{}", "[": "{[}", "]": "{]}"}
# control characters and bidirectional controls: shown, not obeyed (pdfLaTeX rejects them, XeLaTeX obeys)
_TEX_SHOWN = re.compile("[\x00-\x08\x0e-\x1b\x1f\x7f-\x84\x86-\x9f" + BIDI_CONTROLS + "]")


def _tex_char(c: str) -> str:
    escaped = _LATEX_ESCAPES.get(c)
    if escaped is not None:
        return escaped
    if _TEX_SHOWN.match(c):
        return rf"\textless{{}}U+{ord(c):04X}\textgreater{{}}"
    return c


def tex_escape(s: str) -> str:
    """``s`` as LaTeX text: its special characters escaped, line breaks and tabs spaces (a
    blank line would end the paragraph, which a table cell cannot), control and bidirectional
    characters shown as ``<U+202E>``."""
    return "".join(map(_tex_char, _LINE_BREAK_RE.sub(" ", s).replace("\t", " ")))


# --------------------------------------------------------------------------- CSV, XML

_FORMULA_LEAD = ("=", "+", "-", "@", "\t", "\r")
_NUMBER_RE = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?|[+-]?inf|nan|-")


def csv_text(s: str) -> str:
    """``s`` as a CSV text cell: when it begins as a spreadsheet formula would (``=``, ``+``,
    ``-``, ``@``, tab, carriage return) and is not a number, a single quote before it, as
    OWASP recommends against formula injection; numbers (-0.5, 1e-05) and ``-`` stay."""
    if s.startswith(_FORMULA_LEAD) and not _NUMBER_RE.fullmatch(s):
        return "'" + s
    return s


# characters XML 1.0 cannot hold at all
_XML_INVALID = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\ud800-\udfff\ufffe\uffff]")


def xml_attr(s: object) -> str:
    """``s`` as a quoted XML attribute value: characters XML cannot hold replaced by U+FFFD,
    bidirectional controls as numeric character references."""
    from xml.sax.saxutils import quoteattr

    return quoteattr(_XML_INVALID.sub("\ufffd", str(s))).translate(_BIDI_REFS)
