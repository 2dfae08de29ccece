"""Consistency over a benchmark's trials: the ANEES of the trials of one (algorithm, sequence,
ape metric) whose estimates carry covariances (:mod:`slameval.metrics.consistency`: the
average NEES per reference timestep against the chi-square bounds for N trials, and its
verdict). Each trial's worker sends its NEES per timestep (:func:`nees_steps`); the statistics
over trials add the ANEES (:func:`trial_consistency`, ``consistency`` in the bench JSON)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from slameval.core.errors import SlamevalError
from slameval.metrics.absolute import ApeResult
from slameval.metrics.consistency import RunSteps, anees_of_steps, run_steps


def nees_steps(result: Any) -> RunSteps | None:
    """A trial's NEES per timestep: an ape result's with a NEES, else None."""
    if isinstance(result, ApeResult) and result.nees is not None:
        return run_steps(result)
    return None


def trial_consistency(steps: Sequence[RunSteps | None]) -> dict[str, Any] | None:
    """The ANEES of the ok trials of one group (their :func:`nees_steps`) as a JSON object;
    None unless at least 2 trials all have a NEES; ``{"error": ...}`` when they share no part
    or timestep."""
    if len(steps) < 2 or any(not s for s in steps):
        return None
    try:
        return anees_of_steps([s for s in steps if s]).to_dict()
    except SlamevalError as e:
        return {"error": str(e)}
