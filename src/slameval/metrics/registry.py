"""The metric kinds, each declared once: its options class, the function that computes it,
its result type, and the flat values its results give (what bench tables, gates and the
history read).

- ape: ``rmse mean median std min max sse n`` (in the relation's unit), ``rmse_pct`` (trans
  RMSE in % of the matched reference path), ``path_length`` (m), ``n_matched``,
  ``coverage_pct`` (% of the reference's time), ``n_warnings``, ``rmse_ci_lo`` /
  ``rmse_ci_hi`` (the RMSE's confidence interval, in the RMSE's unit), ``time_offset_s`` (s),
  ``nees_position_mean`` / ``nees_orientation_mean`` / ``nees_planar_mean`` (unitless);
- rpe: ``rmse mean median std min max sse n``, ``n_matched``, ``coverage_pct``, ``n_warnings``;
- kitti: ``t_err_pct`` (%), ``r_err_deg_per_100m``, ``n_segments``, and per segment length
  ``<L>m.t_err_pct`` / ``<L>m.r_err_deg_per_100m`` (lengths with at least 3 segments);
- rel: pooled over all sub-trajectory lengths ``<kind>.<stat>`` for kind in trans (m),
  trans_pct (%), rot (deg), rot_per_m (deg/m), yaw (deg), gravity (deg) and the statistics
  above, e.g. ``trans_pct.mean``; per length ``<L>m.<kind>.<stat>``; ``n_lengths``.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from slameval.core.alignment import fit_choices
from slameval.metrics.absolute import ApeOptions, ApeResult, ape
from slameval.metrics.kitti import KITTI_LENGTHS, KittiOptions, KittiResult, kitti_odometry
from slameval.metrics.motion import UNITS
from slameval.metrics.relative import RpeOptions, RpeResult, rpe
from slameval.metrics.subtrajectory import ERROR_KINDS, ERROR_UNITS, RelOptions, RelResult, rel

STAT_KEYS = ("rmse", "mean", "median", "std", "min", "max", "sse", "n")
COUNT_KEYS = ("n", "n_matched", "n_segments", "n_lengths", "n_warnings")
# values without a unit that are not counts
UNITLESS_KEYS = ("nees_position_mean", "nees_orientation_mean", "nees_planar_mean")
# an applied extrinsic's values (core.extrinsic.Extrinsic.values), in their own units
EXTRINSIC_UNITS = {"extrinsic_rotation_deg": "deg", "extrinsic_translation_m": "m", "extrinsic_offset_s": "s"}
APE_EXTRA = ("rmse_pct", "path_length", "n_matched", "coverage_pct", "n_warnings", "rmse_ci_lo", "rmse_ci_hi",
             "time_offset_s", *UNITLESS_KEYS, *EXTRINSIC_UNITS)
RPE_EXTRA = ("n_matched", "coverage_pct", "n_warnings", "time_offset_s", *EXTRINSIC_UNITS)


@dataclass(frozen=True)
class MetricKind:
    """One metric kind: ``options`` (its options class), ``compute(ref, est, options, sync)``,
    ``result`` (its result type), ``primary`` (the value a table shows by default),
    ``value_names`` (for help and messages), ``value_pattern`` (a regex every value name it
    gives matches), ``unit_of(key, options)``; its individual errors (``pooled``: what they
    are, ``pooled_stat`` the statistic a table shows of them, ``pooled_unit(options)``);
    ``compared`` (the values ``compare`` checks by default, lower is better), ``title`` and
    ``describe(options)`` (a short text of the metric and its options)."""

    name: str
    options: type
    compute: Callable[..., Any]
    result: type
    primary: str
    value_names: tuple[str, ...]
    value_pattern: str
    unit_of: Callable[[str, dict[str, Any]], str]
    pooled: str
    pooled_stat: str
    pooled_unit: Callable[[dict[str, Any]], str]
    compared: tuple[str, ...]
    title: str
    describe: Callable[[dict[str, Any]], str]

    def knows(self, key: str) -> bool:
        """Whether ``key`` is a value this metric gives (per-length keys by their shape)."""
        return re.fullmatch(self.value_pattern, key) is not None

    def unit(self, key: str, options: dict[str, Any]) -> str:
        """The unit of value ``key`` under ``options`` (a dict of this kind's options)."""
        if key in COUNT_KEYS or key.endswith(".n"):
            return ""
        return self.unit_of(key, options)


def _relation_unit(key: str, options: dict[str, Any]) -> str:
    if key in ("rmse_pct", "coverage_pct"):
        return "%"
    if key == "path_length":
        return "m"
    if key == "time_offset_s":
        return "s"
    if key in EXTRINSIC_UNITS:
        return EXTRINSIC_UNITS[key]
    if key in UNITLESS_KEYS:
        return ""
    return {**UNITS, "full": ""}[options["relation"]]


def _kitti_unit(key: str, options: dict[str, Any]) -> str:
    return "%" if key.endswith("t_err_pct") else "deg/100m" if "r_err" in key else ""


def _rel_unit(key: str, options: dict[str, Any]) -> str:
    return next((ERROR_UNITS[p] for p in key.split(".") if p in ERROR_UNITS), "")


def _lengths(lengths: list[float] | None, default: str) -> str:
    return default if lengths is None else ", ".join(f"{x:g}" for x in lengths) + " m"


def _describe_ape(o: dict[str, Any]) -> str:
    """``APE trans, align se3, window 2 s .. end, robust huber, planar xy, offset estimated``:
    the relation, the alignment and what shapes its fit (:func:`fit_choices`), the projection,
    the estimated time offset and the extrinsic, those set."""
    a = o["align"]
    parts = fit_choices(a["t_start"], a["t_end"], a["skip"], a["first"], a["robust"], a["robust_scale"])
    if o.get("project_to_plane") is not None:
        parts.append(f"planar {o['project_to_plane']}")
    if o["offset"]["estimate"]:
        parts.append("offset estimated")
    parts += _extrinsic_words(o)
    return f"APE {o['relation']}, align {a['method']}" + "".join(f", {p}" for p in parts)


def _extrinsic_words(o: dict[str, Any]) -> list[str]:
    """``extrinsic estimated`` or ``extrinsic given``, when one is applied."""
    if o.get("estimate_extrinsic"):
        return ["extrinsic estimated"]
    return ["extrinsic given"] if o.get("extrinsic") is not None else []


def _describe_rpe(o: dict[str, Any]) -> str:
    method = o["align"]["method"]
    return (f"RPE {o['relation']}, delta {o['delta']:g} {o['delta_unit']}"
            + (", all pairs" if o["all_pairs"] else "") + (f", align {method}" if method != "none" else "")
            + "".join(f", {p}" for p in _extrinsic_words(o)))


def _describe_kitti(o: dict[str, Any]) -> str:
    lengths = None if tuple(o["lengths"]) == KITTI_LENGTHS else o["lengths"]
    return f"KITTI odometry, segments {_lengths(lengths, '100..800 m')}, step {o['step']}"


def _describe_rel(o: dict[str, Any]) -> str:
    lengths = _lengths(o["lengths"], "10..50 % of the path")
    return f"relative error (rpg), sub-trajectories {lengths}, align {o['align']['method']}"


_STATS = "|".join(STAT_KEYS)
_REL = "|".join(ERROR_KINDS)

METRICS: dict[str, MetricKind] = {
    "ape": MetricKind(
        name="ape", options=ApeOptions, compute=ape, result=ApeResult, primary="rmse",
        value_names=(*STAT_KEYS, *APE_EXTRA), value_pattern="|".join((*STAT_KEYS, *APE_EXTRA)),
        unit_of=_relation_unit,
        pooled="all trials' errors pooled", pooled_stat="rmse", pooled_unit=lambda o: _relation_unit("rmse", o),
        compared=("rmse", "rmse_pct"), title="APE", describe=_describe_ape),
    "rpe": MetricKind(
        name="rpe", options=RpeOptions, compute=rpe, result=RpeResult, primary="rmse",
        value_names=(*STAT_KEYS, *RPE_EXTRA), value_pattern="|".join((*STAT_KEYS, *RPE_EXTRA)),
        unit_of=_relation_unit,
        pooled="all trials' errors pooled", pooled_stat="rmse", pooled_unit=lambda o: _relation_unit("rmse", o),
        compared=("rmse",), title="RPE", describe=_describe_rpe),
    "kitti": MetricKind(
        name="kitti", options=KittiOptions, compute=kitti_odometry, result=KittiResult, primary="t_err_pct",
        value_names=("t_err_pct", "r_err_deg_per_100m", "n_segments", "<L>m.t_err_pct", "<L>m.r_err_deg_per_100m"),
        value_pattern=r"t_err_pct|r_err_deg_per_100m|n_segments|[0-9.]+m\.(t_err_pct|r_err_deg_per_100m)",
        unit_of=_kitti_unit, pooled="all trials' segment t_err pooled", pooled_stat="mean",
        pooled_unit=lambda o: "%", compared=("t_err_pct", "r_err_deg_per_100m"), title="KITTI t_err",
        describe=_describe_kitti),
    "rel": MetricKind(
        name="rel", options=RelOptions, compute=rel, result=RelResult, primary="trans_pct.mean",
        value_names=("<kind>.<stat>", "<L>m.<kind>.<stat>", "n_lengths"),
        value_pattern=rf"n_lengths|([0-9.]+m\.)?({_REL})\.({_STATS})", unit_of=_rel_unit,
        pooled="all trials' sub-trajectory trans_pct pooled", pooled_stat="mean", pooled_unit=lambda o: "%",
        compared=("trans_pct.mean", "rot_per_m.mean"), title="relative trans error", describe=_describe_rel),
}
KINDS = tuple(METRICS)
