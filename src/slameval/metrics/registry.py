"""The metric kinds, each declared once: its options class, the function that computes it,
its result type, and the flat values its results give (what bench tables, gates and the
history read).

- ape: ``rmse mean median std min max sse n`` (in the relation's unit), ``rmse_pct`` (trans
  RMSE in % of the matched reference path), ``path_length`` (m), ``n_matched``;
- rpe: ``rmse mean median std min max sse n``, ``n_matched``;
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

from slameval.core.associate import SyncOptions
from slameval.core.trajectory import Trajectory
from slameval.metrics.absolute import ApeOptions, ApeResult, ape
from slameval.metrics.kitti import KittiOptions, KittiResult, kitti_odometry
from slameval.metrics.motion import UNITS
from slameval.metrics.relative import RpeOptions, RpeResult, rpe
from slameval.metrics.subtrajectory import ERROR_KINDS, ERROR_UNITS, RelOptions, RelResult, rel

STAT_KEYS = ("rmse", "mean", "median", "std", "min", "max", "sse", "n")
COUNT_KEYS = ("n", "n_matched", "n_segments", "n_lengths")


@dataclass(frozen=True)
class MetricKind:
    """One metric kind: ``options`` (its options class), ``compute(ref, est, options, sync)``,
    ``result`` (its result type), ``primary`` (the value a table shows by default, whose
    individual errors are pooled), ``value_names`` (for help and messages), ``value_pattern``
    (a regex every value name it gives matches) and ``unit_of(key, options)``."""

    name: str
    options: type
    compute: Callable[..., Any]
    result: type
    primary: str
    pooled_unit: Callable[[dict[str, Any]], str]
    value_names: tuple[str, ...]
    value_pattern: str
    unit_of: Callable[[str, dict[str, Any]], str]

    def knows(self, key: str) -> bool:
        """Whether ``key`` is a value this metric gives (per-length keys by their shape)."""
        return re.fullmatch(self.value_pattern, key) is not None

    def unit(self, key: str, options: dict[str, Any]) -> str:
        """The unit of value ``key`` under ``options`` (a dict of this kind's options)."""
        if key in COUNT_KEYS or key.endswith(".n"):
            return ""
        return self.unit_of(key, options)

    def evaluate(self, ref: Trajectory, est: Trajectory, options: dict[str, Any], sync: SyncOptions) -> Any:
        """The result of this metric on one pair, ``options`` given as a dict."""
        return self.compute(ref, est, self.options(**options), sync=sync)


def _relation_unit(key: str, options: dict[str, Any]) -> str:
    if key == "rmse_pct":
        return "%"
    if key == "path_length":
        return "m"
    return {**UNITS, "full": ""}[options["relation"]]


def _kitti_unit(key: str, options: dict[str, Any]) -> str:
    return "%" if key.endswith("t_err_pct") else "deg/100m" if "r_err" in key else ""


def _rel_unit(key: str, options: dict[str, Any]) -> str:
    return next((ERROR_UNITS[p] for p in key.split(".") if p in ERROR_UNITS), "")


_STATS = "|".join(STAT_KEYS)
_REL = "|".join(ERROR_KINDS)

METRICS: dict[str, MetricKind] = {
    "ape": MetricKind(
        "ape", ApeOptions, ape, ApeResult, "rmse", lambda o: _relation_unit("rmse", o),
        (*STAT_KEYS, "rmse_pct", "path_length", "n_matched"), rf"{_STATS}|rmse_pct|path_length|n_matched",
        _relation_unit),
    "rpe": MetricKind(
        "rpe", RpeOptions, rpe, RpeResult, "rmse", lambda o: _relation_unit("rmse", o),
        (*STAT_KEYS, "n_matched"), rf"{_STATS}|n_matched", _relation_unit),
    "kitti": MetricKind(
        "kitti", KittiOptions, kitti_odometry, KittiResult, "t_err_pct", lambda o: "%",
        ("t_err_pct", "r_err_deg_per_100m", "n_segments", "<L>m.t_err_pct", "<L>m.r_err_deg_per_100m"),
        r"t_err_pct|r_err_deg_per_100m|n_segments|[0-9.]+m\.(t_err_pct|r_err_deg_per_100m)", _kitti_unit),
    "rel": MetricKind(
        "rel", RelOptions, rel, RelResult, "trans_pct.mean", lambda o: "%",
        ("<kind>.<stat>", "<L>m.<kind>.<stat>", "n_lengths"), rf"n_lengths|([0-9.]+m\.)?({_REL})\.({_STATS})",
        _rel_unit),
}
KINDS = tuple(METRICS)
