"""Consistency over runs: the average NEES per timestep (ANEES) of N runs of one estimator.

One run's NEES (:mod:`slameval.core.nees`) says little: it is one draw per pose, and a filter's
errors are correlated in time. Over N independent runs (Monte Carlo trials of one system on one
sequence), the average at each timestep t, ANEES_t = (1/N) sum_i NEES_i,t, follows
chi2(N d) / N for a consistent estimator (d degrees of freedom: 3 for position, orientation and
the planar x, y, yaw), whose two-sided 95 % bounds are chi2.ppf(0.025, N d) / N and
chi2.ppf(0.975, N d) / N (:func:`slameval.core.nees.anees_bounds_95`).

Each run is evaluated as ape evaluates it (the same association ``sync``, the same alignment
``align``: the NEES of :func:`slameval.metrics.absolute.ape`). The timesteps are the reference's:
the stamps of the reference poses each run was matched to (with the default nearest
association, the reference's own stamps; index-matched files: the pose index). ANEES_t is
taken at the timesteps where every run has a NEES (a matched pose whose covariance is regular),
so that each ANEES_t averages exactly N values and the bounds hold; a run's pose matched to no
reference timestep that the others share is left out (ov_eval's tools evaluate one run at a
time: an average over its runs needs them on the same timesteps).

Verdict of a part: ``consistent`` when at most ``max_outside`` of its timesteps (10 % by
default, against the 5 % a consistent estimator has) lie outside the bounds; else
``overconfident`` (its covariance too small) when more timesteps lie above the upper bound than
below the lower, ``underconfident`` otherwise. The overall verdict: overconfident when a part
is (the failure that misleads a fusion), else underconfident when a part is, else consistent.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from functools import reduce
from typing import Any

import numpy as np

from slameval.core.alignment import AlignOptions
from slameval.core.associate import SyncArg, SyncOptions
from slameval.core.errors import ResultWarning, SlamevalError
from slameval.core.nees import anees_bounds_95
from slameval.core.options import check_options, nested, option, with_fields
from slameval.core.trajectory import Trajectory
from slameval.metrics.absolute import ApeOptions, ApeResult, ape

PARTS = ("position", "orientation", "planar")
VERDICTS = ("consistent", "overconfident", "underconfident")


@dataclass(frozen=True)
class ConsistencyOptions:
    """How each run is aligned (``align``, as ape) and how the ANEES is judged:
    ``max_outside``, the share of timesteps that may lie outside the 95 % bounds of a
    consistent estimator."""

    align: AlignOptions = nested(AlignOptions)
    max_outside: float = option(0.1, "the share of timesteps whose ANEES may lie outside the 95 % chi-square "
                                     "bounds for the verdict consistent (a consistent estimator has 5 %)",
                                minimum=0.0, maximum=1.0, metavar="SHARE", group="consistency")

    def __post_init__(self) -> None:
        check_options(self)


@dataclass(frozen=True)
class AneesPart:
    """The ANEES of one part over the common timesteps: ``stamps_ns`` (T,) the reference's
    stamps (None for index-matched runs: ``index``), ``anees`` (T,), the 95 % ``bounds`` for
    ``n_runs`` runs of ``dof`` degrees of freedom, ``mean`` the mean ANEES over the timesteps
    (``dof`` when consistent), the shares of timesteps above, below and outside the bounds, and
    the ``verdict``."""

    name: str
    dof: int
    n_runs: int
    index: np.ndarray = field(repr=False)
    stamps_ns: np.ndarray | None = field(repr=False)
    anees: np.ndarray = field(repr=False)
    bounds: tuple[float, float]
    mean: float
    frac_above: float
    frac_below: float
    verdict: str

    @property
    def frac_outside(self) -> float:
        return self.frac_above + self.frac_below

    def to_dict(self) -> dict[str, Any]:
        return {"dof": self.dof, "n_runs": self.n_runs, "n_timesteps": int(self.anees.size), "mean": self.mean,
                "bounds_95": list(self.bounds), "frac_outside_95": self.frac_outside, "frac_above": self.frac_above,
                "frac_below": self.frac_below, "verdict": self.verdict}


@dataclass(frozen=True)
class ConsistencyResult:
    """The ANEES of each part that every run has (``parts``: position, orientation, planar),
    the overall ``verdict``, the number of runs, each run's ape result (``runs``, its ``nees``
    per pose; empty when computed from the runs' NEES alone, as bench does) and the warnings
    that apply."""

    parts: dict[str, AneesPart]
    verdict: str
    n_runs: int
    max_outside: float
    runs: tuple[ApeResult, ...] = field(default=(), repr=False)
    warnings: tuple[ResultWarning, ...] = ()

    metric = "nees"

    def to_dict(self) -> dict[str, Any]:
        """What --json prints: the verdict, each part's numbers, and each run's NEES (when
        its results are held)."""
        out = {"metric": self.metric, "n_runs": self.n_runs, "verdict": self.verdict,
               "max_outside": self.max_outside, "anees": {k: v.to_dict() for k, v in self.parts.items()},
               "warnings": [w.to_dict() for w in self.warnings]}
        if self.runs:
            out["runs"] = [{"n_matched": r.sync.n_matched, "nees": None if r.nees is None else r.nees.to_dict()}
                           for r in self.runs]
        return out


# one run's NEES per part: (the sorted keys of its timesteps with a NEES, the NEES there)
RunSteps = dict[str, tuple[np.ndarray, np.ndarray]]


def nees_consistency(
    ref: Trajectory,
    runs: Sequence[Trajectory],
    options: ConsistencyOptions = ConsistencyOptions(),
    *,
    sync: SyncArg = SyncOptions(),
    **changes: Any,
) -> ConsistencyResult:
    """The ANEES of the estimates ``runs`` (N runs of one system, each with covariances) against
    ``ref``, each aligned by ``options.align`` and associated by ``sync`` as ape does (options
    may be given by name: ``nees_consistency(ref, runs, align="se3")``); see the module
    docstring for the timesteps, bounds and verdicts."""
    options = with_fields(options, changes, "nees_consistency", {"sync": SyncOptions})
    if not runs:
        raise SlamevalError("no runs given: the ANEES needs at least one estimate with covariances")
    for i, est in enumerate(runs):
        if not est.has_covariances:
            raise SlamevalError(f"run {i + 1} ({est.name or 'unnamed'}) has no covariances: give estimates with "
                                "covariances (ov_eval's 20-column files, PoseWithCovarianceStamped or Odometry "
                                "topics), and not `ignore_covariances`")
    ape_options = ApeOptions(align=options.align, diagnosis=False)
    return anees_of_results([ape(ref, est, ape_options, sync=sync) for est in runs], options)


def anees_of_results(results: Sequence[ApeResult], options: ConsistencyOptions = ConsistencyOptions()
                     ) -> ConsistencyResult:
    """The ANEES of ape results of N runs (each with its NEES): see the module docstring."""
    stamped = bool(results) and results[0].ref.stamps_ns is not None
    found = anees_of_steps([run_steps(r) for r in results], options, stamped)
    return replace(found, runs=tuple(results))


def run_steps(res: ApeResult) -> RunSteps:
    """The NEES of one run per part at its timesteps: the keys are the reference stamps of the
    matched poses (ns), or the pose index when matched by index, those with a finite NEES only,
    sorted; a reference pose that two estimate poses took (nearest association may pair it
    twice) keeps the first."""
    if res.nees is None:
        return {}
    stamps = res.ref.stamps_ns
    keys = np.arange(len(res.ref), dtype=np.int64) if stamps is None else stamps
    out: RunSteps = {}
    for name, stats in res.nees.parts().items():
        finite = np.isfinite(stats.values)
        unique, first = np.unique(keys[finite], return_index=True)
        out[name] = (unique, stats.values[finite][first])
    return out


def anees_of_steps(steps: Sequence[RunSteps], options: ConsistencyOptions = ConsistencyOptions(),
                   stamped: bool = True) -> ConsistencyResult:
    """The ANEES of N runs given as their NEES per timestep (:func:`run_steps`); ``stamped``:
    the keys are stamps (ns), not pose indices. See the module docstring."""
    warnings: list[ResultWarning] = []
    parts: dict[str, AneesPart] = {}
    for name in PARTS:
        present = [s[name] for s in steps if name in s]
        if not present:
            continue
        if len(present) < len(steps):
            warnings.append(ResultWarning(f"anees_{name}_missing", f"{len(steps) - len(present)} of {len(steps)} "
                                          f"runs have no {name} NEES: no {name} ANEES"))
            continue
        common = reduce(np.intersect1d, [k for k, _ in present])
        if common.size == 0:
            warnings.append(ResultWarning(f"anees_{name}_no_common_timesteps", f"the runs share no reference timestep "
                                          f"with a {name} NEES: no {name} ANEES (with `method` interpolate, each run "
                                          "is matched at its own stamps: use nearest)"))
            continue
        largest = max(k.size for k, _ in present)
        if common.size < largest:
            warnings.append(ResultWarning(f"anees_{name}_timesteps_left_out", f"{name}: {common.size} reference "
                                          f"timesteps have a NEES in every run, of up to {largest} in one run; the "
                                          "others are left out", n_common=int(common.size), n_largest=int(largest)))
        values = np.stack([v[np.searchsorted(k, common)] for k, v in present])
        parts[name] = _part(name, common, stamped, values.mean(axis=0), len(steps), options.max_outside)
    if not parts:
        raise SlamevalError("no NEES part is common to every run (every covariance singular, or runs without "
                            "covariances): no ANEES")
    verdicts = {p.verdict for p in parts.values()}
    verdict = next((v for v in ("overconfident", "underconfident") if v in verdicts), "consistent")
    return ConsistencyResult(parts, verdict, len(steps), options.max_outside, (), tuple(warnings))


def _part(name: str, keys: np.ndarray, stamped: bool, anees: np.ndarray, n_runs: int, max_outside: float) -> AneesPart:
    dof = 3
    lo, hi = anees_bounds_95(dof, n_runs)
    above, below = float((anees > hi).mean()), float((anees < lo).mean())
    if above + below <= max_outside:
        verdict = "consistent"
    else:
        verdict = "overconfident" if above >= below else "underconfident"
    return AneesPart(name, dof, n_runs, keys, keys if stamped else None, anees, (lo, hi), float(anees.mean()), above,
                     below, verdict)
