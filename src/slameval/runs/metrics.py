"""The metrics a benchmark runs: a :class:`MetricSpec` names one metric kind of
:mod:`slameval.metrics.registry` with its options; evaluating it on one (reference, estimate)
pair gives the flat values (see the registry) and the individual errors that tables, gates,
comparisons, the history and the box plots read.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from slameval.core.associate import SyncOptions
from slameval.metrics.registry import KINDS, METRICS, STAT_KEYS, MetricKind

__all__ = ["KINDS", "NAME_RE", "STAT_KEYS", "MetricSpec", "evaluate", "known_value", "value_names"]

NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_\-]*$")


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
    def metric(self) -> MetricKind:
        return METRICS[self.kind]

    @property
    def primary(self) -> str:
        return self.metric.primary

    def unit(self, key: str | None = None) -> str:
        """The unit of value ``key`` (the primary value when None)."""
        return self.metric.unit(key or self.primary, self.options)

    def pooled_unit(self) -> str:
        return self.metric.pooled_unit(self.options)


def known_value(spec: MetricSpec, key: str) -> bool:
    """Whether ``key`` is a value this metric produces (per-length keys by their shape)."""
    return spec.metric.knows(key)


def value_names(spec: MetricSpec) -> list[str]:
    """The values every run of this metric has (for help and error messages)."""
    return list(spec.metric.value_names)


def evaluate(spec: MetricSpec, ref, est, sync: dict) -> tuple[dict, np.ndarray, dict | None]:
    """(values, individual errors, NEES per timestep or None: see
    :func:`slameval.runs.consistency.nees_steps`) of ``spec`` on one pair; raises
    SlamevalError on bad input. The result's own warnings (``alignment_degenerate``...) are
    issued as SlamevalWarnings ``CODE: message``, which the runner keeps with the run
    (``Outcome.warnings``)."""
    from slameval.core.errors import warn
    from slameval.runs.consistency import nees_steps

    result = spec.metric.evaluate(ref, est, spec.options, SyncOptions(**sync))
    for w in getattr(result, "warnings", ()):
        warn(f"{w.code}: {w.message}")
    return result.values(), result.pooled_errors(), nees_steps(result)
