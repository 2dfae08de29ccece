"""The frame of every report page (the command report, :mod:`slameval.output.report`, and
``slameval plot``'s, :mod:`slameval.output.trajectory_report`): the inputs with their sha256,
the reproduce section (command, versions, every number of ``--json``), the data the page's
script draws and the script itself, inlined under a Content-Security-Policy that admits only
them (``default-src 'none'``, script and style allowed by their hash); and the atomic write of
the page."""

from __future__ import annotations

import base64
import datetime
import hashlib
import json
import os
import platform
import shlex
from collections.abc import Callable
from importlib import resources
from typing import Any

import numpy as np

from slameval.core.errors import SlamevalError
from slameval.formats import file_sha256
from slameval.formats.output_paths import atomic_write, check_output
from slameval.output.markup import esc, page
from slameval.output.report_cells import cell, flatten_json, num_text
from slameval.version import __version__


def write_page(path: str, render: Callable[[], str]) -> None:
    """The page ``render()`` makes, written to ``path`` atomically; the path is checked before
    the work of rendering it."""
    if not path:
        raise SlamevalError("--report needs a file name")
    check_output(path, "the report")
    atomic_write(path, render())


# the interactive panels' place in a page (drawn there by the page's script)
VIEWS_SECTION = ('<section id="views"><h2>Views</h2><p class="hint">Drag to pan, wheel to zoom, double-click to '
                 'reset; hover a line for its values.</p><div class="panels" id="panels"></div></section>')


def report_page(title: str, header: list[str], sections: list[str], payload: dict, raw: Any,
                argv: list[str] | None) -> str:
    """A whole report page: ``header``, then in ``<main>`` the ``sections`` and the reproduce
    section (``argv``: the command line, None from Python), then the tooltip, the data the
    script draws (``payload``), the JSON shown (``raw``) and the script, under a CSP that
    admits only these inline script and style."""
    js, css = _asset("report.js"), _asset("report.css")
    csp = (f"default-src 'none'; script-src {_csp_hash(js)}; style-src {_csp_hash(css)}; img-src data:; "
           "base-uri 'none'; form-action 'none'")
    now = datetime.datetime.now(datetime.timezone.utc).replace(microsecond=0).isoformat()
    command = "slameval " + shlex.join(argv) if argv is not None else "(Python API)"
    body = [*header, "<main>", *sections, _reproduce_section(__version__, command, now, raw),
            "</main>", '<div id="tooltip" role="tooltip" hidden></div>',
            f'<script type="application/json" id="slameval-data">{_script_json(payload)}</script>',
            f'<script type="application/json" id="slameval-json">{_script_json(raw)}</script>',
            f"<script>{js}</script>"]
    return page(title, body, csp=csp, css=css, head=['<link rel="icon" href="data:,">'])


def _reproduce_section(version: str, command: str, now: str, raw: Any) -> str:
    numbers = []
    for path, value in flatten_json(raw):
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            numbers.append(f"<tr><td><code>{esc(path)}</code></td>{cell(value, path)}</tr>")
        else:
            shown = num_text(value) if value is None else value
            numbers.append(f"<tr><td><code>{esc(path)}</code></td><td>{esc(shown)}</td></tr>")
    return (
        '<section id="reproduce"><h2>Reproduce</h2><table class="kv">'
        f"<tr><th>command</th><td><code id=\"command\">{esc(command)}</code></td></tr>"
        f"<tr><th>slameval</th><td id=\"version\">{esc(version)}</td></tr>"
        f"<tr><th>Python / numpy</th><td>{esc(platform.python_version())} / {esc(np.__version__)}</td></tr>"
        f"<tr><th>platform</th><td>{esc(platform.platform())}</td></tr>"
        f"<tr><th>written</th><td>{esc(now)}</td></tr></table>"
        '<details id="numbers"><summary>every number of <code>--json</code></summary>'
        '<table class="kv numbers"><tbody>' + "".join(numbers) + "</tbody></table></details>"
        '<details id="raw"><summary>the <code>--json</code> output</summary><pre>'
        + "\n".join(map(esc, json.dumps(raw, indent=1).split("\n"))) + "</pre></details></section>"
    )


def inputs_section(ref_info: dict | None, results: list, hashes: dict[str, str | None]) -> str:
    rows = []
    entries = ([("reference", ref_info)] if ref_info else []) + [
        (f"estimate {i + 1}" if len(results) > 1 else "estimate", info) for i, (_, info) in enumerate(results)]
    for role, info in entries:
        path = info.get("path")
        digest = hashes.get(path) if path is not None else None
        rows.append(
            f"<tr><th>{esc(role)}</th><td class=\"path\">{esc(path)}</td><td>{esc(info.get('format', ''))}</td>"
            f"{cell(info.get('n'))}<td>{esc(info.get('topic', ''))}</td>"
            f"<td class=\"hash\">{esc(digest) if digest else '—'}</td></tr>"
        )
    return ('<section id="inputs"><h2>Inputs</h2><table class="kv"><thead><tr><th>role</th><th>file</th>'
            "<th>format</th><th>poses</th><th>topic</th><th>sha256</th></tr></thead><tbody>"
            + "".join(rows) + "</tbody></table></section>")


def input_hashes(ref_info: dict | None, results: list) -> dict[str, str | None]:
    """The sha256 of each input path (:func:`sha256_of`), once per path."""
    paths = ([ref_info.get("path")] if ref_info else []) + [info.get("path") for _, info in results]
    out: dict[str, str | None] = {}
    for p in paths:
        if p is None or p in out:
            continue
        out[p] = sha256_of(p)
    return out


def sha256_of(path: str) -> str | None:
    """sha256 of an input (a file, or a ROS 2 bag folder), or None when it cannot be read."""
    try:
        return file_sha256(path) if os.path.exists(path) else None
    except OSError:
        return None


def _script_json(obj: Any) -> str:
    text = json.dumps(obj, separators=(",", ":"), allow_nan=False)
    return (text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")
            .replace("\u2028", "\\u2028").replace("\u2029", "\\u2029"))


def _asset(name: str) -> str:
    return resources.files("slameval.output").joinpath("assets").joinpath(name).read_text(encoding="utf-8")


def _csp_hash(text: str) -> str:
    return "'sha256-" + base64.b64encode(hashlib.sha256(text.encode("utf-8")).digest()).decode("ascii") + "'"
