"""evo's result files: the zip that ``evo_ape`` and ``evo_rpe --save_results FILE.zip`` write,
read as a :class:`~slameval.runs.saved_results.SavedResult` beside slameval's own result files (by
``slameval table``, ``slameval compare`` and :func:`slameval.load_result`).

The zip, as evo 1.38 writes it (older evo named the ``.npy`` members ``.npz``):

- ``info.json``: ``title`` (metric, relation and unit, rpe's delta and pairs, the alignment:
  ``"APE w.r.t. translation part (m)\\n(with SE(3) Umeyama alignment)"``), ``ref_name`` and
  ``est_name`` (the files as given, or a bag's topics) and ``label`` (``"APE (m)"``);
- ``stats.json``: ``rmse mean median std min max sse`` of the errors;
- one numpy ``.npy`` per array: ``error_array`` (per matched pose for ape, per pose pair for
  rpe); with timestamps also ``timestamps`` (float64 s of the estimate at each error: ape's
  matched pose, rpe's pair *end*), ``seconds_from_start``, ``distances`` and
  ``distances_from_start``; with an alignment ``alignment_transformation_sim3`` (4x4);
- with evo's ``save_traj_in_zip`` setting, the trajectories as ``NAME.tum`` / ``NAME.kitti``
  (not read).

Read: the statistics exactly as evo wrote them, with ``n`` (the number of errors) added; the
errors; the stamps as the int64 ns nearest to evo's float seconds; from the title the kind,
the relation (``trans``, ``rot``, ``full``, ape's ``point distance`` as ``trans``, which it
equals; evo's own words for the others), the unit, rpe's delta, delta unit and pairs, the
alignment (method, ``align.first``) and the plane; the label is the estimate's file name (or
topic). ``raw`` holds ``info`` and ``stats`` as evo wrote them, ``result`` (those fields, the
statistics with ``n``, the alignment's ``sim3`` matrix) and ``errors`` (``what``, ``unit``,
``columns``: ``seconds_from_start``, ``distances``, ``distances_from_start`` as numpy arrays).
Other members are not read. Arrays are read with ``allow_pickle=False``: an array of pickled
objects is refused, never unpickled (unpickling runs code); so is a zip that is broken, lacks
these members, or holds arrays of other shapes. The unit of a full error, evo's "unit-less",
is "" as slameval's.
"""

from __future__ import annotations

import io
import json
import os
import re
import zipfile
import zlib
from typing import Any

import numpy as np

from slameval.core.errors import SlamevalError
from slameval.core.timestamps import INT64_MAX, float_seconds_to_ns
from slameval.formats import default_label
from slameval.runs.saved_results import SavedResult

ZIP_MAGIC = (b"PK\x03\x04", b"PK\x05\x06")  # a zip's first bytes (an empty one's: its end record)
NPY_MAGIC = b"\x93NUMPY"  # a .npy file's first bytes
PICKLE_PROTOCOL_2_UP = b"\x80"  # a pickle's first byte (protocol 2 and later)
MAX_MEMBER_BYTES = 1 << 31  # a member larger than this (uncompressed) is no result's
FORMAT_TAG = "evo-result-zip"  # raw["format"] of a SavedResult read from such a zip
# evo's arrays of one value per error besides error_array (timestamps: float64 s)
PER_ERROR_ARRAYS = ("timestamps", "seconds_from_start", "distances", "distances_from_start")

_REWRITE = "save the result again with evo_ape or evo_rpe --save_results FILE.zip"
_METRIC_RE = re.compile(r"^(?P<kind>APE|RPE) w\.r\.t\. (?P<relation>.+?)(?: \((?P<unit>[^()]*)\))?$")
_DELTA_RE = re.compile(r"^for delta = (?P<delta>\S+) \((?P<unit>[^()]+)\) using (?P<pairs>all|consecutive) pairs$")
_ALIGNMENTS = {"(with SE(3) Umeyama alignment)": "se3", "(with Sim(3) Umeyama alignment)": "sim3",
               "(scale corrected)": "scale", "(with origin alignment)": "origin", "(not aligned)": "none"}
_ALIGNED_POSES_RE = re.compile(r"\(aligned poses: (\d+)\)")
_PLANE_RE = re.compile(r"\(projected to (xy|xz|yz) plane\)")
# evo's pose relations -> slameval's names (the others keep evo's words)
_RELATIONS = {"translation part": "trans", "rotation angle in degrees": "rot", "full transformation": "full"}
_APE_RELATIONS = {**_RELATIONS, "point distance": "trans"}  # evo's ape: |p_est - p_ref|, the trans norm


