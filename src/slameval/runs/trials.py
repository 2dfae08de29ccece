"""Statistics over the trials of each (algorithm, sequence, metric) of a benchmark."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slameval.core.stats import error_stats
from slameval.runs.consistency import trial_consistency
from slameval.runs.outcome import Outcome


@dataclass
class Summary:
    """The trials of one (algorithm, sequence, metric): how many there were and succeeded,
    statistics over the trials' values (mean, median, min, max, std with ddof 0), and the
    statistics of all trials' individual errors pooled."""

    algorithm: str
    sequence: str
    metric: str
    kind: str
    n_trials: int
    n_ok: int
    trials: dict
    pooled: dict | None
    failures: list
    consistency: dict | None = None  # the ANEES over the trials (runs/consistency.py)

    def to_dict(self) -> dict:
        out = {"algorithm": self.algorithm, "sequence": self.sequence, "metric": self.metric, "kind": self.kind,
               "n_trials": self.n_trials, "n_ok": self.n_ok, "n_failed": self.n_trials - self.n_ok,
               "trials": self.trials, "pooled": self.pooled, "failures": self.failures}
        if self.consistency is not None:
            out["consistency"] = self.consistency
        return out


def trial_stats(values: list[float]) -> dict:
    """mean, median, min, max, std (ddof 0) and n of the trials' ``values``."""
    a = np.asarray(values, dtype=np.float64)
    return {"mean": float(a.mean()), "median": float(np.median(a)), "min": float(a.min()),
            "max": float(a.max()), "std": float(a.std()), "n": int(a.size)}


def summarize(outcomes: list[Outcome]) -> list[Summary]:
    """One :class:`Summary` per (algorithm, sequence, metric), in the order of ``outcomes``."""
    groups: dict[tuple, list[Outcome]] = {}
    for o in outcomes:
        groups.setdefault((o.algorithm, o.sequence, o.metric), []).append(o)
    out = []
    for (alg, seq, metric), group in groups.items():
        ok = [o for o in group if o.ok]
        trials = {}
        ok_values = [o.values for o in ok if o.values is not None]  # every ok outcome has its values
        if ok_values:
            keys = [k for k, v in ok_values[0].items() if isinstance(v, (int, float)) and v is not None]
            for k in keys:
                vals = [d.get(k) for d in ok_values]
                nums = [v for v in vals if isinstance(v, (int, float))]
                if len(nums) == len(vals):
                    trials[k] = trial_stats(nums)
        pooled = None
        arrays = [o.errors for o in ok if o.errors is not None and len(o.errors)]
        if arrays:
            pooled = error_stats(np.concatenate(arrays)).to_dict()
        failures = [{"trial": o.trial, "error": o.error} for o in group if not o.ok]
        consistency = trial_consistency([o.nees_steps for o in ok])
        out.append(Summary(alg, seq, metric, group[0].kind, len(group), len(ok), trials, pooled, failures, consistency))
    return out
