"""Saved results: one metric result in a versioned JSON file that ``table``, ``compare`` and
:func:`load_result` read back (``--save-results FILE.json`` of ape, rpe, kitti and rel).

The file (``"format": "slameval-result"``, ``"version": 1``) is one JSON object:

- ``format``, ``version``, ``kind`` (``ape``, ``rpe``, ``kitti`` or ``rel``),
  ``slameval_version``, ``created_utc`` (ISO 8601), ``argv`` (the command line after
  ``slameval``), ``label`` (the estimate's file name, ``FILE:TOPIC`` for a bag topic);
- ``inputs``: one ``{"ref": {...}, "est": {...}}`` per (reference, estimate) pair (kitti
  ``--pairs`` has several), each with ``path``, ``format``, ``n`` (poses read), ``topic`` when
  one was read, and ``sha256`` (of the file, of a ROS 2 bag folder's files; null when the input
  could not be read again, a stream);
- ``result``: what ``--json`` prints for this result (the metric's ``to_dict()`` with ``ref`` and
  ``est``, or kitti's ``inputs``);
- ``options`` (when the command gave them; files of older slameval have none): the evaluation
  options, every field of the kind's options class (``ApeOptions``...: relation, align,
  align_first, the alignment window, robust, robust_scale, project_to_plane, estimate_offset,
  ci, ...) and ``sync`` (the ``SyncOptions``) and ``read`` (the ``ReadOptions``) as given;
- ``values``: the flat values of the result (what bench tables and gates read: ``rmse``,
  ``rmse_pct``, ``t_err_pct``, ``coverage_pct``, ``rmse_ci_lo``..., see
  :mod:`slameval.metrics.registry`); a value that is not a finite number is null;
- ``stats``: ``rmse mean median std min max sse n`` of ``errors.values`` (for ape and rpe the
  result's own ``stats``, bit for bit);
- ``errors``: the individual errors: ``what`` they are, ``unit``, ``values`` (one per matched
  pose for ape, per pose pair for rpe, per segment for kitti (t_err in %), per sub-trajectory for
  rel (trans_pct, all lengths in order)), ``stamps_ns`` (int64 ns of the estimate at each error:
  the pose, the pair's or segment's or sub-trajectory's first pose; null without timestamps) and
  ``columns`` (further per-error arrays of the kind: rpe ``end_stamps_ns``; kitti ``sequence``,
  ``first_frame``, ``length_m``, ``r_err_deg_per_100m``, ``speed_m_per_s``; rel ``length_m`` and
  each error kind).

A reader refuses a file of a newer ``version`` and anything that is not such a file, with
one line naming the file (:class:`~slameval.core.errors.SlamevalError`).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from slameval.core.errors import SlamevalError
from slameval.core.options import nest_flat, options_dict
from slameval.core.stats import error_stats, to_json_text
from slameval.core.timestamps import ns_to_float_seconds
from slameval.formats import default_label
from slameval.formats.output_paths import atomic_write
from slameval.formats.text.source import read_document
from slameval.version import __version__

FORMAT_TAG = "slameval-result"
FORMAT_VERSION = 1
# options added after result files first recorded every option: a file written before lacks them,
# and its result was evaluated with them at their defaults (off)
LATER_OPTIONS = ("estimate_extrinsic", "extrinsic", "velocity_source")
KINDS = ("ape", "rpe", "kitti", "rel")
MAX_INT_DIGITS = 30  # a result file's integers are counts and int64 stamps: more digits than this is not one


def interval(values: dict[str, Any], key: str) -> tuple[float, float] | None:
    """The confidence interval (lo, hi) of value ``key`` in flat ``values`` (``KEY_ci_lo``,
    ``KEY_ci_hi``), if any."""
    lo, hi = values.get(f"{key}_ci_lo"), values.get(f"{key}_ci_hi")
    if isinstance(lo, (int, float)) and isinstance(hi, (int, float)):
        return float(lo), float(hi)
    return None


@dataclass(frozen=True, eq=False)
class SavedResult:
    """A result file read back: ``kind``, ``label``, ``stats`` (of ``errors``), ``values`` (the
    flat values), ``errors`` (float64) with ``stamps_ns`` (int64, or None) and the unit and
    meaning of the errors, ``inputs`` [{"ref", "est"}], ``argv``, ``raw`` (the whole JSON
    object) and the ``path`` it was read from."""

    path: str
    kind: str
    label: str
    stats: dict[str, Any]
    values: dict[str, Any]
    errors: np.ndarray
    stamps_ns: np.ndarray | None
    unit: str
    what: str
    inputs: list[dict[str, Any]]
    argv: list[str]
    raw: dict[str, Any]

    @property
    def stamps_s(self) -> np.ndarray | None:
        """The stamps in float64 seconds (None without timestamps)."""
        if self.stamps_ns is None:
            return None
        return ns_to_float_seconds(self.stamps_ns)

    @property
    def result(self) -> dict[str, Any]:
        """What ``--json`` printed for this result."""
        result: dict[str, Any] = self.raw["result"]
        return result

    @property
    def warnings(self) -> list[dict[str, Any]]:
        """The result's warnings ({"code", "message", ...}); empty in files written before
        results had them."""
        found = self.result.get("warnings")
        return [w for w in found if isinstance(w, dict)] if isinstance(found, list) else []

    @property
    def coverage_pct(self) -> float | None:
        """The part of the reference the matched estimate spans, in % (None when unknown)."""
        v = self.values.get("coverage_pct")
        return float(v) if isinstance(v, (int, float)) else None

    @property
    def rmse_ci(self) -> tuple[float, float] | None:
        """The RMSE's confidence interval (lo, hi), when the result has one."""
        return interval(self.values, "rmse")

    @property
    def ref_path(self) -> str | None:
        return self.inputs[0]["ref"].get("path") if self.inputs else None

    @property
    def est_path(self) -> str | None:
        return self.inputs[0]["est"].get("path") if self.inputs else None

    @property
    def options(self) -> dict[str, Any]:
        """The evaluation options: those the file records (every field of the kind's options
        class, ``sync`` and ``read``), else, for a file written before they were recorded,
        those the result shows (relation, delta, segment lengths, the alignment's method,
        window and robust kernel, the plane, whether an offset was estimated, the interval's
        level) over the kind's defaults."""
        from slameval.metrics.registry import METRICS

        cls = METRICS[self.kind].options
        recorded = self.raw.get("options")
        if isinstance(recorded, dict):  # an earlier file's flat alignment and offset names nested
            defaults = options_dict(cls())
            return {**{k: defaults[k] for k in LATER_OPTIONS if k in defaults}, **nest_flat(cls, recorded)}

        res = self.result
        shown: dict[str, Any] = {k: res[k] for k in ("relation", "delta", "delta_unit", "all_pairs", "step")
                                 if k in res}
        if isinstance(res.get("segment_lengths"), list):
            shown["lengths"] = res["segment_lengths"]
        if self.kind == "rel" and isinstance(res.get("lengths"), list):
            shown["lengths"] = [x.get("length") for x in res["lengths"] if isinstance(x, dict)]
        alignment = res.get("alignment")
        if isinstance(alignment, dict):
            shown["align"] = alignment.get("method")
            window = alignment.get("window")
            if isinstance(window, dict):
                shown.update(align_first=window.get("first"), align_t_start=window.get("t_start"),
                             align_t_end=window.get("t_end"), align_skip=window.get("skip"))
            robust = alignment.get("robust")
            if isinstance(robust, dict):
                shown["robust"] = robust.get("kernel")
                if robust.get("scale_from") == "given":
                    shown["robust_scale"] = robust.get("scale_m")
        if self.kind == "ape":
            shown.update(project_to_plane=res.get("projected_to"), estimate_offset="time_offset" in res,
                         diagnosis="diagnosis" in res)
            stats = res.get("stats")
            shown["ci"] = stats.get("ci_level") if isinstance(stats, dict) else None
        options = options_dict(cls())
        shown = nest_flat(cls, shown)
        return {**options, **{k: {**options[k], **v} if isinstance(v, dict) else v
                              for k, v in shown.items() if k in options}}

    def input_sha256(self, role: str) -> str | None:
        """The sha256 of the ``role`` ("ref" or "est") inputs, joined when there are several."""
        shas = [p[role].get("sha256") for p in self.inputs]
        if not shas or any(s is None for s in shas):
            return None
        return "+".join(shas)


