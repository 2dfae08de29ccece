"""``--report FILE.html``: one self-contained HTML page with the whole result.

The page holds a summary (statistics, alignment and its transform, association, the input
files with their sha256, the slameval version and command line: enough to reproduce every
number), an interactive trajectory view (pan, zoom, hover for the stamp and error of a pose,
xy / xz / yz projection), the error over time / distance / index, its distribution, the
metric's box plots and curves, and for several estimates a comparison table with overlaid
curves. Every number of ``--json`` is shown, each table cell carrying its JSON path and exact
value (``data-path``, ``data-value``).

It needs nothing but a browser: the renderer is a small hand-written canvas script in
``assets/`` inlined into the page, the data is embedded (typed arrays in base64,
decimated for display to at most :data:`TRAJECTORY_POINTS` / :data:`SERIES_POINTS` points per
estimate, keeping each bucket's extremes; statistics and histograms come from every value), and
a Content-Security-Policy (``default-src 'none'``, the script allowed by its hash) forbids any
network load. Every string from the user is escaped (HTML text) or set with ``textContent``.
"""

from __future__ import annotations

import base64
import datetime
import hashlib
import json
import math
import os
import platform
import shlex
from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources
from typing import Any

import numpy as np

from slameval.core.coverage import COMPARABLE_POINTS, is_comparable
from slameval.core.errors import SlamevalError
from slameval.output.markup import esc, header_cells, page, plain_text
from slameval.output.view import (
    REL_ERRORS,
    Figures,
    View,
    axis_label,
    box_summary,
    breaks_of,
    common_t0,
    decimate_indices,
    display_origin,
    histogram_edges,
    jumps_of,
    keep_run_ends,
    origin_note,
    segment_errors,
    segment_lengths,
    sub_errors,
    sub_lengths,
    views_of,
    x_values,
)

TRAJECTORY_POINTS = 40_000
SERIES_POINTS = 40_000
ERROR_VECTORS = 60
CURVE_POINTS = 5_000  # per estimate and line of a curve panel (error components, trajectory page)
MAX_LIST_NUMBERS = 64  # longer number lists of the JSON are not spread over the numbers table
STAT_KEYS = ("rmse", "mean", "median", "std", "min", "max", "sse", "n")


# --------------------------------------------------------------------------- entry points


def write_report(results: list, path: str, *, ref_info: dict | None = None, argv: list[str] | None = None,
                 title: str | None = None, quiet: bool = False, json_obj: dict | None = None) -> None:
    """Write the report of ``results`` [(result, est_info), ...] to ``path`` atomically.

    ``argv`` is the command line shown for reproduction; ``json_obj`` the command's ``--json``
    object when it is more than :func:`json_object` rebuilds (e.g. pooled KITTI sequences)."""
    _write_page(path, lambda: render_report(results, ref_info=ref_info, argv=argv, title=title, quiet=quiet,
                                            json_obj=json_obj))


def _write_page(path: str, render: Callable[[], str]) -> None:
    """The page ``render()`` makes, written to ``path`` atomically; the path is checked before
    the work of rendering it."""
    from slameval.formats.write import atomic_write, check_output

    if not path:
        raise SlamevalError("--report needs a file name")
    check_output(path, "the report")
    atomic_write(path, render())


def render_report(results: list, *, ref_info: dict | None = None, argv: list[str] | None = None,
                  title: str | None = None, quiet: bool = False, json_obj: dict | None = None) -> str:
    """The HTML text of the report (see :func:`write_report`)."""
    from slameval.output.progress import Progress

    figs = views_of(results)
    with Progress(3, "writing the report", not quiet) as bar:
        hashes = _hashes(ref_info, results)
        bar.set(1)
        payload = _payload(figs)
        bar.set(2)
        raw = _to_jsonable(json_object(results, ref_info) if json_obj is None else json_obj)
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


# --------------------------------------------------------------------------- data for the page


def _b64(a: np.ndarray, dtype: str) -> str:
    return base64.b64encode(np.ascontiguousarray(a, dtype=dtype).tobytes()).decode("ascii")


def _stamps(stamps_ns: np.ndarray | None, idx: np.ndarray) -> dict | None:
    if stamps_ns is None:
        return None
    sec, frac = np.divmod(stamps_ns[idx].astype(np.int64), 1_000_000_000)
    return {"sec": _b64(sec.astype(np.float64), "<f8"), "ns": _b64(frac.astype(np.int32), "<i4")}


def _breaks(breaks: np.ndarray) -> str | None:
    return _b64(breaks, "<i4") if len(breaks) else None


