"""The data a report page's script draws, embedded in the page as JSON: per estimate the
trajectory (typed arrays in base64, decimated for display to at most
:data:`TRAJECTORY_POINTS` / :data:`SERIES_POINTS` points, keeping each bucket's extremes), the
error series, the diagnosis's jumps, and per metric kind the histogram, box plots and curves
(:mod:`slameval.output.report_kinds`); statistics and histograms come from every value.
Positions are given minus the display origin (:func:`~slameval.output.view.display_origin`)."""

from __future__ import annotations

import base64
from typing import TYPE_CHECKING, Any

import numpy as np

from slameval.output.markup import plain_text
from slameval.output.view import (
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
    x_values,
)

if TYPE_CHECKING:
    from slameval.output.report_kinds import ReportKind

TRAJECTORY_POINTS = 40_000


SERIES_POINTS = 40_000


ERROR_VECTORS = 60




def payload_of(figs: Figures, kind: ReportKind) -> dict:
    """The data of the page of ``figs``, whose metric kind shows ``kind``'s panels."""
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
                "at": b64(at, "<i4"),
                "err": b64(view.errors[k], "<f8"),
                "t": b64(x_values(view, at, "time", t0)[0], "<f8") if view.stamps_ns is not None else None,
                "d": b64(view.distances[at], "<f8"),
                "stamps": stamps_data(view.stamps_ns, at),
                "breaks": breaks_data(breaks_of(k, runs)),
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
        "refLine": b64(with_ref.ref[ref_idx] - origin, "<f4"),
        "refBreaks": breaks_data(breaks_of(ref_idx, with_ref.runs)),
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


def _trajectory_data(view: View, origin: np.ndarray) -> dict:
    """What the trajectory panel draws of one estimate: the display indices ``idx`` into its
    matched poses with the reference and estimate there (minus ``origin``), the value each is
    coloured by, where the line breaks (``breaks``: positions in ``idx`` after a gap), the
    error vectors and the start and end. An rpe view (``dots``) gives its errors on the
    reference at each pair's start instead of an estimate."""
    if view.on_path:
        idx = decimate_indices(view.errors, TRAJECTORY_POINTS)
        at = view.at[idx]
        return {"dots": True, "idx": b64(at, "<i4"), "ref": b64(view.ref[at] - origin, "<f4"),
                "est": b64(view.ref[at] - origin, "<f4"), "val": b64(view.errors[idx], "<f8"),
                "vmin": float(np.min(view.errors)), "vmax": float(np.max(view.errors)),
                "stamps": stamps_data(view.stamps_ns, at), "breaks": None, "vec": None, "start": None, "end": None}
    values = view.values if view.n > 0 else None
    idx = keep_run_ends(decimate_indices(values if values is not None else view.n, TRAJECTORY_POINTS), view.runs)
    vec = decimate_indices(view.n, ERROR_VECTORS)
    return {
        "dots": False,
        "idx": b64(idx, "<i4"),
        "ref": b64(view.ref[idx] - origin, "<f4"),
        "est": b64(view.est[idx] - origin, "<f4"),
        "val": b64(values[idx], "<f8") if values is not None else None,
        "vmin": float(np.min(values)) if values is not None else None,
        "vmax": float(np.max(values)) if values is not None else None,
        "stamps": stamps_data(view.stamps_ns, idx),
        "breaks": breaks_data(breaks_of(idx, view.runs)),
        "vec": b64(np.concatenate([view.ref[vec], view.est[vec]], axis=1) - np.tile(origin, 2), "<f4")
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


def b64(a: np.ndarray, dtype: str) -> str:
    return base64.b64encode(np.ascontiguousarray(a, dtype=dtype).tobytes()).decode("ascii")


def stamps_data(stamps_ns: np.ndarray | None, idx: np.ndarray) -> dict | None:
    if stamps_ns is None:
        return None
    sec, frac = np.divmod(stamps_ns[idx].astype(np.int64), 1_000_000_000)
    return {"sec": b64(sec.astype(np.float64), "<f8"), "ns": b64(frac.astype(np.int32), "<i4")}


def breaks_data(breaks: np.ndarray) -> str | None:
    return b64(breaks, "<i4") if len(breaks) else None