# --------------------------------------------------------------------------- writing


def is_finite_number(v: Any) -> bool:
    """Whether ``v`` (a value read from JSON or a database) is a finite int or float (not a bool)."""
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _finite(v: Any) -> Any:
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(v) else None
    if isinstance(v, np.integer):
        return int(v)
    return v


def _with_hash(info: dict[str, Any]) -> dict[str, Any]:
    from slameval.output.report_page import sha256_of

    path = info.get("path")
    return {**info, "sha256": sha256_of(path) if isinstance(path, str) else None}


def _per_error(result: Any) -> tuple[str, str, np.ndarray, np.ndarray | None, dict[str, np.ndarray]]:
    """(what, unit, errors, stamps_ns or None, further columns) of a metric result."""
    kind = result.metric
    if kind == "ape":
        return (f"ape {result.relation} error of each matched pose", result.unit, result.errors,
                result.stamps_ns, {})
    if kind == "rpe":
        pose_stamps = result.est_aligned.stamps_ns
        columns = {} if pose_stamps is None else {"end_stamps_ns": pose_stamps[result.second]}
        return (f"rpe {result.relation} error of each pose pair ({result.delta:g} {result.delta_unit})",
                result.unit, result.errors, None if pose_stamps is None else pose_stamps[result.first], columns)
    if kind == "kitti":
        seg = result.segments
        stamps: np.ndarray | None = None
        if all(e.stamps_ns is not None for e in result.ests):
            stamps = np.zeros(len(seg.first_frame), dtype=np.int64)
            for k, est in enumerate(result.ests):  # one step per sequence
                mine = seg.sequence == k
                stamps[mine] = est.stamps_ns[seg.first_frame[mine]]
        columns = {"sequence": seg.sequence, "first_frame": seg.first_frame,
                   "length_m": seg.length.astype(np.float64),
                   "r_err_deg_per_100m": np.degrees(seg.r_err.astype(np.float64)) * 100.0,
                   "speed_m_per_s": seg.speed.astype(np.float64)}
        return "kitti t_err of each segment", "%", result.pooled_errors(), stamps, columns
    if kind == "rel":
        from slameval.metrics.subtrajectory import ERROR_KINDS

        est_stamps = result.est_aligned.stamps_ns
        firsts = np.concatenate([x.first for x in result.lengths])
        columns = {"length_m": np.concatenate([np.full(x.n, x.length) for x in result.lengths])}
        columns.update({k: np.concatenate([x.errors[k] for x in result.lengths]) for k in ERROR_KINDS})
        return ("rel trans_pct of each sub-trajectory", "%", result.pooled_errors(),
                None if est_stamps is None else est_stamps[firsts], columns)
    raise SlamevalError(f"cannot save a result of kind {kind!r}; saved results are {', '.join(KINDS)}")


