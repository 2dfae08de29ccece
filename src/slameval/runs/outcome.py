"""What a run of a benchmark gives: one :class:`Outcome` per (algorithm, sequence, trial,
metric), ok with its values and errors or failed with its reason, and how its inputs were
read (:func:`read_options`, part of a result's identity in the history)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from slameval.runs.plan import Task


@dataclass
class Outcome:
    """One run: a metric on one (algorithm, sequence, trial)."""

    algorithm: str
    sequence: str
    trial: str
    metric: str
    kind: str
    options: dict
    status: str  # "ok" or "failed"
    error: str | None = None
    values: dict | None = None
    errors: np.ndarray | None = field(default=None, repr=False)
    ref: str | None = None
    est: str | None = None
    ref_sha256: str | None = None
    est_sha256: str | None = None
    sync: dict = field(default_factory=dict)
    seconds: float = 0.0
    warnings: list = field(default_factory=list)
    read: dict = field(default_factory=dict)
    nees_steps: dict | None = field(default=None, repr=False)  # the NEES per timestep (runs/consistency.py)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def run_key(self) -> tuple[str, str, str, str]:
        return (self.algorithm, self.sequence, self.trial, self.metric)


    def to_dict(self) -> dict:
        return {
            "algorithm": self.algorithm, "sequence": self.sequence, "trial": self.trial, "metric": self.metric,
            "kind": self.kind, "status": self.status, "error": self.error, "values": self.values,
            "options": self.options, "sync": self.sync, "ref": self.ref, "est": self.est,
            "ref_sha256": self.ref_sha256, "est_sha256": self.est_sha256, "seconds": self.seconds,
            "warnings": self.warnings, "read": self.read,
        }


def failed_outcomes(chunk: list[Task], message: str) -> list[Outcome]:
    """Every run of ``chunk`` failed with ``message`` (its worker died, its Dask task failed)."""
    return [Outcome(t.algorithm, t.sequence, t.trial, s.name, s.kind, s.options_json, "failed", message,
                    ref=t.ref, est=t.est, sync=t.sync, read=read_options(t)) for t in chunk for s in t.metrics]


def read_options(task: Task) -> dict:
    """How the inputs were read (format, times file, duplicates, covariances, bag topic...): part of a
    result's identity. The keys of the history's first entries stay as they were
    (``ref_drop_duplicates``: duplicates first); ``ref_duplicates`` ("last") and
    ``ref_ignore_covariances`` (true), and their ``est_`` twins, are added only when set, so
    that an unchanged config keeps the identity it had."""
    ref, est = task.ref_read, task.est_read
    out: dict = {"ref_format": ref.format, "est_format": est.format, "ref_times": ref.times, "est_times": est.times}
    for role, read in (("ref", ref), ("est", est)):
        out[f"{role}_drop_duplicates"] = read.duplicates == "first"
        if read.duplicates not in ("keep", "first"):
            out[f"{role}_duplicates"] = read.duplicates
        if read.ignore_covariances:
            out[f"{role}_ignore_covariances"] = True
        for name in ("topic", "frames", "use_record_time"):  # set only when given: identities stay as they were
            value = getattr(read, name)
            if value not in (None, False):
                out[f"{role}_{name}"] = list(value) if isinstance(value, tuple) else value
    return out

