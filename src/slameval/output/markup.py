"""Markup shared by everything slameval writes for people: terminal text, HTML escaping, the
skeleton of a self-contained page and its tables (the report of a command,
:mod:`slameval.output.report`; the benchmark and history pages, :mod:`slameval.output.plain_page`),
the plain-text tables (Markdown grids, LaTeX escaping) of the benchmark, gates, compare and
history commands, and the text of figures.

Every string from the user (labels, file names, topics, sequence and algorithm names) goes
through one function of its output: :func:`plain_text` (a terminal, a text file, an error
line), :func:`esc` (HTML), :func:`md_text` / :func:`md_cell` (Markdown, a cell by
:func:`markdown_grid`), :func:`tex_escape` (LaTeX), :func:`csv_text` (a CSV cell),
:func:`xml_attr` (JUnit) or :func:`figure_text` (matplotlib). Each starts from
:func:`plain_text`: control characters are shown as escapes (``\\x1b``, ``\\n``, ``\\t``; a
byte that is not UTF-8 in a file name as ``\\xff``), as are bidirectional controls and line
separators (``\\u202e``), so no label reorders, colours or breaks the text around it; then
what that output's reader would misread is neutralised."""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence

VIEWPORT = "width=device-width, initial-scale=1"

BIDI_CONTROLS = "\u061c\u200e\u200f\u202a\u202b\u202c\u202d\u202e\u2066\u2067\u2068\u2069"
# what plain_text shows: C0 and C1 controls, DEL, the bidirectional controls, the line and
# paragraph separators, lone surrogates (bytes of a file name that are not UTF-8); compiled on
# first use (~1 ms), as most text is printable and never needs it
_SHOWN = "[\x00-\x1f\x7f-\x9f\u2028\u2029\ud800-\udfff" + BIDI_CONTROLS + "]"
_shown_re: re.Pattern[str] | None = None
_SHORT_ESCAPES = {"\t": "\\t", "\n": "\\n", "\r": "\\r"}


def _shown(match: re.Match[str]) -> str:
    c = match.group()
    code = ord(c)
    if code < 0xA0:
        return _SHORT_ESCAPES.get(c) or f"\\x{code:02x}"
    if 0xDC80 <= code <= 0xDCFF:  # a byte that is not UTF-8, as os.fsdecode keeps it
        return f"\\x{code - 0xDC00:02x}"
    return f"\\u{code:04x}"


def plain_text(s: object) -> str:
    """``s`` as text for a terminal, a text file or an error line: control characters shown as
    Python writes them in a string (``\\x1b``, ``\\n``, ``\\t``; a file name's byte that is
    not UTF-8 as ``\\xff``), bidirectional controls and line separators too (``\\u202e``);
    all else as is."""
    global _shown_re
    text = str(s)
    if text.isprintable():  # none of them (each is unprintable to str.isprintable)
        return text
    if _shown_re is None:
        _shown_re = re.compile(_SHOWN)
    return _shown_re.sub(_shown, text)


# html.escape's replacements (quote=True), without importing html (~2 ms, with its entities)
_HTML_ESCAPES = str.maketrans({"&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#x27;"})


def esc(s: object) -> str:
    """``s`` as HTML text or attribute value: :func:`plain_text`, then ``& < > " '`` escaped."""
    return plain_text(s).translate(_HTML_ESCAPES)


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


# --------------------------------------------------------------------------- Markdown

_PIPE_RE = re.compile(r"(\\*)\|")
# what would start HTML in Markdown: < (a tag, a comment, an autolink), and & where it would read
# as a character reference (> starts none: ``ape.rmse > 0.05`` stays readable)
_MD_HTML_RE = re.compile(r"<|&(?=#?[0-9A-Za-z]+;)")
_MD_HTML_ESCAPES = {"<": "&lt;", "&": "&amp;"}


def md_text(s: object) -> str:
    """``s`` as Markdown text of one line (a heading, a note): :func:`plain_text`, then what
    would be raw HTML escaped (``<`` always, ``&`` where it would begin a character reference
    such as ``&#x202E;``), so that a renderer shows the text as written."""
    return _MD_HTML_RE.sub(lambda m: _MD_HTML_ESCAPES[m.group()[0]], plain_text(s))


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


def tex_escape(s: str) -> str:
    """``s`` as LaTeX text: :func:`plain_text` (no line break, which would end a table cell's
    paragraph, and no control character, which pdfLaTeX rejects and XeLaTeX obeys), then its
    special characters escaped."""
    return "".join([_LATEX_ESCAPES.get(c, c) for c in plain_text(s)])


# --------------------------------------------------------------------------- CSV, XML

_FORMULA_LEAD = ("=", "+", "-", "@")  # a tab or carriage return first: plain_text shows it as \t, \r
_NUMBER_RE = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?|[+-]?inf|nan|-")


def csv_text(s: str) -> str:
    """``s`` as a CSV text cell: :func:`plain_text`, and when it begins as a spreadsheet
    formula would (``=``, ``+``, ``-``, ``@``) and is not a number, a single quote before it,
    as OWASP recommends against formula injection; numbers (-0.5, 1e-05) and ``-`` stay."""
    s = plain_text(s)
    if s.startswith(_FORMULA_LEAD) and not _NUMBER_RE.fullmatch(s):
        return "'" + s
    return s


def csv_field(s: str) -> str:
    """``s`` as one field of a CSV row written by hand: :func:`csv_text`, quoted as the csv
    module quotes (when it holds a comma or a double quote, which is doubled)."""
    s = csv_text(s)
    return '"' + s.replace('"', '""') + '"' if "," in s or '"' in s else s


# the characters XML 1.0 cannot hold that plain_text leaves
_XML_INVALID = re.compile("[\ufffe\uffff]")


def xml_attr(s: object) -> str:
    """``s`` as a quoted XML attribute value: :func:`plain_text`, the characters XML cannot
    hold (U+FFFE, U+FFFF) replaced by U+FFFD, then quoted."""
    from xml.sax.saxutils import quoteattr

    return quoteattr(_XML_INVALID.sub("\ufffd", plain_text(s)))


# --------------------------------------------------------------------------- figures

FIGURE_TEXT_CHARS = 40
"""The most characters of a label a figure draws (a title, a legend, a tick): more are cut to
this many with an ellipsis, so a long label neither fills the figure nor takes matplotlib
seconds to lay out."""


def figure_text(s: object, limit: int = FIGURE_TEXT_CHARS) -> str:
    """``s`` as matplotlib text: :func:`plain_text` cut to ``limit`` characters (the last an
    ellipsis), ``$`` escaped (no mathtext) and a leading ``_`` kept out of the legend's
    reach (matplotlib hides labels that start with one)."""
    text = plain_text(s)
    if len(text) > limit:
        text = text[: limit - 1] + "\u2026"
    text = text.replace("$", r"\$")
    return " " + text if text.startswith("_") else text