def _trajectory_data(view: View, origin: np.ndarray) -> dict:
    """What the trajectory panel draws of one estimate: the display indices ``idx`` into its
    matched poses with the reference and estimate there (minus ``origin``), the value each is
    coloured by, where the line breaks (``breaks``: positions in ``idx`` after a gap), the
    error vectors and the start and end. An rpe view (``dots``) gives its errors on the
    reference at each pair's start instead of an estimate."""
    if view.on_path:
        idx = decimate_indices(view.errors, TRAJECTORY_POINTS)
        at = view.at[idx]
        return {"dots": True, "idx": _b64(at, "<i4"), "ref": _b64(view.ref[at] - origin, "<f4"),
                "est": _b64(view.ref[at] - origin, "<f4"), "val": _b64(view.errors[idx], "<f8"),
                "vmin": float(np.min(view.errors)), "vmax": float(np.max(view.errors)),
                "stamps": _stamps(view.stamps_ns, at), "breaks": None, "vec": None, "start": None, "end": None}
    values = view.values if view.n > 0 else None
    idx = keep_run_ends(decimate_indices(values if values is not None else view.n, TRAJECTORY_POINTS), view.runs)
    vec = decimate_indices(view.n, ERROR_VECTORS)
    return {
        "dots": False,
        "idx": _b64(idx, "<i4"),
        "ref": _b64(view.ref[idx] - origin, "<f4"),
        "est": _b64(view.est[idx] - origin, "<f4"),
        "val": _b64(values[idx], "<f8") if values is not None else None,
        "vmin": float(np.min(values)) if values is not None else None,
        "vmax": float(np.max(values)) if values is not None else None,
        "stamps": _stamps(view.stamps_ns, idx),
        "breaks": _breaks(breaks_of(idx, view.runs)),
        "vec": _b64(np.concatenate([view.ref[vec], view.est[vec]], axis=1) - np.tile(origin, 2), "<f4")
        if view.vectors else None,
        "start": (view.est[0] - origin).tolist() if view.n else None,
        "end": (view.est[-1] - origin).tolist() if view.n else None,
    }


def jump_text(jump: Any) -> str:
    """One event of the diagnosis as the report lists it: where (seconds from the reference's
    start, else the pose), how large, what kind."""
    deg = "" if jump.size_deg is None else f", {jump.size_deg:.3g} deg"
    return f"{jump.where()}: {jump.size_m:.3g} m{deg}, {jump.kind.replace('_', ' ')}"


def _jump_data(view: View, origin: np.ndarray, t0: int | None) -> list[dict]:
    """The diagnosis's jumps of a view, for the page to mark and to go to: the pose ``index``,
    its position (minus ``origin``), its x on each axis of the error panel and its error."""
    out = []
    for jump in jumps_of(view):
        k = np.array([jump.index])
        out.append({"index": int(jump.index), "kind": jump.kind, "text": jump_text(jump),
                    "pos": (view.est[jump.index] - origin).tolist(),
                    "t": float(x_values(view, k, "time", t0)[0][0]) if view.stamps_ns is not None else None,
                    "d": float(view.distances[jump.index]), "err": float(view.errors[jump.index])})
    return out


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


def _payload(figs: Figures) -> dict:
    kind = KINDS[figs.metric]
    views = figs.views
    with_ref = max(views, key=lambda v: v.n)
    origin = display_origin(with_ref.ref)
    t0 = common_t0(views)
    estimates = []
    for view in views:
        e = {"label": plain_text(view.label), "n": int(view.n), **_trajectory_data(view, origin),
             "jumps": _jump_data(view, origin, t0)}
        if kind.series and len(view.errors):
            runs = view.runs[view.at]
            k = keep_run_ends(decimate_indices(view.errors, SERIES_POINTS), runs)
            at = view.at[k]
            e["series"] = {
                "n": int(len(view.errors)),
                "at": _b64(at, "<i4"),
                "err": _b64(view.errors[k], "<f8"),
                "t": _b64(x_values(view, at, "time", t0)[0], "<f8") if view.stamps_ns is not None else None,
                "d": _b64(view.distances[at], "<f8"),
                "stamps": _stamps(view.stamps_ns, at),
                "breaks": _breaks(breaks_of(k, runs)),
            }
            e["stats"] = view.result.stats.to_dict()
        estimates.append(e)
    ref_idx = keep_run_ends(decimate_indices(with_ref.n, TRAJECTORY_POINTS), with_ref.runs)
    out = {
        "metric": figs.metric,
        "title": figs.title,
        "unit": figs.unit,
        "alignment": figs.alignment,
        "colourLabel": figs.colour_label,
        "valueLabel": kind.value_label(figs),
        "origin": [float(x) for x in origin],
        "originNote": origin_note(origin),
        "axisLabels": {a: axis_label(a, origin) for a in "xyz"},
        "refLabel": "reference",
        "refLine": _b64(with_ref.ref[ref_idx] - origin, "<f4"),
        "refBreaks": _breaks(breaks_of(ref_idx, with_ref.runs)),
        "refStart": (with_ref.ref[0] - origin).tolist() if with_ref.n else None,
        "refEnd": (with_ref.ref[-1] - origin).tolist() if with_ref.n else None,
        "estimates": estimates,
        "hasStamps": any(v.stamps_ns is not None for v in views),
        "histogram": _histogram(figs, kind),
        "groups": kind.groups(figs) if kind.groups else [],
        "curves": kind.curves(figs) if kind.curves else [],
    }
    return out


