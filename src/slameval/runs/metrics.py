"""The metrics a benchmark runs: their options, how each is evaluated, and the flat values
that tables, gates, comparisons and the history read.

A metric of a benchmark is a :class:`MetricSpec`: a ``name`` (what gates and tables call it;
by default its kind), a ``kind`` (ape, rpe, kitti, rel) and validated ``options``. Evaluating
it on one (reference, estimate) pair gives a flat dict of numbers, its *values*:

- ape: ``rmse mean median std min max sse n`` (in the relation's unit), ``rmse_pct`` (trans
  RMSE in % of the matched reference path), ``path_length`` (m), ``n_matched``;
- rpe: ``rmse mean median std min max sse n``, ``n_matched``;
- kitti: ``t_err_pct`` (%), ``r_err_deg_per_100m``, ``n_segments``, and per segment length
  ``<L>m.t_err_pct`` / ``<L>m.r_err_deg_per_100m`` (lengths with at least 3 segments);
- rel: pooled over all sub-trajectory lengths ``<kind>.<stat>`` for kind in trans (m),
  trans_pct (%), rot (deg), rot_per_m (deg/m), yaw (deg), gravity (deg) and the statistics
  above, e.g. ``trans_pct.mean``; per length ``<L>m.<kind>.<stat>``; ``n_lengths``.

Each kind also gives the array of its individual errors (per pose, pair, segment or
sub-trajectory) for the statistics pooled over trials and the box plots.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from slameval.metrics.subtrajectory import ERROR_KINDS as REL_KINDS
from slameval.metrics.subtrajectory import ERROR_UNITS as REL_UNITS

STAT_KEYS = ("rmse", "mean", "median", "std", "min", "max", "sse", "n")
KINDS = ("ape", "rpe", "kitti", "rel")
NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_\-]*$")

# the value a table shows by default, and what the pooled errors are
PRIMARY = {"ape": "rmse", "rpe": "rmse", "kitti": "t_err_pct", "rel": "trans_pct.mean"}


@dataclass(frozen=True)
class MetricSpec:
    """One metric of a benchmark: ``name`` (unique), ``kind`` and its ``options`` (all keys
    present, defaults filled in, JSON values only)."""

    name: str
    kind: str
    options: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"name": self.name, "kind": self.kind, "options": dict(self.options)}

    @property
    def primary(self) -> str:
        return PRIMARY[self.kind]

    def unit(self, key: str | None = None) -> str:
        """The unit of value ``key`` (the primary value when None)."""
        key = key or self.primary
        if key in ("n", "n_matched", "n_segments", "n_lengths") or key.endswith(".n"):
            return ""
        if key == "rmse_pct":
            return "%"
        if key == "path_length":
            return "m"
        if self.kind in ("ape", "rpe"):
            return {"trans": "m", "rot": "deg", "full": ""}[self.options["relation"]]
        if self.kind == "kitti":
            return "%" if key.endswith("t_err_pct") else "deg/100m" if "r_err" in key else ""
        parts = key.split(".")
        for p in parts:
            if p in REL_UNITS:
                return REL_UNITS[p]
        return ""

    def pooled_unit(self) -> str:
        if self.kind == "kitti":
            return "%"
        if self.kind == "rel":
            return "%"
        return self.unit("rmse")


def _relations():
    from slameval.metrics.motion import RELATIONS

    return RELATIONS


def _align_methods():
    from slameval.core.alignment import ALIGN_METHODS

    return ALIGN_METHODS


def _delta_units():
    from slameval.core.pairs import DELTA_UNITS

    return DELTA_UNITS


# option name -> (accepted types, default, choices() or None); bool is checked apart from int
def option_schema(kind: str) -> dict:
    num = (int, float)
    if kind == "ape":
        return {"relation": ((str,), "trans", _relations), "align": ((str,), "none", _align_methods),
                "align_first": ((int, type(None)), None, None)}
    if kind == "rpe":
        return {"delta": (num + (list,), 1.0, None), "delta_unit": ((str,), "frames", _delta_units),
                "relation": ((str,), "trans", _relations), "all_pairs": ((bool,), False, None),
                "delta_tol": (num, 0.1, None), "pairs_from_ref": ((bool,), False, None),
                "align": ((str,), "none", _align_methods), "align_first": ((int, type(None)), None, None)}
    if kind == "kitti":
        return {"lengths": ((list, type(None)), None, None), "step": ((int,), 10, None)}
    if kind == "rel":
        return {"lengths": ((list, type(None)), None, None), "align": ((str,), "posyaw", _align_methods),
                "align_first": ((int, type(None)), None, None)}
    raise KeyError(kind)


def check_option(kind: str, key: str, value) -> tuple[object, str | None]:
    """(normalised value, None) or (None, why it is wrong) for option ``key`` of ``kind``."""
    schema = option_schema(kind)
    types, _, choices = schema[key]
    if isinstance(value, bool) and bool not in types:
        return None, f"must be {_type_names(types)}, not a boolean"
    if not isinstance(value, types):
        return None, f"must be {_type_names(types)}, got {value!r}"
    if choices is not None and value not in choices():
        return None, f"must be one of {', '.join(choices())}, got {value!r}"
    if key in ("lengths", "delta") and isinstance(value, list):
        if not value or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and x > 0 for x in value):
            return None, f"must be a list of positive numbers, got {value!r}"
        return [float(x) for x in value], None
    if key in ("delta", "delta_tol") and not value > 0:
        return None, f"must be positive, got {value!r}"
    if key == "step" and value < 1:
        return None, f"must be at least 1, got {value!r}"
    if key == "align_first" and value is not None and value < 1:
        return None, f"must be at least 1, got {value!r}"
    if isinstance(value, int) and not isinstance(value, bool) and float in types and key != "align_first":
        return float(value), None
    return value, None


def _type_names(types) -> str:
    names = {int: "an integer", float: "a number", str: "a string", bool: "true or false", list: "a list",
             type(None): "null"}
    out = []
    for t in types:
        if t is float and int in types:
            continue
        out.append(names[t])
    return " or ".join(dict.fromkeys(out))


def available(kind: str) -> bool:
    """Whether this slameval has the module that computes ``kind``."""
    import importlib.util

    module = {"ape": "absolute", "rpe": "relative", "kitti": "kitti", "rel": "subtrajectory"}[kind]
    return importlib.util.find_spec(f"slameval.metrics.{module}") is not None


def known_value(spec: MetricSpec, key: str) -> bool:
    """Whether ``key`` is a value this metric produces (per-length keys by their shape)."""
    if spec.kind in ("ape", "rpe"):
        extra = ("rmse_pct", "path_length", "n_matched") if spec.kind == "ape" else ("n_matched",)
        return key in STAT_KEYS or key in extra
    if spec.kind == "kitti":
        return key in ("t_err_pct", "r_err_deg_per_100m", "n_segments") or bool(
            re.fullmatch(r"[0-9.]+m\.(t_err_pct|r_err_deg_per_100m)", key))
    kinds = "|".join(REL_KINDS)
    stats = "|".join(STAT_KEYS)
    return key == "n_lengths" or bool(re.fullmatch(rf"([0-9.]+m\.)?({kinds})\.({stats})", key))


def value_names(spec: MetricSpec) -> list[str]:
    """The values every run of this metric has (for help and error messages)."""
    if spec.kind == "ape":
        return list(STAT_KEYS) + ["rmse_pct", "path_length", "n_matched"]
    if spec.kind == "rpe":
        return list(STAT_KEYS) + ["n_matched"]
    if spec.kind == "kitti":
        return ["t_err_pct", "r_err_deg_per_100m", "n_segments", "<L>m.t_err_pct", "<L>m.r_err_deg_per_100m"]
    return ["<kind>.<stat>", "<L>m.<kind>.<stat>", "n_lengths"]


def _sync(options: dict):
    from slameval.core.associate import SyncOptions

    return SyncOptions(**options)


def evaluate(spec: MetricSpec, ref, est, sync: dict) -> tuple[dict, np.ndarray]:
    """(values, individual errors) of ``spec`` on one pair; raises SlamevalError on bad input."""
    o = spec.options
    s = _sync(sync)
    if spec.kind == "ape":
        from slameval.metrics.absolute import ape

        r = ape(ref, est, relation=o["relation"], align_method=o["align"], align_first=o["align_first"], sync=s)
        values = r.stats.to_dict()
        values.update(rmse_pct=r.rmse_pct, path_length=r.path_length, n_matched=r.sync.n_matched)
        return values, r.errors
    if spec.kind == "rpe":
        from slameval.metrics.relative import rpe

        r = rpe(ref, est, delta=o["delta"], delta_unit=o["delta_unit"], relation=o["relation"],
                all_pairs=o["all_pairs"], rel_tol=o["delta_tol"], pairs_from_ref=o["pairs_from_ref"],
                align_method=o["align"], align_first=o["align_first"], sync=s)
        values = r.stats.to_dict()
        values.update(n_matched=r.sync.n_matched)
        return values, r.errors
    if spec.kind == "kitti":
        from slameval.metrics.kitti import kitti_odometry

        kw = {} if o["lengths"] is None else {"lengths": tuple(o["lengths"])}
        r = kitti_odometry(ref, est, step=o["step"], sync=s, **kw)
        values = {"t_err_pct": r.t_err_pct, "r_err_deg_per_100m": r.r_err_deg_per_100m, "n_segments": r.n_segments}
        for g in r.lengths:
            if g.t_err_pct is not None:
                values[f"{g.key:g}m.t_err_pct"] = g.t_err_pct
                values[f"{g.key:g}m.r_err_deg_per_100m"] = g.r_err_deg_per_100m
        return values, 100.0 * np.asarray(r.segments.t_err, dtype=np.float64)
    if spec.kind == "rel":
        from slameval.core.stats import error_stats
        from slameval.metrics.subtrajectory import rel

        r = rel(ref, est, lengths=o["lengths"], align_method=o["align"], align_first=o["align_first"], sync=s)
        values: dict = {"n_lengths": len(r.lengths)}
        for k in REL_KINDS:
            pooled = error_stats(np.concatenate([x.errors[k] for x in r.lengths]))
            values.update({f"{k}.{st}": v for st, v in pooled.to_dict().items()})
        for x in r.lengths:
            for k in REL_KINDS:
                values.update({f"{x.length:g}m.{k}.{st}": v for st, v in x.stats[k].to_dict().items()})
        return values, np.concatenate([x.errors["trans_pct"] for x in r.lengths])
    raise KeyError(spec.kind)
