"""The metrics a benchmark runs: a :class:`MetricSpec` names one metric kind of
:mod:`slameval.metrics.registry` with its options; evaluating it on one (reference, estimate)
pair gives the flat values (see the registry) and the individual errors that tables, gates,
comparisons, the history and the box plots read.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from slameval.core.associate import SyncOptions
from slameval.core.errors import warn
from slameval.core.options import options_dict
from slameval.metrics.registry import KINDS, METRICS, STAT_KEYS, MetricKind

__all__ = ["KINDS", "NAME_RE", "STAT_KEYS", "MetricSpec", "evaluate"]

NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_\-]*$")


@dataclass(frozen=True)
class MetricSpec:
    """One metric of a benchmark: ``name`` (unique), ``kind`` and its ``options``, the kind's
    options class (:class:`~slameval.metrics.absolute.ApeOptions`...), validated once when the
    config is read and handed to every run as they are; :attr:`options_json` is their JSON form
    (what results and the history record)."""

    name: str
    kind: str
    options: Any

    @cached_property
    def options_json(self) -> dict[str, Any]:
        return options_dict(self.options)

    def to_dict(self) -> dict:
        return {"name": self.name, "kind": self.kind, "options": self.options_json}

    @property
    def metric(self) -> MetricKind:
        return METRICS[self.kind]

    @property
    def primary(self) -> str:
        return self.metric.primary

    def unit(self, key: str | None = None) -> str:
        """The unit of value ``key`` (the primary value when None)."""
        return self.metric.unit(key or self.primary, self.options_json)

    def pooled_unit(self) -> str:
        return self.metric.pooled_unit(self.options_json)


def evaluate(spec: MetricSpec, ref, est, sync: SyncOptions) -> tuple[dict, np.ndarray, dict | None]:
    """(values, individual errors, NEES per timestep or None: see
    :func:`slameval.runs.consistency.nees_steps`) of ``spec`` on one pair; raises
    SlamevalError on bad input. The result's own warnings (``alignment_degenerate``...) are
    issued as SlamevalWarnings ``CODE: message``, which the runner keeps with the run
    (``Outcome.warnings``)."""
    from slameval.runs.consistency import nees_steps

    result = spec.metric.compute(ref, est, spec.options, sync=sync)
    for w in getattr(result, "warnings", ()):
        warn(f"{w.code}: {w.message}")
    return result.values(), result.pooled_errors(), nees_steps(result)