def _histogram(figs: Figures, kind: ReportKind) -> dict | None:
    if kind.histogram is None:
        return None
    values, xlabel = kind.histogram(figs)
    nonempty = [v for v in values if len(v)]
    if not nonempty:
        return None
    edges = histogram_edges(np.concatenate(nonempty))
    return {
        "xlabel": xlabel,
        "edges": edges.tolist(),
        "counts": [np.histogram(v, bins=edges)[0].tolist() for v in values],
        "boxes": [box_summary(v) for v in values],
    }


def _short_title(figs: Figures) -> str:
    return figs.title.split(",")[0]


def _error_values(figs: Figures) -> tuple[list[np.ndarray], str]:
    return [np.asarray(v.errors, dtype=np.float64) for v in figs.views], _short_title(figs)


def _segment_values(figs: Figures) -> tuple[list[np.ndarray], str]:
    return ([100.0 * np.asarray(v.result.segments.t_err, dtype=np.float64) for v in figs.views],
            "segment translation error (%)")


def _delta_groups(figs: Figures) -> list[dict]:
    """Box plots against the delta."""
    views = figs.views
    cats: dict[str, list[dict | None]] = {}
    for i, v in enumerate(views):
        cats.setdefault(f"{v.result.delta:g} {v.result.delta_unit}", [None] * len(views))[i] = box_summary(v.errors)
    return [{"title": f"{_short_title(figs)} against delta", "xlabel": "delta",
             "ylabel": f"error ({figs.unit})", "categories": list(cats), "boxes": list(cats.values())}]


def _segment_groups(figs: Figures) -> list[dict]:
    """Box plots of the segment errors against the segment length."""
    lengths = segment_lengths(figs.views)
    out = []
    for key, scale, ylabel in (("t_err", 100.0, "translation error (%)"),
                               ("r_err", 180.0 / math.pi * 100.0, "rotation error (deg / 100 m)")):
        boxes = [[box_summary(segment_errors(v, length, key, scale)) for v in figs.views] for length in lengths]
        out.append({"title": f"segment {ylabel.split(' (')[0]} per length", "xlabel": "segment length (m)",
                    "ylabel": ylabel, "categories": [f"{x:g}" for x in lengths], "boxes": boxes})
    return out


def _rel_groups(figs: Figures) -> list[dict]:
    """Box plots of each error kind against the sub-trajectory length."""
    lengths = sub_lengths(figs.views)
    out = []
    for name, ylabel in REL_ERRORS:
        boxes = []
        for length in lengths:
            row = []
            for v in figs.views:
                errors = sub_errors(v, length, name)
                row.append(box_summary(errors) if errors is not None else None)
            boxes.append(row)
        out.append({"title": f"{ylabel.split(' (')[0]} per sub-trajectory length",
                    "xlabel": "sub-trajectory length (m)", "ylabel": ylabel,
                    "categories": [f"{x:g}" for x in lengths], "boxes": boxes})
    return out


def _kitti_curves(figs: Figures) -> list[dict]:
    def series(groups_of: Callable[[Any], list], attr: str) -> list[dict]:
        out = []
        for i, v in enumerate(figs.views):
            kept = [g for g in groups_of(v.result) if getattr(g, attr) is not None]
            out.append({"est": i, "x": [float(g.key) for g in kept], "y": [float(getattr(g, attr)) for g in kept]})
        return out

    return [
        {"title": "translation error per segment length", "xlabel": "segment length (m)",
         "ylabel": "translation error (%)", "series": series(lambda r: r.lengths, "t_err_pct")},
        {"title": "rotation error per segment length", "xlabel": "segment length (m)",
         "ylabel": "rotation error (deg / 100 m)", "series": series(lambda r: r.lengths, "r_err_deg_per_100m")},
        {"title": "translation error per speed", "xlabel": "speed (m/s)", "ylabel": "translation error (%)",
         "series": series(lambda r: r.speeds, "t_err_pct")},
        {"title": "rotation error per speed", "xlabel": "speed (m/s)", "ylabel": "rotation error (deg / 100 m)",
         "series": series(lambda r: r.speeds, "r_err_deg_per_100m")},
    ]


