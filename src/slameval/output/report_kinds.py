"""What the report shows of each metric kind besides what it shows of every kind
(:data:`KINDS`): the value a pose is coloured by, the histogram's values, the box plots
against a category (delta, segment or sub-trajectory length), the curves (kitti's errors per
length and speed, ape's error components over time), the statistics table's further columns
and the kind's own summary tables (kitti, rel)."""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from slameval.output.markup import esc, header_cells
from slameval.output.report_cells import CURVE_POINTS, cell, result_prefix, to_jsonable
from slameval.output.view import (
    REL_ERRORS,
    Figures,
    box_summary,
    breaks_of,
    common_t0,
    decimate_indices,
    keep_run_ends,
    segment_errors,
    segment_lengths,
    sub_errors,
    sub_lengths,
    x_values,
)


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
        d = to_jsonable(res.to_dict())
        p = result_prefix(i, n)
        label = esc(str(info.get("label") or os.path.basename(str(info.get("path", "")))))
        out.append(f'<tr data-est="{i}"><th class="label">{label}</th>'
                   + "".join(cell(d.get(k), p + k) for k in ("t_err_pct", "r_err_deg_per_100m", "r_err_deg_per_m",
                                                             "n_segments", "n_sequences"))
                   + f"<td>{esc(d.get('protocol', ''))}</td></tr>")
        for key, name, head in (("lengths", "length", "length (m)"), ("speeds", "speed", "speed (m/s)")):
            rows = "".join(
                "<tr>" + "".join(cell(g.get(c), f"{p}{key}[{k}].{c}") for c in (name, "t_err_pct",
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
        d = to_jsonable(res.to_dict())
        p = result_prefix(i, n)
        for k, x in enumerate(d["lengths"]):
            q = f"{p}lengths[{k}]."
            row = (f'<tr data-est="{i}"><th class="label">{esc(view.label)}</th>{cell(x["length"], q + "length")}'
                   f'{cell(x["n"], q + "n")}')
            row += "".join(cell(x[kind][stat], f"{q}{kind}.{stat}") for kind, stat, _ in REL_COLUMNS)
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