def is_zip(path: str) -> bool:
    """Whether ``path`` is a regular file that begins as a zip archive does (streams and
    folders are not looked into)."""
    try:
        if not os.path.isfile(path):
            return False
        with open(path, "rb") as f:
            return f.read(4) in ZIP_MAGIC
    except OSError:
        return False


def _refuse(path: str, why: str, what_to_do: str = _REWRITE) -> SlamevalError:
    return SlamevalError(f"{why}: {what_to_do}", path)


def _member(archive: zipfile.ZipFile, info: zipfile.ZipInfo, path: str) -> bytes:
    if info.file_size > MAX_MEMBER_BYTES:
        raise _refuse(path, f"{info.filename} holds {info.file_size} bytes, more than a result's "
                            f"{MAX_MEMBER_BYTES}")
    try:
        return archive.read(info)
    except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError, RuntimeError) as e:
        raise _refuse(path, f"{info.filename} cannot be read from the zip ({e})") from None


def _json_object(archive: zipfile.ZipFile, members: dict[str, zipfile.ZipInfo], name: str,
                 path: str) -> dict[str, Any]:
    try:
        data = json.loads(_member(archive, members[name], path).decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError) as e:
        raise _refuse(path, f"{name} is not JSON ({e})") from None
    if not isinstance(data, dict):
        raise _refuse(path, f"{name} is not a JSON object")
    return data


def _array(data: bytes, name: str, path: str) -> np.ndarray:
    """The numpy array of the member ``name`` (``.npy`` bytes), numbers only."""
    pickled = _refuse(path, f"{name} holds pickled Python objects, which slameval does not load (unpickling can "
                            "run any code)")
    if not data.startswith(NPY_MAGIC):
        if data[:1] == PICKLE_PROTOCOL_2_UP:
            raise pickled
        raise _refuse(path, f"{name} is not a numpy array file (it does not start as one)")
    try:
        array = np.load(io.BytesIO(data), allow_pickle=False)
    except ValueError as e:
        if "pickle" in str(e):  # an array of Python objects
            raise pickled from None
        raise _refuse(path, f"{name} is not a numpy array file ({e})") from None
    except (OSError, EOFError) as e:
        raise _refuse(path, f"{name} is not a numpy array file ({e})") from None
    if array.dtype.kind not in "iuf":
        raise _refuse(path, f"{name} holds {array.dtype} values, not numbers")
    out: np.ndarray = array.astype(np.float64)
    if not np.all(np.isfinite(out)):
        raise _refuse(path, f"{name} holds a value that is not finite")
    return out


def _parse_title(title: str, path: str) -> dict[str, Any]:
    """What evo's ``title`` says: ``metric`` (ape, rpe), ``relation``, ``unit``, rpe's
    ``delta`` / ``delta_unit`` / ``all_pairs``, ``alignment`` and ``projected_to``."""
    lines = title.split("\n")
    m = _METRIC_RE.match(lines[0])
    if m is None:
        raise _refuse(path, f"info.json's title {lines[0]!r} is not that of an APE or RPE result",
                      "slameval reads the zips of evo_ape and evo_rpe --save_results")
    kind = m["kind"].lower()
    relation = (_APE_RELATIONS if kind == "ape" else _RELATIONS).get(m["relation"], m["relation"])
    unit = "" if m["unit"] in (None, "unit-less") else m["unit"]  # slameval's unit of a full error: none
    out: dict[str, Any] = {"metric": kind, "relation": relation, "unit": unit, "title": title}
    rest = lines[1:]
    if kind == "rpe":
        d = _DELTA_RE.match(rest[0]) if rest else None
        if d is None:
            raise _refuse(path, f"info.json's RPE title has no delta line ({title!r})")
        try:
            delta = float(d["delta"])
        except ValueError:
            raise _refuse(path, f"info.json's RPE title has delta {d['delta']!r}, not a number") from None
        out.update(delta=delta, delta_unit=d["unit"], all_pairs=d["pairs"] == "all")
        rest = rest[1:]
    text = " ".join(rest)
    method = next((name for phrase, name in _ALIGNMENTS.items() if phrase in text), "unknown")
    alignment: dict[str, Any] = {"method": method}
    first = _ALIGNED_POSES_RE.search(text)
    if first is not None:
        alignment["window"] = {"first": int(first[1])}
    out["alignment"] = alignment
    plane = _PLANE_RE.search(text)
    out["projected_to"] = plane[1] if plane is not None else None
    return out