COMPONENT_COLOURS = ("#d62728", "#2ca02c", "#1f77b4")  # x / roll, y / pitch, z / yaw
COMPONENT_DASHES: tuple[list[int], ...] = ([], [6, 4], [2, 3])  # per component when several estimates share a colour


def _breakdown_curves(figs: Figures) -> list[dict]:
    """ape: the error's components over time (pose index without stamps), from
    :meth:`~slameval.metrics.absolute.ApeResult.breakdown`: x, y, z of the position error (m, in the
    reference's frame) and roll, pitch, yaw of the rotation error (deg)."""
    views = figs.views
    several = len(views) > 1
    t0 = common_t0(views)
    parts = [v.result.breakdown() for v in views]
    out = []
    for names, unit, what in ((("x", "y", "z"), "m", "position error per axis (reference frame)"),
                              (("roll", "pitch", "yaw"), "deg", "rotation error: roll, pitch, yaw")):
        series, xlabel = [], ""
        for i, (view, part) in enumerate(zip(views, parts)):
            runs = view.runs[view.at]
            for c, name in enumerate(names):
                if name not in part:
                    continue
                k = keep_run_ends(decimate_indices(part[name], CURVE_POINTS), runs)
                x, xlabel = x_values(view, view.at[k], "time", t0)
                series.append({"est": i, "name": name, "x": x.tolist(), "y": part[name][k].tolist(),
                               "breaks": breaks_of(k, runs).tolist(),
                               "colour": None if several else COMPONENT_COLOURS[c],
                               "dash": COMPONENT_DASHES[c] if several else None})
        if series:
            key = [{"label": n + (f" ({['solid', 'dashed', 'dotted'][c]})" if several else ""),
                    "colour": "#555" if several else COMPONENT_COLOURS[c]} for c, n in enumerate(names)]
            out.append({"title": f"{what} over {xlabel.split(' (')[0]}", "xlabel": xlabel,
                        "ylabel": f"error ({unit})", "series": series, "line": True, "key": key})
    return out


def _hashes(ref_info: dict | None, results: list) -> dict[str, str | None]:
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
    from slameval.formats import file_sha256

    try:
        return file_sha256(path) if os.path.exists(path) else None
    except OSError:
        return None


# --------------------------------------------------------------------------- HTML


def _num(v: Any) -> str:
    """Display text of a number: 6 significant digits (ints whole)."""
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v)).lower()
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if v is None:
        return "—"
    f = float(v)
    if not math.isfinite(f):
        return str(f)
    return f"{f:.6g}"


def _exact(v: Any) -> str:
    if isinstance(v, (int, np.integer)) and not isinstance(v, bool):
        return str(int(v))
    return repr(float(v))


def _cell(value: Any, path: str | None = None, cls: str = "num") -> str:
    if value is None:
        return '<td class="none">—</td>'
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        return f"<td>{esc(value)}</td>"
    attrs = f' class="{cls}"'
    if path is not None:
        attrs += f' data-path="{esc(path)}" data-value="{esc(_exact(value))}" title="{esc(_exact(value))}"'
    return f"<td{attrs}>{esc(_num(value))}</td>"


def _prefix(i: int, n: int) -> str:
    return f"results[{i}]." if n > 1 else ""


def _to_jsonable(o: Any) -> Any:
    if isinstance(o, dict):
        return {str(k): _to_jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_to_jsonable(v) for v in o]
    if isinstance(o, np.ndarray):
        return _to_jsonable(o.tolist())
    if isinstance(o, np.generic):
        return _to_jsonable(o.item())
    if isinstance(o, float) and not math.isfinite(o):
        return None
    return o


