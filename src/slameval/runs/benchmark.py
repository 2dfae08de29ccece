"""``run_bench``: every run of a benchmark config, on a process pool or a Dask cluster, recorded
in the history as it arrives, with the config's gates checked."""

from __future__ import annotations

import time
from collections.abc import Callable
from functools import partial
from typing import TYPE_CHECKING

from slameval.runs.bench_results import BenchResults
from slameval.runs.config import BenchConfig
from slameval.runs.coordinator import execute
from slameval.runs.dask_cluster import check_scheduler, check_timeout
from slameval.runs.gates import evaluate_gates
from slameval.runs.outcome import Outcome

if TYPE_CHECKING:
    from slameval.runs.history import History


def run_bench(
    config: BenchConfig,
    *,
    jobs: int | None = None,
    scheduler: str | None = None,
    db: str | None = None,
    labels: dict | None = None,
    argv: list[str] | None = None,
    progress: bool = True,
    scheduler_timeout: float = 15.0,
) -> BenchResults:
    """Run every (algorithm, sequence, trial, metric) of ``config`` on ``jobs`` processes (all
    cores by default) or the Dask cluster at ``scheduler``; with ``db`` each result is
    recorded in that history as it arrives (by this process only). Gates of the config are
    checked; the results hold everything the tables, figures and files need."""
    labels = {**config.labels, **(labels or {})}
    if scheduler is not None:  # a bad address is refused before the history records an entry
        check_scheduler(scheduler)
    check_timeout(scheduler_timeout)
    history: History | None = None
    bench_id: int | None = None
    record: Callable[[list[Outcome]], object] | None = None
    if db:
        from slameval.runs.history import History

        history = History(db)
        bench_id = history.start_bench(title=config.title, config=config.path, argv=argv, labels=labels,
                                       n_runs=config.n_runs)
        record = partial(history.record, bench_id)
    t0 = time.perf_counter()
    try:
        outcomes = execute(config, jobs=jobs, scheduler=scheduler, progress=progress,
                           scheduler_timeout=scheduler_timeout, on_outcomes=record)
        seconds = time.perf_counter() - t0
        if history is not None and bench_id is not None:
            history.finish_bench(bench_id, len(outcomes), sum(1 for o in outcomes if not o.ok))
    except BaseException:  # Ctrl-C, a signal, a failure: the entry says it did not finish
        if history is not None and bench_id is not None:
            history.interrupt_bench(bench_id)
        raise
    finally:
        if history is not None:
            history.close()
    results = BenchResults(
        config.title, config.metrics, [(s.name, s.label) for s in config.sequences],
        [(a.name, a.label) for a in config.algorithms], outcomes, labels=labels, config=config.path,
        seconds=seconds, bench_id=bench_id, robustness=config.robustness,
    )
    results.checks = evaluate_gates(config.gates, results.runs)
    return results
