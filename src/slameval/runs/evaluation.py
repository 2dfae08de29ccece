"""The worker side of a benchmark: every metric of a :class:`~slameval.runs.plan.Task` (one
estimate file), each failure of a run (a missing file, no matching stamps, a metric that
cannot be computed) a failed :class:`~slameval.runs.outcome.Outcome` with its reason."""

from __future__ import annotations

import math
import time
import warnings

import numpy as np

from slameval.core.associate import SyncOptions
from slameval.core.errors import SlamevalError
from slameval.process_state import STATE, LastUsed
from slameval.runs.metric_specs import MetricSpec, evaluate
from slameval.runs.outcome import Outcome, read_options
from slameval.runs.plan import Task
from slameval.runs.read_cache import read_input, read_kept


def evaluate_task(task: Task, references: LastUsed) -> list[Outcome]:
    """All metrics of one task, its reference read through ``references`` (kept there for
    the next tasks); never raises (a failure is a failed Outcome per metric)."""

    def outcome(spec: MetricSpec, **kw) -> Outcome:
        return Outcome(task.algorithm, task.sequence, task.trial, spec.name, spec.kind, spec.options_json,
                       ref=task.ref, est=task.est, sync=task.sync, read=read_options(task), **kw)

    if task.error:
        return [outcome(s, status="failed", error=task.error) for s in task.metrics]
    t0 = time.perf_counter()
    try:
        assert task.est is not None, "a task without an error has its estimate"
        sync = SyncOptions(**task.sync)  # checked when the config was read
        ref, ref_sha, ref_warn = read_kept(references, task.ref, task.ref_read)
        est, est_sha, est_warn = read_input(task.est, task.est_read)
    except Exception as e:  # noqa: BLE001 - reported as this run's failure
        return [outcome(s, status="failed", error=_describe(e), seconds=time.perf_counter() - t0)
                for s in task.metrics]
    read_s = time.perf_counter() - t0
    out = []
    for spec in task.metrics:
        t1 = time.perf_counter()
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                values, errs, steps = evaluate(spec, ref, est, sync)
                values = {k: _finite(v) for k, v in values.items()}
                o = outcome(spec, status="ok", values=values, errors=np.asarray(errs, dtype=np.float64),
                            nees_steps=steps)
            except Exception as e:  # noqa: BLE001
                o = outcome(spec, status="failed", error=_describe(e))
        o.ref_sha256, o.est_sha256 = ref_sha, est_sha
        o.seconds = time.perf_counter() - t1 + read_s / len(task.metrics)
        o.warnings = ref_warn + est_warn + [str(w.message) for w in caught]
        out.append(o)
    return out


def evaluate_chunk(tasks: list[Task]) -> list[Outcome]:
    """The outcomes of a chunk of tasks (what a pool or Dask worker runs), the references
    kept in this process's ``STATE.references`` (:mod:`slameval.process_state`)."""
    out: list[Outcome] = []
    for t in tasks:
        out.extend(evaluate_task(t, STATE.references))
    return out


def _describe(e: BaseException) -> str:
    if isinstance(e, SlamevalError):
        return str(e)
    if isinstance(e, FileNotFoundError):
        return f"file not found: {e.filename}"
    if isinstance(e, OSError):
        return f"cannot read {e.filename}: {e.strerror}"
    return f"internal error {type(e).__name__}: {e}"


def _finite(v):
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(v) else None
    if isinstance(v, np.integer):
        return int(v)
    return v