def result_document(result: Any, *, ref_info: dict | list[dict], est_info: dict | list[dict], argv: list[str],
                    label: str | None = None, options: dict[str, Any] | None = None) -> dict[str, Any]:
    """The JSON object of a result file (see the module) for ``result`` (ApeResult, RpeResult,
    KittiResult or RelResult) read from the inputs ``ref_info`` / ``est_info`` (the commands'
    ``{"path", "format", "n", ...}``; lists of them, in pair order, for pooled kitti
    sequences), evaluated with ``options`` (the module's ``options``; None: not recorded)."""
    refs = ref_info if isinstance(ref_info, list) else [ref_info]
    ests = est_info if isinstance(est_info, list) else [est_info]
    if len(refs) != len(ests) or not refs:
        raise ValueError("ref_info and est_info must pair up")
    kind = result.metric
    what, unit, errors, stamps, columns = _per_error(result)
    errors = np.asarray(errors, dtype=np.float64)
    body = result.to_dict()
    shown = dict(body, inputs=[{"ref": r, "est": e} for r, e in zip(refs, ests)]) if kind == "kitti" else \
        dict(body, ref=refs[0], est=ests[0])
    created = time.time()
    return {
        "format": FORMAT_TAG,
        "version": FORMAT_VERSION,
        "kind": kind,
        "slameval_version": __version__,
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(created)),
        "argv": [str(a) for a in argv],
        "label": label if label is not None else default_label(ests[0]),
        "inputs": [{"ref": _with_hash(r), "est": _with_hash(e)} for r, e in zip(refs, ests)],
        "result": shown,
        **({} if options is None else {"options": options}),
        "values": {k: _finite(v) for k, v in result.values().items()},
        "stats": error_stats(errors).to_dict() if len(errors) else None,
        "errors": {"what": what, "unit": unit, "values": errors,
                   "stamps_ns": None if stamps is None else np.asarray(stamps, dtype=np.int64),
                   "columns": columns},
    }


