"""Running a benchmark: every (algorithm, sequence, trial, metric), in a process pool, inline,
or on a Dask distributed cluster.

The unit of work sent to a worker is a chunk of :class:`~slameval.runs.plan.Task` (one
estimate file with all metrics, :mod:`slameval.runs.evaluation`); a worker keeps the ground
truths it has read, so each is parsed once per worker. Every failure of a run becomes a failed
:class:`~slameval.runs.outcome.Outcome` with its reason; nothing stops the other runs. Results
come back to the coordinator (this process), which alone writes the history database.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable

from slameval.output.progress import Progress
from slameval.runs.dask_cluster import check_scheduler, check_timeout, iter_dask
from slameval.runs.outcome import Outcome
from slameval.runs.plan import BenchConfig, Task
from slameval.runs.pool import iter_pool


def chunked(tasks: list[Task], workers: int, max_chunk: int = 32) -> list[list[Task]]:
    """Tasks grouped by reference file (so workers reuse what they read), cut in chunks of
    about n / (4 workers), at most ``max_chunk``."""
    order = sorted(range(len(tasks)), key=lambda i: (tasks[i].ref, i))
    ordered = [tasks[i] for i in order]
    size = max(1, min(max_chunk, math.ceil(len(ordered) / max(1, 4 * workers))))
    return [ordered[i:i + size] for i in range(0, len(ordered), size)]


def execute(config: BenchConfig, jobs: int | None = None, scheduler: str | None = None,
            on_outcomes: Callable[[list[Outcome]], object] | None = None,
            progress: bool = True, scheduler_timeout: float = 15.0) -> list[Outcome]:
    """Every run of ``config``; ``on_outcomes`` sees each batch as it arrives (the history
    writes them there). Outcomes are returned in the config's task order. ``scheduler`` and
    ``scheduler_timeout`` are checked first (:func:`check_scheduler`, :func:`check_timeout`)."""
    if scheduler is not None:
        check_scheduler(scheduler)
        check_timeout(scheduler_timeout)
    jobs = jobs or os.cpu_count() or 1
    workers = jobs if scheduler is None else 8
    chunks = chunked(config.tasks, workers)
    source = iter_dask(chunks, scheduler, scheduler_timeout) if scheduler else iter_pool(chunks, jobs)
    done: list[Outcome] = []
    n_failed = 0
    total = config.n_runs
    try:
        with Progress(total, "bench", enabled=progress, delay=0.5) as bar:
            for batch in source:
                done.extend(batch)
                n_failed += sum(1 for o in batch if not o.ok)
                if on_outcomes is not None:
                    on_outcomes(batch)
                bar.set(len(done),
                        label=f"bench {len(done)}/{total} runs" + (f", {n_failed} failed" if n_failed else ""))
    finally:
        source.close()  # stopped early (an error, Ctrl-C, SIGTERM): the workers are stopped now
    order = {}
    for i, t in enumerate(config.tasks):
        for s in t.metrics:
            order[(t.algorithm, t.sequence, t.trial, s.name)] = i
    metric_rank = {s.name: k for k, s in enumerate(config.metrics)}
    done.sort(key=lambda o: (order.get(o.run_key, len(order)), metric_rank.get(o.metric, 0)))
    return done
