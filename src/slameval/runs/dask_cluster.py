"""Running chunks of tasks on a Dask distributed cluster: one at an address, or a
LocalCluster of worker processes on this machine (``--scheduler local:N``).

The scheduler at an address is reached by distributed's own client; a peer that is not a Dask
scheduler (an HTTP server, a silent one) is told within the timeout, not waited for (Dask
waits for a handshake without a deadline). distributed is an optional dependency (the
``dask`` extra), imported only here, when a benchmark runs on it."""

from __future__ import annotations

import gc
import math
import os
import re
import threading
import time
from collections.abc import Generator
from typing import Any

from slameval.core.errors import SlamevalError
from slameval.runs.evaluation import evaluate_chunk
from slameval.runs.outcome import Outcome, failed_outcomes
from slameval.runs.plan import Task
from slameval.runs.workers import signals_held


def iter_dask(chunks: list[list[Task]], scheduler: str, timeout: float = 15.0) -> Generator[list[Outcome], None, None]:
    """Run the chunks on the Dask cluster at ``scheduler`` (tcp://HOST:PORT or HOST:PORT, or
    ``local`` / ``local:N`` for a LocalCluster of N worker processes on this machine; see
    :func:`check_scheduler`). A TCP address is first checked to be a Dask scheduler
    (:func:`check_dask_peer`), within ``timeout`` seconds."""
    where = check_scheduler(scheduler)
    timeout = check_timeout(timeout)
    try:
        from distributed import Client, wait
    except ModuleNotFoundError:
        raise SlamevalError("--scheduler needs Dask distributed: pip install 'slameval[dask]'") from None
    cluster: Any = None
    client: Any = None
    try:
        if isinstance(where, int):
            cluster = local_cluster(where)
            client = Client(cluster)
        else:
            if where is not None:
                check_dask_peer(scheduler, timeout)
            try:
                client = Client(scheduler, timeout=f"{timeout}s")
            except (OSError, TimeoutError) as e:
                raise SlamevalError(f"cannot reach the Dask scheduler at {scheduler}: {e}") from None
            except Exception as e:  # noqa: BLE001 - whatever else the connection met: said, not a traceback
                raise SlamevalError(f"cannot connect to the Dask scheduler at {scheduler}: "
                                    f"{type(e).__name__}: {e}") from None
        with client:
            _wait_for_a_worker(client, scheduler, timeout)
            futures: Any = client.map(evaluate_chunk, chunks, pure=False)
            index = {f.key: i for i, f in enumerate(futures)}
            pending = set(futures)
            workerless_since: float | None = None
            while pending:
                try:
                    done, pending = wait(pending, timeout=WORKER_POLL_S, return_when="FIRST_COMPLETED")
                except TimeoutError:  # distributed's wait raises when nothing finished in time
                    done = set()
                for fut in done:
                    try:
                        yield fut.result()
                    except Exception as e:  # noqa: BLE001 - e.g. KilledWorker: those runs failed
                        yield failed_outcomes(chunks[index[fut.key]], f"Dask task failed: {type(e).__name__}: {e}")
                    fut.release()
                if done or not pending:
                    workerless_since = None
                    continue
                # nothing finished meanwhile: a cluster whose last worker is gone waits for ever
                if client.scheduler_info(n_workers=-1).get("workers"):
                    workerless_since = None
                elif workerless_since is None:
                    workerless_since = time.monotonic()
                elif time.monotonic() - workerless_since > timeout:
                    lost = f"the Dask scheduler at {scheduler} lost its last worker and none came within {timeout:g} s"
                    for fut in pending:
                        yield failed_outcomes(chunks[index[fut.key]], lost)
                        fut.release()
                    pending = set()
    finally:
        if cluster is not None:
            cluster.close()
            # its workers' queues freed now, even when an exception (whose traceback holds this
            # frame) ends the process: each unlinks its semaphores (else multiprocessing's
            # resource tracker removes them after this process and says so on stderr)
            cluster = client = futures = None
            gc.collect()