def save_result(path: str, result: Any, *, ref_info: dict | list[dict], est_info: dict | list[dict],
                argv: list[str], label: str | None = None, options: dict[str, Any] | None = None) -> None:
    """Write ``result`` to the result file ``path`` (atomically; see the module for the
    keys). ``ref_info`` / ``est_info``: the inputs as the commands describe them (lists, in pair
    order, for kitti's pooled sequences); ``argv``: the command line; ``label``: the name a
    table shows (default: the estimate's file name); ``options``: the evaluation options
    (:func:`evaluation_options`), recorded for ``compare`` and ``table``."""
    atomic_write(path, to_json_text(result_document(result, ref_info=ref_info, est_info=est_info, argv=argv,
                                                    label=label, options=options)))


def evaluation_options(options: Any, sync: Any = None, read: Any = None) -> dict[str, Any]:
    """The ``options`` a result file records: the metric's options (an ``ApeOptions``...)
    as JSON values, with ``sync`` (``SyncOptions``) and ``read`` (``ReadOptions``) when given."""
    out = options_dict(options)
    if sync is not None:
        out["sync"] = options_dict(sync)
    if read is not None:
        out["read"] = options_dict(read)
    return out


# --------------------------------------------------------------------------- reading


def _bounded_int(text: str) -> int:
    if len(text.lstrip("-")) > MAX_INT_DIGITS:
        raise ValueError(f"an integer of {len(text)} digits")
    return int(text)


MAX_ERROR = 1e12  # an error beyond this (m, deg, %) is no measurement: refused (its square would overflow too)


def _no_constant(name: str) -> float:
    raise ValueError(f"{name} is not a JSON number")  # Python's json reads NaN and Infinity; results hold none


def read_json(path: str, what: str) -> Any:
    """The JSON document in ``path``; a SlamevalError naming the file ("not a ``what``: ...")
    when it cannot be read or is not JSON (too deeply nested, an integer of more than
    :data:`MAX_INT_DIGITS` digits included)."""
    try:
        raw = read_document(path, f"a {what}")
    except OSError as e:
        raise SlamevalError(f"cannot read: {e}", path) from None
    try:
        return json.loads(raw.decode("utf-8"), parse_int=_bounded_int, parse_constant=_no_constant)
    except UnicodeDecodeError as e:
        raise SlamevalError(f"cannot read: {e}", path) from None
    except json.JSONDecodeError as e:
        raise SlamevalError(f"not a JSON results file: {e.msg}", path, e.lineno) from None
    except RecursionError:
        raise SlamevalError(f"not a {what}: nested too deeply", path) from None
    except ValueError as e:  # a number beyond _bounded_int's digits
        raise SlamevalError(f"not a {what}: {e}", path) from None


def is_saved_result(data: Any) -> bool:
    """Whether the JSON ``data`` claims to be a result file (of any version)."""
    return isinstance(data, dict) and data.get("format") == FORMAT_TAG


def _refuse(path: str, why: str) -> SlamevalError:
    return SlamevalError(f"not a slameval result file ({why})", path)


def _numbers(path: str, key: str, raw: Any, dtype: type) -> np.ndarray:
    """The JSON list ``raw`` as an array of ``dtype``: float64 takes any finite numbers, int64
    only integers (a stamp of 1.5 ns is not one)."""
    kinds = (int,) if dtype is np.int64 else (int, float)
    if not isinstance(raw, list) or not all(isinstance(v, kinds) and not isinstance(v, bool) for v in raw):
        raise _refuse(path, f"{key} must be a list of {'integers' if dtype is np.int64 else 'numbers'}")
    try:
        out: np.ndarray = np.asarray(raw, dtype=dtype)
    except OverflowError:
        raise _refuse(path, f"{key} holds a number out of range") from None
    if out.dtype == np.float64 and not np.all(np.isfinite(out)):
        raise _refuse(path, f"{key} holds a number that is not finite")
    return out


