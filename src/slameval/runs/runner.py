"""Running a benchmark: every (algorithm, sequence, trial, metric), in a process pool, inline,
or on a Dask distributed cluster, and the statistics over trials.

The unit of work sent to a worker is a chunk of :class:`~slameval.runs.plan.Task` (one
estimate file with all metrics); a worker keeps the ground truths it has read, so each is
parsed once per worker. Every failure of a run (missing file, no matching stamps, a metric
that cannot be computed) becomes a failed :class:`Outcome` with its reason; nothing stops the
other runs. Results come back to the coordinator, which alone writes the history database.
"""

from __future__ import annotations

import hashlib
import math
import os
import sys
import time
import warnings
from collections import OrderedDict
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np

from slameval.core.errors import SlamevalError
from slameval.runs.metrics import MetricSpec, evaluate
from slameval.runs.plan import BenchConfig, Task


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


# --------------------------------------------------------------------------------------
# the worker side

_CACHE: OrderedDict = OrderedDict()
_CACHE_SIZE = 16


def _read(path: str, fmt: str | None, times: str | None, drop_duplicates: bool, cache: bool):
    """(trajectory, sha256, warnings) of an input; references are kept per worker."""
    from slameval.formats import file_sha256, read_trajectory

    st = os.stat(path)
    key = (path, fmt, times, drop_duplicates, st.st_mtime_ns, st.st_size)
    if cache and key in _CACHE:
        _CACHE.move_to_end(key)
        return _CACHE[key]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        traj = read_trajectory(path, fmt, times, drop_duplicates=drop_duplicates)
    sha = file_sha256(path)
    if times:
        sha = hashlib.sha256((sha + file_sha256(times)).encode()).hexdigest()
    entry = (traj, sha, [str(w.message) for w in caught])
    if cache:
        _CACHE[key] = entry
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    return entry


def _describe(e: BaseException) -> str:
    if isinstance(e, SlamevalError):
        return str(e)
    if isinstance(e, FileNotFoundError):
        return f"file not found: {e.filename}"
    if isinstance(e, OSError):
        return f"cannot read {e.filename}: {e.strerror}"
    return f"internal error {type(e).__name__}: {e}"


def evaluate_task(task: Task) -> list[Outcome]:
    """All metrics of one task; never raises (a failure is a failed Outcome per metric)."""

    def outcome(spec: MetricSpec, **kw) -> Outcome:
        return Outcome(task.algorithm, task.sequence, task.trial, spec.name, spec.kind, spec.options,
                       ref=task.ref, est=task.est, sync=task.sync, read=read_options(task), **kw)

    if task.error:
        return [outcome(s, status="failed", error=task.error) for s in task.metrics]
    t0 = time.perf_counter()
    try:
        assert task.est is not None, "a task without an error has its estimate"
        ref, ref_sha, ref_warn = _read(task.ref, task.ref_format, task.ref_times, task.ref_drop_duplicates, True)
        est, est_sha, est_warn = _read(task.est, task.est_format, task.est_times, task.est_drop_duplicates, False)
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
                values, errs = evaluate(spec, ref, est, task.sync)
                values = {k: _finite(v) for k, v in values.items()}
                o = outcome(spec, status="ok", values=values, errors=np.asarray(errs, dtype=np.float64))
            except Exception as e:  # noqa: BLE001
                o = outcome(spec, status="failed", error=_describe(e))
        o.ref_sha256, o.est_sha256 = ref_sha, est_sha
        o.seconds = time.perf_counter() - t1 + read_s / len(task.metrics)
        o.warnings = ref_warn + est_warn + [str(w.message) for w in caught]
        out.append(o)
    return out


def _finite(v):
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(v) else None
    if isinstance(v, np.integer):
        return int(v)
    return v


def evaluate_chunk(tasks: list[Task]) -> list[Outcome]:
    """The outcomes of a chunk of tasks (what a pool or Dask worker runs)."""
    out: list[Outcome] = []
    for t in tasks:
        out.extend(evaluate_task(t))
    return out


# --------------------------------------------------------------------------------------
# the coordinator side


def chunked(tasks: list[Task], workers: int, max_chunk: int = 32) -> list[list[Task]]:
    """Tasks grouped by reference file (so workers reuse what they read), cut in chunks of
    about n / (4 workers), at most ``max_chunk``."""
    order = sorted(range(len(tasks)), key=lambda i: (tasks[i].ref, i))
    ordered = [tasks[i] for i in order]
    size = max(1, min(max_chunk, math.ceil(len(ordered) / max(1, 4 * workers))))
    return [ordered[i:i + size] for i in range(0, len(ordered), size)]


def _pool_context():
    import multiprocessing as mp
    import threading

    # fork starts fastest, but is safe only while this process runs no other thread; else a
    # fork server (started once, thread-free, with slameval already imported)
    methods = mp.get_all_start_methods()
    if sys.platform.startswith("linux") and "fork" in methods and threading.active_count() == 1:
        return mp.get_context("fork")
    if "forkserver" in methods:
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(["slameval.runs.runner"])
        return ctx
    return mp.get_context("spawn")


def iter_pool(chunks: list[list[Task]], jobs: int) -> Iterator[list[Outcome]]:
    from concurrent.futures import ProcessPoolExecutor, as_completed

    if jobs <= 1 or len(chunks) <= 1:
        for c in chunks:
            yield evaluate_chunk(c)
        return
    with ProcessPoolExecutor(max_workers=min(jobs, len(chunks)), mp_context=_pool_context()) as ex:
        futures = {ex.submit(evaluate_chunk, c): c for c in chunks}
        try:
            for fut in as_completed(futures):
                try:
                    yield fut.result()
                except Exception as e:  # noqa: BLE001 - a worker died: its runs failed, not the others
                    yield _chunk_failed(futures[fut], f"worker failed: {type(e).__name__}: {e}")
        except BaseException:
            for f in futures:
                f.cancel()
            raise


