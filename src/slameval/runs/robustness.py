"""Robustness scores of a benchmark: what challenge leaderboards rank by.

For each algorithm x sequence over its trials, and for each algorithm over all its sequences
and trials, from the ATE of each run (the RMSE of an ``ape`` metric of relation ``trans``, in
metres) and its coverage (``coverage_pct``, % of the reference's time):

- a run *counts* when it finished (did not fail) and covers at least ``success_min_coverage``
  % of the reference (a run of unknown coverage, an evo zip's, counts: the floor cannot be
  applied to it);
- **success rate** at threshold t: ``#(runs that count AND ATE <= t) / #runs``, one per
  threshold of ``success_ate`` (m); failed runs are in the denominator, so they are failures;
- **cumulative error curve** F(e) = ``#(runs that count AND ATE <= e) / #runs``: the share of
  the runs with an ATE of at most e (m), which never reaches 1 when some runs failed or are
  under-covered;
- **AUC** = ``(1 / L) * integral_0^L F(e) de`` with L = ``auc_limit`` (m), in 0..1 (1: every run
  counts with ATE 0), as ETH3D SLAM ranks; exactly ``mean over the runs of max(0, 1 - ATE / L)``,
  0 for runs that do not count;
- **threshold score**, as the Hilti SLAM challenge scores: each run that counts earns the
  points of the first band its ATE falls in (ATE <= ``score_bands[i]``: ``score_points[i]``;
  beyond the last band 0), and the score is the sum over the runs. Defaults: bands 0.05, 0.1,
  0.2, 0.5 m give 10, 6, 3, 1 points.

Scores are shown only when asked for (the bench config's ``robustness:`` key, or
``slameval table --robustness`` and its flags); the tables are otherwise as before.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from slameval.core.options import OptionError, check_options, option, options_dict

if TYPE_CHECKING:
    from slameval.runs.metric_specs import MetricSpec


@dataclass(frozen=True)
class RobustnessOptions:
    """The thresholds of the robustness scores (the bench config's ``robustness:`` keys and
    ``slameval table``'s flags)."""

    success_ate: tuple[float, ...] = option(
        (0.1, 0.2, 0.5), "ATE thresholds (m) of the success rates, increasing", positive=True, unit="m", metavar="M")
    success_min_coverage: float = option(
        90.0, "the coverage a run needs to count as a success, for the curve and for points", minimum=0.0,
        maximum=100.0, unit="%", metavar="PCT")
    auc_limit: float = option(0.5, "upper end (m) of the area under the cumulative error curve", positive=True,
                              unit="m", metavar="M")
    score_bands: tuple[float, ...] = option(
        (0.05, 0.1, 0.2, 0.5), "upper ATE edges (m) of the bands of the points, increasing", positive=True, unit="m",
        metavar="M")
    score_points: tuple[float, ...] = option(
        (10.0, 6.0, 3.0, 1.0), "points of each band (the first band whose edge the ATE is at most)", minimum=0.0,
        metavar="P")

    def __post_init__(self) -> None:
        check_options(self)
        for name in ("success_ate", "score_bands"):
            values = np.asarray(getattr(self, name))
            if values.size > 1 and not np.all(np.diff(values) > 0):
                raise OptionError(name, f"must be increasing, got {list(getattr(self, name))!r}")
        if len(self.score_points) != len(self.score_bands):
            raise OptionError("score_points", f"must give one number per band of `score_bands` "
                                              f"({len(self.score_bands)}), got {len(self.score_points)}")

    def to_dict(self) -> dict[str, Any]:
        return options_dict(self)


# --------------------------------------------------------------------------------------
# the formulas, on arrays of runs


def counted_runs(finished: np.ndarray, coverage_pct: np.ndarray, min_coverage_pct: float) -> np.ndarray:
    """Boolean per run: it finished and covers at least ``min_coverage_pct`` % of the reference
    (``coverage_pct`` NaN, unknown as in an evo zip: it counts, the floor cannot be applied)."""
    cov = np.asarray(coverage_pct, dtype=np.float64)
    return np.asarray(finished, dtype=bool) & ((cov >= min_coverage_pct) | np.isnan(cov))


def run_successes(ate: np.ndarray, counted: np.ndarray, thresholds: Sequence[float] | np.ndarray) -> np.ndarray:
    """Boolean (runs, thresholds): the run counts and its ATE is at most the threshold (m)."""
    ate, counted = np.asarray(ate, dtype=np.float64), np.asarray(counted, dtype=bool)
    return counted[:, None] & (ate[:, None] <= np.asarray(thresholds, dtype=np.float64)[None, :])


def success_rates(ate: np.ndarray, counted: np.ndarray, thresholds: Sequence[float] | np.ndarray) -> np.ndarray:
    """Per threshold t (m): ``#(counted AND ATE <= t) / #runs`` (NaN without runs)."""
    if np.size(ate) == 0:
        return np.full(len(thresholds), np.nan)
    return np.asarray(run_successes(ate, counted, thresholds).mean(axis=0), dtype=np.float64)


def error_curve(ate: np.ndarray, counted: np.ndarray, at: np.ndarray) -> np.ndarray:
    """The cumulative error curve F(e) at each e of ``at`` (m): ``#(counted AND ATE <= e) / #runs``."""
    return success_rates(ate, counted, np.asarray(at, dtype=np.float64))


def curve_auc(ate: np.ndarray, counted: np.ndarray, limit: float) -> float:
    """``(1 / limit) * integral_0^limit F(e) de`` of :func:`error_curve`, in 0..1, computed exactly
    as ``mean over the runs of max(0, 1 - ATE / limit)`` (0 for runs that do not count; NaN
    without runs)."""
    ate, counted = np.asarray(ate, dtype=np.float64), np.asarray(counted, dtype=bool)
    if ate.size == 0:
        return float("nan")
    share = np.where(counted, np.clip(1.0 - ate / limit, 0.0, 1.0), 0.0)
    return float(share.mean())


def band_points(ate: np.ndarray, counted: np.ndarray, bands: Sequence[float], points: Sequence[float]) -> np.ndarray:
    """Points per run: ``points[i]`` for the first band with ``ATE <= bands[i]`` (bands increasing,
    m), 0 beyond the last band and for runs that do not count."""
    ate, counted = np.asarray(ate, dtype=np.float64), np.asarray(counted, dtype=bool)
    band = np.searchsorted(np.asarray(bands, dtype=np.float64), np.where(counted, ate, np.inf), side="left")
    table = np.append(np.asarray(points, dtype=np.float64), 0.0)
    return np.asarray(table[band], dtype=np.float64)


# --------------------------------------------------------------------------------------
# the scores of a table's rows


@dataclass(frozen=True)
class Scores:
    """The robustness of one algorithm on one sequence (``sequence`` None: over all its
    sequences): ``n_runs`` trials, ``n_counted`` of them counted, ``success`` one rate per
    threshold, ``points`` the threshold score (sum over the runs), ``auc`` the area under the
    cumulative error curve, and ``curve_ate`` the counted runs' ATEs, sorted (m): F(e) is
    ``#(curve_ate <= e) / n_runs``."""

    algorithm: str
    sequence: str | None
    n_runs: int
    n_counted: int
    success: tuple[float, ...]
    points: float
    auc: float
    curve_ate: tuple[float, ...]

    def to_dict(self) -> dict[str, Any]:
        return {"algorithm": self.algorithm, "sequence": self.sequence, "n_runs": self.n_runs,
                "n_counted": self.n_counted, "success": list(self.success), "points": self.points,
                "auc": self.auc, "curve_ate": list(self.curve_ate)}


def scores_of(algorithm: str, sequence: str | None, ate: np.ndarray, coverage_pct: np.ndarray, finished: np.ndarray,
              options: RobustnessOptions) -> Scores:
    """The :class:`Scores` of the runs given as arrays (``ate`` NaN where a run failed)."""
    counted = counted_runs(finished, coverage_pct, options.success_min_coverage)
    return Scores(algorithm, sequence, int(ate.size), int(counted.sum()),
                  tuple(float(x) for x in success_rates(ate, counted, options.success_ate)),
                  float(band_points(ate, counted, options.score_bands, options.score_points).sum()),
                  curve_auc(ate, counted, options.auc_limit), tuple(float(x) for x in np.sort(ate[counted])))


def is_ate_metric(spec: MetricSpec) -> bool:
    """Whether ``spec`` gives an ATE in metres: an ape metric of relation ``trans``."""
    return spec.kind == "ape" and spec.options.relation == "trans"


def success_header(threshold: float) -> str:
    """The name of a success rate's column: ``success_ate_0.1`` (m)."""
    return f"success_ate_{threshold:g}"


def describe(options: RobustnessOptions) -> str:
    """One line saying how the scores were computed (LaTeX: :func:`tex_signs` after escaping)."""
    bands = ", ".join(f"≤ {b:g} m: {p:g}" for b, p in zip(options.score_bands, options.score_points))
    return (f"a run counts when it finished with coverage ≥ {options.success_min_coverage:g} % (or unknown); "
            "success: share of trials with ATE ≤ each threshold; AUC of the cumulative ATE curve up to "
            f"{options.auc_limit:g} m (1: perfect); points per run {bands}, else 0")


def tex_signs(text: str) -> str:
    """``≤`` and ``≥`` of escaped text as LaTeX math (``$\\le$``, ``$\\ge$``)."""
    return text.replace("≤", r"$\le$").replace("≥", r"$\ge$")