WORKER_POLL_S = 0.5  # how often a bench with nothing finishing asks the scheduler whether it has workers


def _wait_for_a_worker(client: Any, scheduler: str, timeout: float) -> None:
    """Return once the cluster has a worker; a SlamevalError when none comes within ``timeout`` s
    (a scheduler with no workers would take the tasks and never run them)."""
    try:
        client.wait_for_workers(1, timeout=timeout)
    except TimeoutError:
        raise SlamevalError(f"the Dask scheduler at {scheduler} has no workers (none came within {timeout:g} s): "
                            "start workers (dask worker ADDRESS), or use --scheduler local:N") from None


# [PROTOCOL://]HOST:PORT, the host a name, an IPv4 address or an IPv6 one in brackets
_ADDRESS_RE = re.compile(r"(?:(?P<protocol>[a-z][a-z0-9+.-]*)://)?(?P<host>\[[0-9A-Fa-f:.]+\]|[^\s:/\[\]@]+)"
                         r":(?P<port>\d{1,5})")
MAX_TIMEOUT_S = 86400.0
# the shortest timeout: in less, looking the scheduler's name up and connecting to it may not be
# done even when it answers at once, so the timeout would only ever say it did not
MIN_TIMEOUT_S = 1.0
MAX_LOCAL_WORKERS_PER_CORE = 4  # local:N: more processes than this only contend for the cores


def check_scheduler(scheduler: str) -> int | tuple[str, int] | None:
    """What ``scheduler`` names: the number of workers of a LocalCluster (``local``: one per
    core, ``local:N``: N >= 1), (host, port) of a TCP scheduler (``tcp://HOST:PORT`` or
    ``HOST:PORT``), None for another Dask protocol (``tls://HOST:PORT``, ``inproc://...``),
    which Dask checks itself. Anything else is a SlamevalError."""
    if scheduler == "local":
        return os.cpu_count() or 1
    if scheduler.startswith("local:"):
        n = scheduler[len("local:"):]
        most = MAX_LOCAL_WORKERS_PER_CORE * (os.cpu_count() or 1)
        if not n.isdigit() or not 1 <= int(n) <= most:
            raise SlamevalError(f"--scheduler local:N takes a number of workers from 1 to {most} "
                                f"({MAX_LOCAL_WORKERS_PER_CORE} per core), got {scheduler!r}")
        return int(n)
    if scheduler.startswith("inproc://"):
        return None
    m = _ADDRESS_RE.fullmatch(scheduler)
    if not m or not 0 < int(m["port"]) < 65536:
        raise SlamevalError(f"--scheduler takes tcp://HOST:PORT (or HOST:PORT), local or local:N, got {scheduler!r}")
    if m["protocol"] not in (None, "tcp"):
        return None
    return m["host"].strip("[]"), int(m["port"])


def check_timeout(timeout: float) -> float:
    """``timeout`` (seconds) as a float: finite, at least MIN_TIMEOUT_S and at most a day."""
    if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or not math.isfinite(timeout) \
            or timeout <= 0:
        raise SlamevalError(f"--scheduler-timeout must be a finite number > 0, got {timeout}")
    if timeout < MIN_TIMEOUT_S:
        raise SlamevalError(f"--scheduler-timeout must be at least {MIN_TIMEOUT_S:g} s (less cannot tell a scheduler "
                            f"that answers from one that does not), got {timeout:g}")
    if timeout > MAX_TIMEOUT_S:
        raise SlamevalError(f"--scheduler-timeout must be at most {MAX_TIMEOUT_S:g} s (a day), got {timeout:g}")
    return float(timeout)

