"""``--rerun FILE.rrd``: a metric's results as a Rerun recording (the optional extra
``rerun``: ``pip install 'slameval[rerun]'``, which brings ``rerun-sdk``; imported only here,
only when a file is written).

What the recording holds, per estimate (entity paths use the estimate's label, made safe):

- ``world/reference``: the matched reference as line strips (broken at gaps in the stamps,
  :func:`~slameval.output.view.gap_starts`), static;
- ``world/<label>/estimate``: the aligned estimate likewise (not for rpe, whose estimate is
  not in the reference's frame);
- ``world/<label>/error_vectors``: arrows from each matched reference position to the aligned
  estimate's (thinned to :data:`MAX_ARROWS`; ape, kitti and rel), static;
- ``world/<label>/pose``: the matched reference and estimate positions on the timeline, so
  scrubbing shows where each is;
- ``errors/<label>``: the per-pose error (rpe: per pair, at its start) on the timeline, a
  scalar series;
- ``description``: a text document: the title, alignment, statistics and the origin.

Timelines: ``stamp`` (the estimate's stamps as timestamps) when the poses have stamps, else
``pose`` (the pose index). Positions are float32 in Rerun, so they are written relative to
:func:`~slameval.output.view.display_origin` (nothing for ordinary coordinates; a stated,
rounded origin for UTM), which the description states.
"""

from __future__ import annotations

import re
from typing import Any

import numpy as np

from slameval.core.errors import SlamevalError
from slameval.formats.output_paths import atomic_write, check_output
from slameval.output.markup import md_text
from slameval.output.view import decimate_indices, display_origin, origin_note, views_of

MAX_ARROWS = 2_000
APPLICATION_ID = "slameval"


def _require_rerun() -> Any:
    try:
        import rerun
    except ImportError as e:
        raise SlamevalError("--rerun needs rerun-sdk: pip install 'slameval[rerun]'") from e
    return rerun


def entity_name(label: str) -> str:
    """``label`` as one entity path part: characters other than letters, digits, ``-``,
    ``_`` and ``.`` become ``_``."""
    return re.sub(r"[^A-Za-z0-9_.\-]", "_", label) or "estimate"


def _strips(points: np.ndarray, runs: np.ndarray) -> list[np.ndarray]:
    """``points`` split into one strip per run (a gap in the stamps ends a strip)."""
    cuts = np.flatnonzero(np.diff(runs)) + 1
    return [s for s in np.split(points.astype(np.float32), cuts) if len(s)]


def _timeline(rr: Any, stamps_ns: np.ndarray | None, at: np.ndarray) -> Any:
    """The time column of poses ``at``: their stamps on ``stamp``, else their index on ``pose``."""
    if stamps_ns is not None:
        return rr.TimeColumn("stamp", timestamp=stamps_ns[at].astype("datetime64[ns]"))
    return rr.TimeColumn("pose", sequence=at)


def recording_bytes(results: list, ref_info: dict | None = None) -> bytes:
    """The .rrd bytes of ``results`` [(result, est_info), ...] (one metric; see the module)."""
    rr = _require_rerun()
    figs = views_of(results)
    views = figs.views
    origin = display_origin(max(views, key=lambda v: v.n).ref)
    rec = rr.RecordingStream(APPLICATION_ID)
    stream = rec.binary_stream()
    lines = [f"# {figs.title}", "", f"{figs.alignment}; {origin_note(origin)}."]
    if ref_info is not None:
        lines.append(f"reference: {md_text(ref_info.get('path', ''))}")
    ref_view = max(views, key=lambda v: v.n)
    rec.log("world/reference", rr.LineStrips3D(_strips(ref_view.ref - origin, ref_view.runs), colors=[150, 150, 150]),
            static=True)
    for i, view in enumerate(views):
        name = f"{i}_{entity_name(view.label)}" if len(views) > 1 else entity_name(view.label)
        stats = getattr(view.result, "stats", None)
        lines.append(f"- {md_text(view.label)}: {view.n} matched poses"
                     + (f", rmse {stats.rmse:.6g} {figs.unit}" if stats is not None else ""))
        if view.n == 0:
            continue
        if not view.on_path:
            rec.log(f"world/{name}/estimate", rr.LineStrips3D(_strips(view.est - origin, view.runs)), static=True)
        if view.vectors:
            k = decimate_indices(view.n, MAX_ARROWS)
            rec.log(f"world/{name}/error_vectors",
                    rr.Arrows3D(origins=(view.ref[k] - origin).astype(np.float32),
                                vectors=(view.est[k] - view.ref[k]).astype(np.float32), colors=[214, 39, 40]),
                    static=True)
        every = np.arange(view.n, dtype=np.int64)
        shown = view.ref if view.on_path else view.est
        rec.send_columns(f"world/{name}/pose", indexes=[_timeline(rr, view.stamps_ns, every)],
                         columns=rr.Points3D.columns(positions=(shown - origin).astype(np.float32)))
        if len(view.errors):
            rec.send_columns(f"errors/{name}", indexes=[_timeline(rr, view.stamps_ns, view.at)],
                             columns=rr.Scalars.columns(scalars=np.asarray(view.errors, dtype=np.float64)))
    rec.log("description", rr.TextDocument("\n".join(lines), media_type=rr.MediaType.MARKDOWN), static=True)
    rec.flush()
    data = stream.read(flush=True) or b""
    rec.disconnect()
    return data + (stream.read(flush=True) or b"")


def write_rrd(path: str, results: list, ref_info: dict | None = None) -> None:
    """Write the Rerun recording of ``results`` [(result, est_info), ...] (ape, rpe, kitti or
    rel; see the module) to ``path`` atomically; it passes ``rerun rrd verify``."""
    check_rrd_output(path)
    atomic_write(path, recording_bytes(results, ref_info))


def check_rrd_output(path: str) -> None:
    """Refuse, before anything is read or computed, a recording that could not be written:
    a name not ending in .rrd, an unwritable place, or no rerun-sdk installed (looked up, not
    imported: importing rerun takes a while)."""
    import importlib.util


    if not path:
        raise SlamevalError("--rerun needs a file name")
    if not path.endswith(".rrd"):
        raise SlamevalError(f"--rerun: name the recording .rrd, not {path!r}", path)
    if importlib.util.find_spec("rerun") is None:
        raise SlamevalError("--rerun needs rerun-sdk: pip install 'slameval[rerun]'")
    check_output(path, "the recording")