def parse_result(data: Any, path: str) -> SavedResult:
    """The :class:`SavedResult` of the JSON ``data`` read from ``path``; SlamevalError naming
    ``path`` for a file of another format, a newer version, an unknown kind or a broken body."""
    if not isinstance(data, dict):
        raise _refuse(path, "a JSON object with \"format\": \"slameval-result\" was expected")
    tag = data.get("format")
    if tag != FORMAT_TAG:
        if tag == "slameval-bench-results":
            raise _refuse(path, "it is a bench results file: slameval compare reads it")
        raise _refuse(path, "write one with slameval ape|rpe|kitti|rel --save-results FILE.json")
    version = data.get("version")
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise _refuse(path, f"version {version!r} is not a version number")
    if version > FORMAT_VERSION:
        raise SlamevalError(f"version {version} is newer than this slameval reads (version {FORMAT_VERSION}); "
                            "update slameval", path)
    kind = data.get("kind")
    if kind not in KINDS:
        raise _refuse(path, f"kind {kind!r} is not one of {', '.join(KINDS)}")
    for key, typ in (("result", dict), ("values", dict), ("errors", dict), ("inputs", list), ("argv", list)):
        if not isinstance(data.get(key), typ):
            raise _refuse(path, f"{key} must be a JSON {'object' if typ is dict else 'list'}")
    errs = data["errors"]
    errors = _numbers(path, "errors.values", errs.get("values"), np.float64)
    if len(errors) and float(np.abs(errors).max()) > MAX_ERROR:
        raise _refuse(path, f"errors.values holds {float(np.abs(errors).max()):g}, beyond {MAX_ERROR:g}: not an error "
                            "in m, deg or %")
    recorded = data.get("options")
    if recorded is not None:
        from slameval.metrics.registry import METRICS

        if not isinstance(recorded, dict):
            raise _refuse(path, "options must be a JSON object")
        nested = nest_flat(METRICS[kind].options, recorded)
        lacking = [k for k in options_dict(METRICS[kind].options()) if k not in nested and k not in LATER_OPTIONS]
        if lacking:
            raise _refuse(path, f"options lacks {', '.join(lacking[:4])}{' ...' if len(lacking) > 4 else ''}: "
                                f"every option of {kind} is recorded in a result file")
    stamps = None
    if errs.get("stamps_ns") is not None:
        stamps = _numbers(path, "errors.stamps_ns", errs["stamps_ns"], np.int64)
        if stamps.shape != errors.shape:
            raise _refuse(path, f"errors.stamps_ns has {len(stamps)} stamps for {len(errors)} errors")
    stats = data.get("stats")
    if stats is not None and not isinstance(stats, dict):
        raise _refuse(path, "stats must be a JSON object")
    if not isinstance(errs.get("columns", {}), dict):
        raise _refuse(path, f"errors.columns is a {type(errs['columns']).__name__}, not an object of columns")
    if stats is not None and (isinstance(stats.get("n"), bool) or stats.get("n") != len(errors)):
        raise _refuse(path, f"stats.n is {stats.get('n')!r} for {len(errors)} errors in errors.values")
    for where, numbers in (("stats", stats or {}), ("values", data["values"])):
        for key, v in numbers.items():
            if v is not None and not is_finite_number(v):
                raise _refuse(path, f"{where}.{key} is {v!r}, not a finite number")
    if stats is not None and len(errors) and is_finite_number(stats.get("rmse")):
        # the statistics are of the errors beside them: the rmse must be theirs
        rmse = float(np.sqrt(np.mean(errors * errors)))  # finite: |errors| <= MAX_ERROR
        if abs(stats["rmse"] - rmse) > 1e-9 * max(abs(rmse), 1e-300) + 1e-300:
            raise _refuse(path, f"stats.rmse is {stats['rmse']!r}, but the rmse of errors.values is {rmse!r}")
    inputs = data["inputs"]
    if not all(isinstance(p, dict) and isinstance(p.get("ref"), dict) and isinstance(p.get("est"), dict)
               for p in inputs):
        raise _refuse(path, "each of inputs must be {\"ref\": {...}, \"est\": {...}}")
    label = data.get("label")
    return SavedResult(path=path, kind=kind, label=str(label) if label is not None else default_label(
        inputs[0]["est"] if inputs else {"path": path}), stats=dict(stats or {}), values=dict(data["values"]),
        errors=errors, stamps_ns=stamps, unit=str(errs.get("unit", "")), what=str(errs.get("what", "")),
        inputs=inputs, argv=[str(a) for a in data["argv"]], raw=data)