def _flatten(o: Any, path: str = "") -> list[tuple[str, object]]:
    """(JSON path, number) for every number of ``o``; long lists of numbers stay whole."""
    out: list[tuple[str, object]] = []
    if isinstance(o, dict):
        for k, v in o.items():
            out += _flatten(v, f"{path}.{k}" if path else str(k))
    elif isinstance(o, list):
        if len(o) > MAX_LIST_NUMBERS and all(isinstance(x, (int, float)) for x in o):
            out.append((path, f"[{len(o)} numbers]"))
        else:
            for i, v in enumerate(o):
                out += _flatten(v, f"{path}[{i}]")
    elif isinstance(o, bool) or o is None or isinstance(o, str):
        out.append((path, o))
    elif isinstance(o, (int, float)):
        out.append((path, o))
    return out


def _script_json(obj: Any) -> str:
    text = json.dumps(obj, separators=(",", ":"), allow_nan=False)
    return (text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")
            .replace("\u2028", "\\u2028").replace("\u2029", "\\u2029"))


def _asset(name: str) -> str:
    return resources.files("slameval.output").joinpath("assets").joinpath(name).read_text(encoding="utf-8")


def _csp_hash(text: str) -> str:
    return "'sha256-" + base64.b64encode(hashlib.sha256(text.encode("utf-8")).digest()).decode("ascii") + "'"


def _document(figs: Figures, results: list, ref_info: dict | None, argv: list[str] | None, title: str | None,
              hashes: dict[str, str | None], payload: dict, raw: Any) -> str:
    n = len(results)
    head_title = title or f"slameval report: {figs.title}"
    header = [f'<header><h1 id="title">{esc(head_title)}</h1>',
              f'<p class="sub">{esc(figs.alignment)}; {n} estimate{"s" if n > 1 else ""}'
              + (f"; reference {esc(ref_info.get('path'))}" if ref_info else "") + "</p></header>"]
    sections = [_summary_section(figs, results), VIEWS_SECTION, _inputs_section(ref_info, results, hashes),
                _alignment_section(figs, results), _sync_section(results)]
    return _report_page(head_title, header, sections, payload, raw, argv)


# the interactive panels' place in a page (drawn there by the page's script)
VIEWS_SECTION = ('<section id="views"><h2>Views</h2><p class="hint">Drag to pan, wheel to zoom, double-click to '
                 'reset; hover a line for its values.</p><div class="panels" id="panels"></div></section>')


def _report_page(title: str, header: list[str], sections: list[str], payload: dict, raw: Any,
                 argv: list[str] | None) -> str:
    """A whole report page: ``header``, then in ``<main>`` the ``sections`` and the reproduce
    section (``argv``: the command line, None from Python), then the tooltip, the data the
    script draws (``payload``), the JSON shown (``raw``) and the script, under a CSP that
    admits only these inline script and style."""
    from slameval.version import __version__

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


def _summary_section(figs: Figures, results: list) -> str:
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
            p = _prefix(i, n)
            cells = _cell(d["stats"][keys[0]], f"{p}stats.{keys[0]}")
            if with_cov:
                cells += _coverage_cell(res) + _warnings_cell(res, i)
            cells += "".join(_cell(d["stats"][k], f"{p}stats.{k}") for k in keys[1:])
            cells += "".join(_cell(d.get(k), f"{p}{k}") for k, _ in extra)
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


def _ape_columns(results: list) -> list[tuple[str, str]]:
    """The statistics table's further columns: (key of the result's JSON, heading)."""
    if any(r.rmse_pct is not None for r, _ in results):
        return [("path_length", "path (m)"), ("rmse_pct", "rmse % of path")]
    return []


def _rpe_columns(results: list) -> list[tuple[str, str]]:
    return [("n_pairs", "pairs")]


def _kitti_summary(figs: Figures, results: list) -> str:
    n = len(results)
    out = ['<table id="kitti" class="stats"><thead><tr><th>estimate</th><th>translation error (%)</th>'
           "<th>rotation error (deg / 100 m)</th><th>rotation error (deg / m)</th><th>segments</th>"
           "<th>sequences</th><th>protocol</th></tr></thead><tbody>"]
    groups = []
    for i, (res, info) in enumerate(results):
        d = _to_jsonable(res.to_dict())
        p = _prefix(i, n)
        label = esc(str(info.get("label") or os.path.basename(str(info.get("path", "")))))
        out.append(f'<tr data-est="{i}"><th class="label">{label}</th>'
                   + "".join(_cell(d.get(k), p + k) for k in ("t_err_pct", "r_err_deg_per_100m", "r_err_deg_per_m",
                                                              "n_segments", "n_sequences"))
                   + f"<td>{esc(d.get('protocol', ''))}</td></tr>")
        for key, name, head in (("lengths", "length", "length (m)"), ("speeds", "speed", "speed (m/s)")):
            rows = "".join(
                "<tr>" + "".join(_cell(g.get(c), f"{p}{key}[{k}].{c}") for c in (name, "t_err_pct",
                                                                                 "r_err_deg_per_100m", "n"))
                + "</tr>" for k, g in enumerate(d.get(key, [])))
            groups.append(f'<table class="stats kitti-{key}"><caption>{label}: per {name}</caption>'
                          f"<thead><tr><th>{esc(head)}</th><th>translation error (%)</th>"
                          f"<th>rotation error (deg / 100 m)</th><th>segments</th></tr></thead><tbody>{rows}"
                          "</tbody></table>")
    out.append("</tbody></table>")
    out.append('<p class="hint">No alignment (as the devkit); a dash: fewer than 3 segments.</p>')
    return "".join(out) + '<div class="cards">' + "".join(f'<div class="card">{g}</div>' for g in groups) + "</div>"


