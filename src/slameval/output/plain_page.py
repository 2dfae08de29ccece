"""The plain HTML pages (no script) of ``bench --report`` and ``history --report``: a title and
a list of blocks (headings, notes, tables of text cells, PNG figures, sections of blocks) that
:mod:`slameval.runs.report` composes, rendered here in order. The figures are inlined as
``data:`` images; the Content-Security-Policy admits nothing else but the inline style. Every
text is escaped (:func:`~slameval.output.markup.esc`)."""

from __future__ import annotations

import base64
from collections.abc import Sequence
from dataclasses import dataclass

from slameval.output.markup import esc, html_table, page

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
CSP = "default-src 'none'; img-src data:; style-src 'unsafe-inline'"


@dataclass(frozen=True)
class Heading:
    """``<h1>`` .. ``<h3>``."""

    text: str
    level: int = 2


@dataclass(frozen=True)
class Note:
    """A paragraph of text with CSS class ``cls`` (None: no class), as ``<code>`` when ``code``."""

    text: str
    cls: str | None = "meta"
    code: bool = False


@dataclass(frozen=True)
class Table:
    """A table of text cells: ``rows`` of (text, CSS class or "") under one header row."""

    header: Sequence[object]
    rows: Sequence[Sequence[tuple[object, str]]]
    cls: str = ""


@dataclass(frozen=True)
class Figure:
    """A PNG figure with its alternative text."""

    png: bytes
    alt: str


@dataclass(frozen=True)
class Section:
    """A ``<section>`` of blocks."""

    blocks: Sequence[Block]


Block = Heading | Note | Table | Figure | Section


@dataclass(frozen=True)
class PlainPage:
    """A page: its title and its blocks, in order."""

    title: str
    blocks: Sequence[Block]

    def html(self) -> str:
        """The whole page, self-contained."""
        return page(self.title, ["\n".join(_block_html(b) for b in self.blocks)], csp=CSP, css=CSS, sep="",
                    viewport="width=device-width,initial-scale=1")


def _block_html(block: Block) -> str:
    """The HTML of one block."""
    if isinstance(block, Heading):
        return f"<h{block.level}>{esc(block.text)}</h{block.level}>"
    if isinstance(block, Note):
        text = f"<code>{esc(block.text)}</code>" if block.code else esc(block.text)
        return f'<p class="{block.cls}">{text}</p>' if block.cls is not None else f"<p>{text}</p>"
    if isinstance(block, Table):
        return html_table(block.header, block.rows, block.cls)
    if isinstance(block, Figure):
        return f'<img alt="{esc(block.alt)}" src="data:image/png;base64,{base64.b64encode(block.png).decode()}">'
    return "<section>" + "\n".join(_block_html(b) for b in block.blocks) + "\n</section>"