def _stats(stats: dict[str, Any], n: int, path: str) -> dict[str, Any]:
    for key, value in stats.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
            raise _refuse(path, f"stats.json's {key} is {value!r}, not a finite number")
    if "rmse" not in stats:
        raise _refuse(path, "stats.json has no rmse")
    return {**stats, "n": n}


def _member_named(members: dict[str, zipfile.ZipInfo], stem: str) -> zipfile.ZipInfo | None:
    """The array ``stem`` of the zip: ``stem.npy``, or ``stem.npz`` as older evo named it."""
    return members.get(f"{stem}.npy") or members.get(f"{stem}.npz")


def load_evo_result(path: str) -> SavedResult:
    """The evo result zip ``path`` (see the module) as a :class:`SavedResult`, evo's numbers
    unchanged; SlamevalError naming ``path`` (what is wrong and what to do) when it is not
    one this reads."""
    try:
        with zipfile.ZipFile(path) as archive:
            members = {m.filename: m for m in archive.infolist()}
            missing = [name for name, found in (("info.json", members.get("info.json")),
                                                ("stats.json", members.get("stats.json")),
                                                ("error_array.npy", _member_named(members, "error_array")))
                       if found is None]
            if missing:
                raise _refuse(path, f"not an evo result zip: it has no {' and no '.join(missing)}",
                              "give a zip written by evo_ape or evo_rpe --save_results")
            info = _json_object(archive, members, "info.json", path)
            evo_stats = _json_object(archive, members, "stats.json", path)
            arrays = {stem: _array(_member(archive, m, path), m.filename, path)
                      for stem in ("error_array", *PER_ERROR_ARRAYS, "alignment_transformation_sim3")
                      if (m := _member_named(members, stem)) is not None}
    except zipfile.BadZipFile as e:
        raise _refuse(path, f"a broken zip archive ({e})") from None
    except OSError as e:
        raise SlamevalError(f"cannot read: {e.strerror or e}", path) from None
    title = info.get("title")
    if not isinstance(title, str):
        raise _refuse(path, "info.json has no title (evo's name of the metric)")
    result = _parse_title(title, path)
    errors = arrays["error_array"]
    if errors.ndim != 1:
        raise _refuse(path, f"error_array holds an array of shape {errors.shape}, not one error per pose or pair")
    columns = {}
    for name in PER_ERROR_ARRAYS:
        array = arrays.get(name)
        if array is not None and array.shape != errors.shape:
            count = len(array) if array.ndim == 1 else f"an array of shape {array.shape} of"
            raise _refuse(path, f"{name} holds {count} values for {len(errors)} errors")
        if array is not None and name != "timestamps":
            columns[name] = array
    stamps_ns = None
    if "timestamps" in arrays:
        if np.any(np.abs(arrays["timestamps"]) >= INT64_MAX // 1_000_000_000):
            raise _refuse(path, "timestamps holds a stamp beyond int64 nanoseconds (+-9.2e9 s)")
        stamps_ns = float_seconds_to_ns(arrays["timestamps"])
    sim3 = arrays.get("alignment_transformation_sim3")
    if sim3 is not None:
        if sim3.shape != (4, 4):
            raise _refuse(path, f"alignment_transformation_sim3 has shape {sim3.shape}, not 4x4")
        result["alignment"]["sim3"] = sim3.tolist()
    stats = _stats(evo_stats, len(errors), path)
    result["stats"] = stats
    names = {role: info.get(f"{role}_name") for role in ("ref", "est")}
    inputs = [{role: {"path": name} if isinstance(name, str) else {} for role, name in names.items()}]
    what = (f"evo ape {result['relation']} error of each matched pose" if result["metric"] == "ape" else
            f"evo rpe {result['relation']} error of each pose pair ({result['delta']:g} {result['delta_unit']}), "
            "stamped at the pair's end")
    label = default_label(inputs[0]["est"]) if inputs[0]["est"] else os.path.basename(path)
    return SavedResult(path=path, kind=result["metric"], label=label, stats=stats, values=dict(stats), errors=errors,
                       stamps_ns=stamps_ns, unit=result["unit"], what=what, inputs=inputs, argv=[],
                       raw={"format": FORMAT_TAG, "info": info, "stats": evo_stats, "result": result,
                            "errors": {"what": what, "unit": result["unit"], "columns": columns}})