REL_COLUMNS = (("trans", "rmse", "trans rmse (m)"), ("trans", "median", "trans median (m)"),
               ("trans_pct", "mean", "trans mean (%)"), ("rot", "mean", "rot mean (deg)"),
               ("rot_per_m", "mean", "rot mean (deg/m)"), ("yaw", "mean", "yaw mean (deg)"),
               ("gravity", "mean", "gravity mean (deg)"))


def _rel_summary(figs: Figures, results: list) -> str:
    n = len(results)
    out = ['<table id="rel" class="stats"><thead><tr><th>estimate</th><th>length (m)</th><th>n</th>']
    out.append(header_cells(head for _, _, head in REL_COLUMNS))
    out.append("</tr></thead><tbody>")
    for i, ((res, _), view) in enumerate(zip(results, figs.views)):
        d = _to_jsonable(res.to_dict())
        p = _prefix(i, n)
        for k, x in enumerate(d["lengths"]):
            q = f"{p}lengths[{k}]."
            row = (f'<tr data-est="{i}"><th class="label">{esc(view.label)}</th>{_cell(x["length"], q + "length")}'
                   f'{_cell(x["n"], q + "n")}')
            row += "".join(_cell(x[kind][stat], f"{q}{kind}.{stat}") for kind, stat, _ in REL_COLUMNS)
            out.append(row + "</tr>")
    out.append("</tbody></table>")
    out.append('<p class="hint">Every statistic of every error kind is in the table of every number below.</p>')
    return "".join(out)


@dataclass(frozen=True)
class ReportKind:
    """What the report shows of one metric kind besides what it shows of every kind."""

    value_label: Callable[[Figures], str]  # what the value a pose is coloured by and hovered with is
    series: bool = False  # the error over time / distance / index, with its statistics
    histogram: Callable[[Figures], tuple[list[np.ndarray], str]] | None = None  # values per estimate, x label
    groups: Callable[[Figures], list[dict]] | None = None  # box plots against a category
    curves: Callable[[Figures], list[dict]] | None = None
    columns: Callable[[list], list[tuple[str, str]]] | None = None  # of the statistics table
    summary: Callable[[Figures, list], str] | None = None  # the kind's own tables in the summary


KINDS: dict[str, ReportKind] = {
    "ape": ReportKind(_short_title, series=True, histogram=_error_values, columns=_ape_columns,
                      curves=_breakdown_curves),
    "rpe": ReportKind(lambda figs: f"error of the pair starting here ({figs.unit})", series=True,
                histogram=_error_values, groups=_delta_groups, columns=_rpe_columns),
    "kitti": ReportKind(lambda figs: figs.colour_label, histogram=_segment_values, groups=_segment_groups,
                  curves=_kitti_curves, summary=_kitti_summary),
    "rel": ReportKind(lambda figs: figs.colour_label, groups=_rel_groups, summary=_rel_summary),
}


def _inputs_section(ref_info: dict | None, results: list, hashes: dict[str, str | None]) -> str:
    rows = []
    entries = ([("reference", ref_info)] if ref_info else []) + [
        (f"estimate {i + 1}" if len(results) > 1 else "estimate", info) for i, (_, info) in enumerate(results)]
    for role, info in entries:
        path = info.get("path")
        digest = hashes.get(path) if path is not None else None
        rows.append(
            f"<tr><th>{esc(role)}</th><td class=\"path\">{esc(path)}</td><td>{esc(info.get('format', ''))}</td>"
            f"{_cell(info.get('n'))}<td>{esc(info.get('topic', ''))}</td>"
            f"<td class=\"hash\">{esc(digest) if digest else '—'}</td></tr>"
        )
    return ('<section id="inputs"><h2>Inputs</h2><table class="kv"><thead><tr><th>role</th><th>file</th>'
            "<th>format</th><th>poses</th><th>topic</th><th>sha256</th></tr></thead><tbody>"
            + "".join(rows) + "</tbody></table></section>")