def local_cluster(n_workers: int):
    """A Dask LocalCluster of ``n_workers`` single-threaded worker processes on loopback.

    * Without Dask's default MALLOC_TRIM_THRESHOLD_=65536 for workers: with it glibc maps and
      unmaps every array above 128 KiB, which makes the metrics ~1.5 times slower.
    * Its processes die with this one (Dask's nanny holds a pipe they watch) and leave Ctrl-C
      to it (:func:`~slameval.runs.workers.dask_setup`): this process closes the cluster.
    * Dask's own log lines are not printed (a closed cluster's cancelled tasks, restarted or
      lost workers): a failed run says what failed in its outcome.
    """
    import logging

    import dask
    from distributed import LocalCluster

    env = dict(dask.config.get("distributed.nanny.pre-spawn-environ", {}) or {})
    # measured (perf/bench_runs.py, 200 pairs on 2 workers): 2.9 s without it, 3.8 s with it (1.3x)
    env.pop("MALLOC_TRIM_THRESHOLD_", None)
    cluster = None
    try:
        with signals_held(), dask.config.set({"distributed.nanny.pre-spawn-environ": env}):
            cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                                   dashboard_address=None, silence_logs=logging.CRITICAL,
                                   preload=["slameval.runs.workers"])
    except BaseException as e:
        if cluster is not None:  # a signal held back while it started: closed, then the signal goes on
            cluster.close()
        if isinstance(e, (OSError, RuntimeError, TimeoutError)):
            raise SlamevalError(f"cannot start a local Dask cluster of {n_workers} workers: {e}") from None
        raise
    return cluster


# A silent peer (it accepted the connection, sends nothing) is told this long after Dask's own
# connect timeout, which ends first when no connection came: then it is "cannot reach".
_SILENCE_GRACE_S = 0.5


def check_dask_peer(address: str, timeout: float) -> None:
    """Check that a Dask scheduler answers at ``address``: distributed's ``comm.connect``, which
    connects (retrying until ``timeout`` s) and exchanges Dask's handshake, within a deadline
    of ``timeout`` + 0.5 s (distributed waits for the peer's handshake without one). Otherwise
    a SlamevalError: ``cannot reach`` (no such host, refused, no connection in time) or ``not
    a Dask scheduler`` (a peer that sends nothing, closes the connection, or answers what is
    not Dask's handshake), instead of what Dask makes of it (a wait for ever, an allocation of
    exabytes). Run on a daemon thread with its own event loop: a name lookup that hangs, or
    an event loop of the caller's, cannot hold it past the deadline."""
    import asyncio  # ~10 ms, as heavy as the optional libraries: only where Dask is used

    from distributed.comm import CommClosedError, connect

    deadline = timeout + _SILENCE_GRACE_S
    got: list[BaseException | None] = []

    async def handshake() -> None:
        comm = await asyncio.wait_for(connect(address, timeout=timeout), deadline)
        await comm.close()

    def run() -> None:
        try:
            asyncio.run(handshake())
            got.append(None)
        except BaseException as e:  # noqa: BLE001 - told below, in the caller's thread
            got.append(e)

    thread = threading.Thread(target=run, name="slameval-dask-handshake", daemon=True)
    thread.start()
    thread.join(deadline + _SILENCE_GRACE_S)
    problem = got[0] if got else TimeoutError()
    if problem is None:
        return
    if isinstance(problem, (asyncio.TimeoutError, TimeoutError)):
        raise SlamevalError(f"{address} is not a Dask scheduler: it sent nothing within {timeout:g} s")
    if isinstance(problem, CommClosedError):
        raise SlamevalError(f"{address} is not a Dask scheduler: it closed the connection")
    if isinstance(problem, OSError):  # distributed's "Timed out trying to connect", from the last attempt's error
        raise SlamevalError(f"cannot reach the Dask scheduler at {address}: {_first_cause(problem, timeout)}")
    raise SlamevalError(f"{address} is not a Dask scheduler: it answered what is not Dask's handshake "
                        f"({type(problem).__name__}: {problem})")


def _first_cause(e: BaseException, timeout: float) -> str:
    """What made the last attempt to connect fail (``connection refused``, ``name or service
    not known``): the innermost cause (or context) of distributed's error that has an OS error text."""
    reason = f"no connection within {timeout:g} s"
    cause: BaseException | None = e.__cause__
    while cause is not None:
        if isinstance(cause, OSError) and cause.strerror:
            reason = cause.strerror.lower()
        cause = cause.__cause__ or cause.__context__
    return reason