def iter_dask(chunks: list[list[Task]], scheduler: str, timeout: float = 15.0) -> Iterator[list[Outcome]]:
    """Run the chunks on the Dask cluster at ``scheduler`` (tcp://HOST:PORT, or ``local`` /
    ``local:N`` for a LocalCluster of N worker processes on this machine)."""
    try:
        from distributed import Client, as_completed
    except ModuleNotFoundError:
        raise SlamevalError("--scheduler needs Dask distributed: pip install 'slameval[dask]'") from None
    cluster = None
    try:
        if scheduler == "local" or scheduler.startswith("local:"):
            try:
                n = int(scheduler.split(":", 1)[1]) if ":" in scheduler else (os.cpu_count() or 1)
            except ValueError:
                raise SlamevalError(f"--scheduler local:N takes a number of workers, got {scheduler!r}") from None
            cluster = local_cluster(n)
            client = Client(cluster)
        else:
            try:
                client = Client(scheduler, timeout=f"{timeout}s")
            except (OSError, TimeoutError) as e:
                raise SlamevalError(f"cannot reach the Dask scheduler at {scheduler}: {e}") from None
        with client:
            futures = client.map(evaluate_chunk, chunks, pure=False)
            index = {f.key: i for i, f in enumerate(futures)}
            for fut in as_completed(futures):
                try:
                    yield fut.result()
                except Exception as e:  # noqa: BLE001 - e.g. KilledWorker: those runs failed
                    yield _chunk_failed(chunks[index[fut.key]], f"Dask task failed: {type(e).__name__}: {e}")
                fut.release()
    finally:
        if cluster is not None:
            cluster.close()


def local_cluster(n_workers: int):
    """A Dask LocalCluster of ``n_workers`` single-threaded worker processes on loopback,
    without Dask's default MALLOC_TRIM_THRESHOLD_=65536 for workers: with it glibc maps and
    unmaps every array above 128 KiB, which makes the metrics ~1.5 times slower."""
    import dask
    from distributed import LocalCluster

    env = dict(dask.config.get("distributed.nanny.pre-spawn-environ", {}) or {})
    env.pop("MALLOC_TRIM_THRESHOLD_", None)
    with dask.config.set({"distributed.nanny.pre-spawn-environ": env}):
        return LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                            dashboard_address=None)


def _chunk_failed(chunk: list[Task], message: str) -> list[Outcome]:
    return [Outcome(t.algorithm, t.sequence, t.trial, s.name, s.kind, s.options, "failed", message,
                    ref=t.ref, est=t.est, sync=t.sync, read=read_options(t)) for t in chunk for s in t.metrics]


def read_options(task: Task) -> dict:
    """How the inputs were read (format, times file, duplicates): part of a result's identity."""
    return {"ref_format": task.ref_format, "est_format": task.est_format, "ref_times": task.ref_times,
            "est_times": task.est_times, "ref_drop_duplicates": task.ref_drop_duplicates,
            "est_drop_duplicates": task.est_drop_duplicates}


def execute(config: BenchConfig, jobs: int | None = None, scheduler: str | None = None,
            on_outcomes: Callable[[list[Outcome]], object] | None = None,
            progress: bool = True, scheduler_timeout: float = 15.0) -> list[Outcome]:
    """Every run of ``config``; ``on_outcomes`` sees each batch as it arrives (the history
    writes them there). Outcomes are returned in the config's task order."""
    from slameval.output.progress import Progress

    jobs = jobs or os.cpu_count() or 1
    workers = jobs if scheduler is None else 8
    chunks = chunked(config.tasks, workers)
    source = iter_dask(chunks, scheduler, scheduler_timeout) if scheduler else iter_pool(chunks, jobs)
    done: list[Outcome] = []
    n_failed = 0
    total = config.n_runs
    with Progress(total, "bench", enabled=progress, delay=0.5) as bar:
        for batch in source:
            done.extend(batch)
            n_failed += sum(1 for o in batch if not o.ok)
            if on_outcomes is not None:
                on_outcomes(batch)
            bar.set(len(done), label=f"bench {len(done)}/{total} runs" + (f", {n_failed} failed" if n_failed else ""))
    order = {}
    for i, t in enumerate(config.tasks):
        for s in t.metrics:
            order[(t.algorithm, t.sequence, t.trial, s.name)] = i
    metric_rank = {s.name: k for k, s in enumerate(config.metrics)}
    done.sort(key=lambda o: (order.get(o.run_key, len(order)), metric_rank.get(o.metric, 0)))
    return done


# --------------------------------------------------------------------------------------
# statistics over trials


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

    def to_dict(self) -> dict:
        return {"algorithm": self.algorithm, "sequence": self.sequence, "metric": self.metric, "kind": self.kind,
                "n_trials": self.n_trials, "n_ok": self.n_ok, "n_failed": self.n_trials - self.n_ok,
                "trials": self.trials, "pooled": self.pooled, "failures": self.failures}


def trial_stats(values: list[float]) -> dict:
    a = np.asarray(values, dtype=np.float64)
    return {"mean": float(a.mean()), "median": float(np.median(a)), "min": float(a.min()),
            "max": float(a.max()), "std": float(a.std()), "n": int(a.size)}


def summarize(outcomes: list[Outcome]) -> list[Summary]:
    from slameval.core.stats import error_stats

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
        out.append(Summary(alg, seq, metric, group[0].kind, len(group), len(ok), trials, pooled, failures))
    return out