def _alignment_section(figs: Figures, results: list) -> str:
    if not all(hasattr(r, "alignment") for r, _ in results):
        return ""
    n = len(results)
    out = ['<section id="alignment"><h2>Alignment</h2>',
           '<p class="hint">p &rarr; s R p + t applied to the estimate.</p><div class="cards">']
    for i, ((res, _), view) in enumerate(zip(results, figs.views)):
        a = _to_jsonable(res.alignment.to_dict())
        p = _prefix(i, n) + "alignment."
        rot = "".join("<tr>" + "".join(_cell(a["rotation"][r][c], f"{p}rotation[{r}][{c}]") for c in range(3))
                      + "</tr>" for r in range(3))
        trans = "<tr>" + "".join(_cell(a["translation"][c], f"{p}translation[{c}]") for c in range(3)) + "</tr>"
        out.append(
            f'<div class="card"><h3>{esc(view.label)}</h3><table class="kv">'
            f"<tr><th>method</th><td>{esc(a['method'])} ({esc(res.alignment.title)})</td></tr>"
            f"<tr><th>poses used</th>{_cell(a['n_used'], p + 'n_used')}</tr>"
            f"<tr><th>scale s</th>{_cell(a['scale'], p + 'scale')}</tr>"
            + (f"<tr><th>extrinsic X</th><td>{esc(res.extrinsic.line())}</td></tr>"
               if getattr(res, "extrinsic", None) is not None else "") + "</table>"
            f'<table class="matrix"><caption>rotation R</caption>{rot}</table>'
            f'<table class="matrix"><caption>translation t (m)</caption>{trans}</table></div>'
        )
    out.append("</div></section>")
    return "\n".join(out)


def _sync_section(results: list) -> str:
    n = len(results)
    keys = ("method", "max_dt", "offset", "n_matched", "n_ref", "n_est", "dt_mean", "dt_max")
    heads = ("method", "max dt (s)", "offset (s)", "matched", "reference poses", "estimate poses",
             "mean |dt| (s)", "max |dt| (s)")
    out = ['<section id="sync"><h2>Association</h2><table class="stats"><thead><tr><th>estimate</th>'
           + header_cells(heads) + "</tr></thead><tbody>"]
    labels = [str(info.get("label") or os.path.basename(str(info.get("path", "")))) for _, info in results]
    for i, (res, _) in enumerate(results):
        d = _to_jsonable(res.to_dict())
        syncs = d.get("sync")
        if isinstance(syncs, dict):
            syncs, paths = [syncs], [_prefix(i, n) + "sync."]
        elif isinstance(syncs, list):  # kitti: one per sequence
            paths = [_prefix(i, n) + f"sync[{q}]." for q in range(len(syncs))]
        else:
            continue
        for q, (s, p) in enumerate(zip(syncs, paths)):
            name = labels[i] + (f" (sequence {q + 1})" if len(syncs) > 1 else "")
            out.append(f'<tr><th class="label">{esc(name)}</th>'
                       + "".join(_cell(s.get(k), p + k) for k in keys) + "</tr>")
    out.append("</tbody></table></section>")
    return "\n".join(out)


def _reproduce_section(version: str, command: str, now: str, raw: Any) -> str:
    numbers = []
    for path, value in _flatten(raw):
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            numbers.append(f"<tr><td><code>{esc(path)}</code></td>{_cell(value, path)}</tr>")
        else:
            numbers.append(f"<tr><td><code>{esc(path)}</code></td><td>{esc(_num(value) if value is None else value)}"
                           "</td></tr>")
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


# --------------------------------------------------------------------------- trajectories alone (slameval plot)

def write_trajectory_report(plotted: Any, path: str, *, argv: list[str] | None = None, quiet: bool = False) -> None:
    """Write the HTML page of ``plotted`` (:class:`slameval.output.trajectories.PlottedSet`)
    to ``path`` atomically: the interactive trajectory view, x / y / z and roll / pitch / yaw
    over time, the inputs with their sha256, and the command."""
    _write_page(path, lambda: render_trajectory_report(plotted, argv=argv, quiet=quiet))


