"""``slameval plot --report FILE.html``: the HTML page of trajectories alone (no metric): the
interactive trajectory view, x / y / z and roll / pitch / yaw over time, a summary per
trajectory, the inputs with their sha256 and the command, in the frame of every report page
(:mod:`slameval.output.report_page`)."""

from __future__ import annotations

from typing import Any

from slameval.output.markup import esc, header_cells, plain_text
from slameval.output.progress import Progress
from slameval.output.report_cells import CURVE_POINTS, cell, to_jsonable
from slameval.output.report_data import TRAJECTORY_POINTS, b64, breaks_data, stamps_data
from slameval.output.report_page import VIEWS_SECTION, input_hashes, inputs_section, report_page, write_page
from slameval.output.view import axis_label, breaks_of, decimate_indices, keep_run_ends, origin_note, run_labels


def write_trajectory_report(plotted: Any, path: str, *, argv: list[str] | None = None, quiet: bool = False) -> None:
    """Write the HTML page of ``plotted`` (:class:`slameval.output.trajectories.PlottedSet`)
    to ``path`` atomically: the interactive trajectory view, x / y / z and roll / pitch / yaw
    over time, the inputs with their sha256, and the command."""
    write_page(path, lambda: render_trajectory_report(plotted, argv=argv, quiet=quiet))


def render_trajectory_report(plotted: Any, *, argv: list[str] | None = None, quiet: bool = False) -> str:
    """The HTML text of :func:`write_trajectory_report`."""
    from slameval.output.trajectories import CURVES, curve, curve_label, first_stamp, series_of, shown_origin

    items = plotted.all
    origin = shown_origin(plotted)
    t0 = first_stamp(items)
    with Progress(2, "writing the report", not quiet) as bar:
        hashes = input_hashes(None, [(None, p.info) for p in items])
        bar.set(1)
        estimates, curves = [], []
        series = [series_of(p, t0) for p in items]
        runs = [run_labels(p.trajectory.stamps_ns, len(p.trajectory)) for p in items]
        for item, run in zip(items, runs):
            t = item.trajectory
            idx = keep_run_ends(decimate_indices(len(t), TRAJECTORY_POINTS), run)
            pts = t.positions[idx] - origin
            estimates.append({
                "label": plain_text(item.label), "n": len(t), "dots": False, "idx": b64(idx, "<i4"),
                "ref": b64(pts, "<f4"),
                "est": b64(pts, "<f4"), "val": None, "vmin": None, "vmax": None,
                "stamps": stamps_data(t.stamps_ns, idx), "breaks": breaks_data(breaks_of(idx, run)), "vec": None,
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
        raw = to_jsonable(plotted.to_dict())
        bar.set(2)
    title = f"slameval plot: {plotted.title}"
    rows = []
    for i, p in enumerate(items):
        d = to_jsonable(p.to_dict())
        where = "reference." if p is plotted.reference else f"trajectories[{i - (plotted.reference is not None)}]."
        a = d.get("alignment")
        rows.append(f'<tr data-est="{i}"><th class="label">{esc(p.label)}</th>{cell(d["n"], where + "n")}'
                    f'{cell(d["duration_s"], where + "duration_s")}{cell(d["path_length"], where + "path_length")}'
                    f"<td>{esc(a['method'] if a else ('reference' if p is plotted.reference else 'as given'))}</td>"
                    f'{cell(a["scale"] if a else None, where + "alignment.scale")}'
                    f'{cell(d["sync"]["n_matched"] if d.get("sync") else None, where + "sync.n_matched")}</tr>')
    summary = ('<section id="summary"><h2>Summary</h2><table id="stats" class="stats"><thead><tr><th>trajectory</th>'
               + header_cells(("poses", "duration (s)", "path (m)", "alignment", "scale", "associated poses"))
               + "</tr></thead><tbody>" + "".join(rows) + "</tbody></table></section>")
    ref_info = plotted.reference.info if plotted.reference is not None else None
    header = [f'<header><h1 id="title">{esc(title)}</h1><p class="sub">{len(plotted.trajectories)} '
              f'trajector{"ies" if len(plotted.trajectories) > 1 else "y"}</p></header>']
    sections = [summary, VIEWS_SECTION, inputs_section(ref_info, [(None, p.info) for p in plotted.trajectories],
                                                       hashes)]
    return report_page(title, header, sections, payload, raw, argv)