def render_trajectory_report(plotted: Any, *, argv: list[str] | None = None, quiet: bool = False) -> str:
    """The HTML text of :func:`write_trajectory_report`."""
    from slameval.output.progress import Progress
    from slameval.output.trajectories import CURVES, curve, curve_label, first_stamp, series_of, shown_origin
    from slameval.output.view import run_labels

    items = plotted.all
    origin = shown_origin(plotted)
    t0 = first_stamp(items)
    with Progress(2, "writing the report", not quiet) as bar:
        hashes = _hashes(None, [(None, p.info) for p in items])
        bar.set(1)
        estimates, curves = [], []
        series = [series_of(p, t0) for p in items]
        runs = [run_labels(p.trajectory.stamps_ns, len(p.trajectory)) for p in items]
        for item, run in zip(items, runs):
            t = item.trajectory
            idx = keep_run_ends(decimate_indices(len(t), TRAJECTORY_POINTS), run)
            pts = t.positions[idx] - origin
            estimates.append({
                "label": plain_text(item.label), "n": len(t), "dots": False, "idx": _b64(idx, "<i4"),
                "ref": _b64(pts, "<f4"),
                "est": _b64(pts, "<f4"), "val": None, "vmin": None, "vmax": None,
                "stamps": _stamps(t.stamps_ns, idx), "breaks": _breaks(breaks_of(idx, run)), "vec": None,
                "start": pts[0].tolist() if len(t) else None, "end": pts[-1].tolist() if len(t) else None,
                "isRef": item is plotted.reference,
            })
        xlabel = "time (s)" if t0 is not None else "pose index"
        for name in CURVES:
            lines = []
            for i, (s, run) in enumerate(zip(series, runs)):
                if name not in s or not len(s[name]):
                    continue
                x, y, b = curve(s, name, run, origin, CURVE_POINTS)
                lines.append({"est": i, "x": x.tolist(), "y": y.tolist(), "breaks": b.tolist()})
            if lines:
                curves.append({"title": f"{name} over {xlabel.split(' (')[0]}", "xlabel": xlabel,
                               "ylabel": curve_label(name, origin), "series": lines, "line": True})
        first = items[0]
        payload = {
            "metric": "trajectories", "title": plain_text(plotted.title), "unit": "m",
            "alignment": plain_text(plotted.title),
            "colourLabel": "", "valueLabel": "", "origin": [float(x) for x in origin],
            "originNote": origin_note(origin), "axisLabels": {a: axis_label(a, origin) for a in "xyz"},
            "proj": plotted.plane if plotted.plane != "xyz" else "xy",
            "refLabel": plain_text(first.label),
            "refLine": estimates[0]["ref"] if plotted.reference is not None else "",
            "refBreaks": estimates[0]["breaks"] if plotted.reference is not None else None,
            "refStart": None, "refEnd": None, "estimates": estimates, "hasStamps": t0 is not None,
            "histogram": None, "groups": [], "curves": curves,
        }
        raw = _to_jsonable(plotted.to_dict())
        bar.set(2)
    title = f"slameval plot: {plotted.title}"
    rows = []
    for i, p in enumerate(items):
        d = _to_jsonable(p.to_dict())
        where = "reference." if p is plotted.reference else f"trajectories[{i - (plotted.reference is not None)}]."
        a = d.get("alignment")
        rows.append(f'<tr data-est="{i}"><th class="label">{esc(p.label)}</th>{_cell(d["n"], where + "n")}'
                    f'{_cell(d["duration_s"], where + "duration_s")}{_cell(d["path_length"], where + "path_length")}'
                    f"<td>{esc(a['method'] if a else ('reference' if p is plotted.reference else 'as given'))}</td>"
                    f'{_cell(a["scale"] if a else None, where + "alignment.scale")}'
                    f'{_cell(d["sync"]["n_matched"] if d.get("sync") else None, where + "sync.n_matched")}</tr>')
    summary = ('<section id="summary"><h2>Summary</h2><table id="stats" class="stats"><thead><tr><th>trajectory</th>'
               + header_cells(("poses", "duration (s)", "path (m)", "alignment", "scale", "associated poses"))
               + "</tr></thead><tbody>" + "".join(rows) + "</tbody></table></section>")
    ref_info = plotted.reference.info if plotted.reference is not None else None
    header = [f'<header><h1 id="title">{esc(title)}</h1><p class="sub">{len(plotted.trajectories)} '
              f'trajector{"ies" if len(plotted.trajectories) > 1 else "y"}</p></header>']
    sections = [summary, VIEWS_SECTION, _inputs_section(ref_info, [(None, p.info) for p in plotted.trajectories],
                                                        hashes)]
    return _report_page(title, header, sections, payload, raw, argv)
