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
import re
import sys
import time
import warnings
from collections import OrderedDict
from collections.abc import Callable, Generator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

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


# --------------------------------------------------------------------------------------
# the worker side

_CACHE: OrderedDict = OrderedDict()
_CACHE_SIZE = 16


def _read(path: str, fmt: str | None, times: str | None, duplicates: str, ignore_covariances: bool, cache: bool):
    """(trajectory, sha256, warnings) of an input read with the reading options
    (``duplicates``, ``ignore_covariances``); references are kept per worker."""
    from slameval.formats import file_sha256, read_trajectory

    st = os.stat(path)
    key = (path, fmt, times, duplicates, ignore_covariances, st.st_mtime_ns, st.st_size)
    if cache and key in _CACHE:
        _CACHE.move_to_end(key)
        return _CACHE[key]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        traj = read_trajectory(path, fmt, times=times, duplicates=duplicates, ignore_covariances=ignore_covariances)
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
        ref, ref_sha, ref_warn = _read(task.ref, task.ref_format, task.ref_times, task.ref_duplicates,
                                       task.ref_ignore_covariances, True)
        est, est_sha, est_warn = _read(task.est, task.est_format, task.est_times, task.est_duplicates,
                                       task.est_ignore_covariances, False)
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
                values, errs, steps = evaluate(spec, ref, est, task.sync)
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


def iter_pool(chunks: list[list[Task]], jobs: int) -> Generator[list[Outcome], None, None]:
    """The outcomes of ``chunks`` as they come, from a pool of ``jobs`` worker processes
    (inline for one job or one chunk). The workers die with this process however it ends
    (:func:`pool_worker_start`), and are stopped at once when the iteration stops early (an
    exception, Ctrl-C, SIGTERM, the generator closed). The pool's processes are children of
    the thread that iterates first: iterate it from one thread."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    if jobs <= 1 or len(chunks) <= 1:
        for c in chunks:
            yield evaluate_chunk(c)
        return
    before = set(multiprocessing.active_children())
    with ProcessPoolExecutor(max_workers=min(jobs, len(chunks)), mp_context=_pool_context(),
                             initializer=pool_worker_start, initargs=(os.getpid(),)) as ex:
        futures = {ex.submit(evaluate_chunk, c): c for c in chunks}
        try:
            for fut in as_completed(futures):
                try:
                    yield fut.result()
                except Exception as e:  # noqa: BLE001 - a worker died: its runs failed, not the others
                    yield _chunk_failed(futures[fut], f"worker failed: {type(e).__name__}: {e}")
        except BaseException:
            _stop_pool(ex, before)
            raise


def _stop_pool(ex, before: set) -> None:
    """Stop a pool now: its queued chunks cancelled, its workers killed (they only read and
    compute: nothing of theirs needs cleaning up), instead of waiting for the chunks they run.
    The workers are the processes this one started since the pool was made and that still
    run (``multiprocessing.active_children()`` then, less ``before``: the public way; the
    executor's own list is private). (Its futures are left to the executor to cancel: one
    cancelled here while it sees its workers die is an InvalidStateError traceback from its
    thread in Python 3.11.)"""
    import multiprocessing

    ex.shutdown(wait=False, cancel_futures=True)
    for proc in set(multiprocessing.active_children()) - before:
        try:
            proc.kill()
        except (OSError, ValueError, AttributeError):  # already gone, or closed
            pass


# --------------------------------------------------------------------------------------
# worker processes die with the coordinator

PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
_WATCH_S = 0.2  # how often the portable fallback looks at the parent


def pool_worker_start(coordinator: int) -> None:
    """The initializer of every pool worker: Ctrl-C is left to the coordinator (which stops
    its workers; a worker interrupted while it waits for work would print a traceback),
    SIGTERM and SIGHUP end it the default way, and it dies with its parent
    (:func:`die_with_parent`)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for name in ("SIGTERM", "SIGHUP"):
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), signal.SIG_DFL)
    die_with_parent(coordinator)


def die_with_parent(coordinator: int | None = None) -> None:
    """Make this process die with its parent, and with ``coordinator`` (the process that
    made the pool) when that is not its parent, whatever it is doing then.

    * The parent: on Linux the kernel kills it (``prctl(PR_SET_PDEATHSIG, SIGKILL)``);
      elsewhere, or when that fails, a daemon thread looks every 0.2 s whether the parent is
      still the one that started it.
    * A coordinator that is not the parent (a fork server's worker: the fork server lives as
      long as its workers hold the coordinator's pipe, so it never dies first): a daemon
      thread waits for the coordinator's end (on a pidfd, at once, where there is one; else
      looking every 0.2 s).
    * One that is already gone (it died before this ran) ends this process at once."""
    parent = os.getppid()
    if not _kernel_kills_orphan():
        _watch(lambda: os.getppid() == parent)
    if coordinator is not None and coordinator != parent:
        _watch_process(coordinator)
    if os.getppid() != parent or (coordinator is not None and not _alive(coordinator)):
        os._exit(1)


def _kernel_kills_orphan() -> bool:
    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes
        import signal

        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _watch(still: Callable[[], bool]) -> None:
    """A daemon thread that ends this process once ``still()`` is false (looked at every 0.2 s)."""
    import threading

    def run() -> None:
        while still():
            time.sleep(_WATCH_S)
        os._exit(1)

    threading.Thread(target=run, name="slameval-parent-watch", daemon=True).start()


def _watch_process(pid: int) -> None:
    """End this process when process ``pid`` ends: its pidfd becomes readable then (also while
    it is a zombie not yet reaped); without pidfds, :func:`_alive` every 0.2 s."""
    import threading

    try:
        fd = os.pidfd_open(pid)  # Linux 5.3+
    except (AttributeError, OSError):
        _watch(lambda: _alive(pid))
        return

    def run() -> None:
        import select

        select.select([fd], [], [])
        os._exit(1)

    threading.Thread(target=run, name="slameval-coordinator-watch", daemon=True).start()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # another user's: it exists
        return True
    return True


def iter_dask(chunks: list[list[Task]], scheduler: str, timeout: float = 15.0) -> Generator[list[Outcome], None, None]:
    """Run the chunks on the Dask cluster at ``scheduler`` (tcp://HOST:PORT or HOST:PORT, or
    ``local`` / ``local:N`` for a LocalCluster of N worker processes on this machine; see
    :func:`check_scheduler`). A TCP address is first checked to be a Dask scheduler
    (:func:`probe_scheduler`), within ``timeout`` seconds."""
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
                probe_scheduler(*where, address=scheduler, timeout=timeout)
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
                        yield _chunk_failed(chunks[index[fut.key]], f"Dask task failed: {type(e).__name__}: {e}")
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
                        yield _chunk_failed(chunks[index[fut.key]], lost)
                        fut.release()
                    pending = set()
    finally:
        if cluster is not None:
            cluster.close()
            # its workers' queues freed now, even when an exception (whose traceback holds this
            # frame) ends the process: each unlinks its semaphores (else multiprocessing's
            # resource tracker removes them after this process and says so on stderr)
            cluster = client = futures = None
            import gc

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


def probe_scheduler(host: str, port: int, *, address: str, timeout: float) -> None:
    """Check within ``timeout`` seconds that a Dask scheduler listens at ``host:port``: it
    accepts a connection and sends its handshake at once (before reading anything), one small
    message of Dask's TCP framing. Otherwise a SlamevalError: ``cannot reach`` (no such host,
    refused, no connection in time) or ``not a Dask scheduler`` (an HTTP server, garbage,
    silence, a closed connection), instead of what Dask makes of it (a wait past its
    timeout, an allocation of exabytes)."""
    import socket

    deadline = time.monotonic() + timeout
    sock = None
    reason = f"no connection within {timeout:g} s"
    for family, kind, proto, _, sockaddr in _resolve(host, port, address, deadline):
        s = socket.socket(family, kind, proto)
        try:
            s.settimeout(max(deadline - time.monotonic(), 1e-3))
            s.connect(sockaddr)
        except TimeoutError:
            s.close()
            break
        except OSError as e:
            s.close()
            reason = (e.strerror or str(e)).lower()
            continue
        sock = s
        break
    if sock is None:
        raise SlamevalError(f"cannot reach the Dask scheduler at {address}: {reason}")
    with sock:
        try:
            sock.sendall(_HANDSHAKE)  # as Dask's client does: a server of another protocol answers it at once
        except OSError:
            pass  # what it sends (or not) tells
        problem = _handshake_problem(sock, deadline, timeout)
    if problem:
        raise SlamevalError(f"{address} is not a Dask scheduler: {problem}")


def _resolve(host: str, port: int, address: str, deadline: float) -> list:
    """getaddrinfo of ``host`` by ``deadline`` (it cannot time out itself: it runs on a daemon thread)."""
    import socket
    import threading

    got: list = []

    def run() -> None:
        try:
            got.append(socket.getaddrinfo(host, port, type=socket.SOCK_STREAM))
        except (OSError, UnicodeError) as e:
            got.append(e)

    t = threading.Thread(target=run, name="slameval-resolve", daemon=True)
    t.start()
    t.join(max(deadline - time.monotonic(), 0))
    if not got:
        raise SlamevalError(f"cannot reach the Dask scheduler at {address}: the name {host} did not resolve in time")
    if isinstance(got[0], BaseException):
        e = got[0]
        raise SlamevalError(f"cannot reach the Dask scheduler at {address}: cannot resolve {host}: "
                            f"{getattr(e, 'strerror', None) or e}")
    return got[0]


_HANDSHAKE_MAX = 1 << 16  # a scheduler's handshake is ~60 bytes


def _dask_message(fields: dict[str, object]) -> bytes:
    """``fields`` (str keys; None, small int and tuple-of-small-int values) as one message of
    Dask's TCP framing: its length, one frame (count, length) and the frame, a msgpack map."""
    import struct

    def packed(v: object) -> bytes:
        if v is None:
            return b"\xc0"
        if isinstance(v, int) and 0 <= v < 128:
            return bytes([v])
        if isinstance(v, tuple) and len(v) < 16:
            return bytes([0x90 | len(v)]) + b"".join(packed(x) for x in v)
        raise ValueError(v)

    frame = bytes([0x80 | len(fields)]) + b"".join(
        bytes([0xA0 | len(k)]) + k.encode() + packed(v) for k, v in fields.items())
    body = struct.pack("QQ", 1, len(frame)) + frame
    return struct.pack("Q", len(body)) + body


# what Dask's client sends first (distributed.comm.core.Comm.handshake_info)
_HANDSHAKE = _dask_message({"compression": None, "python": tuple(sys.version_info[:3]), "pickle-protocol": 5})


def _handshake_problem(sock, deadline: float, timeout: float) -> str | None:
    """What is wrong with what the peer sent first, None when it is a Dask handshake: the
    8-byte length of the message, then the number of frames, their lengths and the frames,
    the first one a msgpack map (``{"compression": ..., "python": ..., "pickle-protocol": ...}``)."""
    import struct

    head, late = _recv(sock, 8, deadline)
    if not head:
        return f"it sent nothing within {timeout:g} s" if late else "it closed the connection"
    if len(head) < 8:
        return f"it sent {_shown(head)}, then " + ("nothing more" if late else "closed the connection")
    (n,) = struct.unpack("Q", head)
    if not 16 < n <= _HANDSHAKE_MAX:
        return f"it answered {_shown(head + _recv(sock, 56, min(deadline, time.monotonic() + 0.2))[0])}"
    body, _ = _recv(sock, n, deadline)
    if len(body) < n:
        return f"its first message was cut short ({_shown(head + body)})"
    first = b""
    try:
        (nframes,) = struct.unpack_from("Q", body)
        if 0 < nframes <= 64:
            lengths = struct.unpack_from(f"{nframes}Q", body, 8)
            if 8 + 8 * nframes + sum(lengths) == n:
                first = body[8 + 8 * nframes:][: lengths[0]]
    except struct.error:
        pass
    if not first or not (0x80 <= first[0] <= 0x8F or first[0] in (0xDE, 0xDF)):  # a msgpack map
        return f"it answered {_shown(head + body)}"
    return None


def _recv(sock, n: int, deadline: float) -> tuple[bytes, bool]:
    """Up to ``n`` bytes, fewer when the peer closes (or resets) the connection or
    ``deadline`` comes first; and whether it came (the peer was still silent then)."""
    out = b""
    while len(out) < n:
        left = deadline - time.monotonic()
        if left <= 0:
            return out, True
        sock.settimeout(left)
        try:
            got = sock.recv(n - len(out))
        except TimeoutError:
            return out, True
        except OSError:
            return out, False
        if not got:
            return out, False
        out += got
    return out, False


def _shown(data: bytes) -> str:
    """The start of what a peer sent, as text when it is text (``HTTP/1.1 400 Bad Request``)."""
    line = data.split(b"\n", 1)[0].strip()
    if line and all(32 <= b < 127 for b in line):
        return repr(line[:60].decode("ascii"))
    return f"bytes that are not Dask's handshake ({data[:16].hex(' ')}{' ...' if len(data) > 16 else ''})"


def local_cluster(n_workers: int):
    """A Dask LocalCluster of ``n_workers`` single-threaded worker processes on loopback.

    * Without Dask's default MALLOC_TRIM_THRESHOLD_=65536 for workers: with it glibc maps and
      unmaps every array above 128 KiB, which makes the metrics ~1.5 times slower.
    * Its processes die with this one (Dask's nanny holds a pipe they watch) and leave Ctrl-C
      to it (:func:`dask_setup`): this process closes the cluster.
    * Dask's own log lines are not printed (a closed cluster's cancelled tasks, restarted or
      lost workers): a failed run says what failed in its outcome.
    """
    import logging

    import dask
    from distributed import LocalCluster

    env = dict(dask.config.get("distributed.nanny.pre-spawn-environ", {}) or {})
    env.pop("MALLOC_TRIM_THRESHOLD_", None)
    cluster = None
    try:
        with _signals_held(), dask.config.set({"distributed.nanny.pre-spawn-environ": env}):
            cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                                   dashboard_address=None, silence_logs=logging.CRITICAL, preload=[__name__])
    except BaseException as e:
        if cluster is not None:  # a signal held back while it started: closed, then the signal goes on
            cluster.close()
        if isinstance(e, (OSError, RuntimeError, TimeoutError)):
            raise SlamevalError(f"cannot start a local Dask cluster of {n_workers} workers: {e}") from None
        raise
    return cluster


@contextmanager
def _signals_held():
    """SIGINT, SIGTERM and SIGHUP held back meanwhile (their Python handlers, in the main
    thread), then the first one that came raised as its handler does: a cluster interrupted
    half started would not be closed (its processes die, but the semaphores of its queues are
    left to multiprocessing's resource tracker, which complains on stderr)."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    came: list[int] = []
    saved = {}
    for name in ("SIGINT", "SIGTERM", "SIGHUP"):
        signum = getattr(signal, name, None)
        if signum is not None and callable(signal.getsignal(signum)):  # SIG_DFL and SIG_IGN stay as they are
            saved[signum] = signal.signal(signum, lambda n, _frame: came.append(n))
    try:
        yield
    finally:
        for signum, handler in saved.items():
            signal.signal(signum, handler)
        if came:
            signal.raise_signal(came[0])  # its handler raises (KeyboardInterrupt...) here


def dask_setup(worker) -> None:
    """Run by each worker of :func:`local_cluster` as it starts (this module is its Dask
    preload): Ctrl-C at the terminal, which reaches the whole process group, is left to the
    coordinator, instead of a KeyboardInterrupt traceback from every worker. (A worker still
    importing Dask when the Ctrl-C comes has not got here yet.)"""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _chunk_failed(chunk: list[Task], message: str) -> list[Outcome]:
    return [Outcome(t.algorithm, t.sequence, t.trial, s.name, s.kind, s.options, "failed", message,
                    ref=t.ref, est=t.est, sync=t.sync, read=read_options(t)) for t in chunk for s in t.metrics]


def read_options(task: Task) -> dict:
    """How the inputs were read (format, times file, duplicates, covariances): part of a
    result's identity. The keys of the history's first entries stay as they were
    (``ref_drop_duplicates``: duplicates first); ``ref_duplicates`` ("last") and
    ``ref_ignore_covariances`` (true), and their ``est_`` twins, are added only when set, so
    that an unchanged config keeps the identity it had."""
    out: dict = {"ref_format": task.ref_format, "est_format": task.est_format, "ref_times": task.ref_times,
                 "est_times": task.est_times}
    for role, duplicates, ignore in (("ref", task.ref_duplicates, task.ref_ignore_covariances),
                                     ("est", task.est_duplicates, task.est_ignore_covariances)):
        out[f"{role}_drop_duplicates"] = duplicates == "first"
        if duplicates not in ("keep", "first"):
            out[f"{role}_duplicates"] = duplicates
        if ignore:
            out[f"{role}_ignore_covariances"] = True
    return out


def execute(config: BenchConfig, jobs: int | None = None, scheduler: str | None = None,
            on_outcomes: Callable[[list[Outcome]], object] | None = None,
            progress: bool = True, scheduler_timeout: float = 15.0) -> list[Outcome]:
    """Every run of ``config``; ``on_outcomes`` sees each batch as it arrives (the history
    writes them there). Outcomes are returned in the config's task order. ``scheduler`` and
    ``scheduler_timeout`` are checked first (:func:`check_scheduler`, :func:`check_timeout`)."""
    from slameval.output.progress import Progress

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
    consistency: dict | None = None  # the ANEES over the trials (runs/consistency.py)

    def to_dict(self) -> dict:
        out = {"algorithm": self.algorithm, "sequence": self.sequence, "metric": self.metric, "kind": self.kind,
               "n_trials": self.n_trials, "n_ok": self.n_ok, "n_failed": self.n_trials - self.n_ok,
               "trials": self.trials, "pooled": self.pooled, "failures": self.failures}
        if self.consistency is not None:
            out["consistency"] = self.consistency
        return out


def trial_stats(values: list[float]) -> dict:
    a = np.asarray(values, dtype=np.float64)
    return {"mean": float(a.mean()), "median": float(np.median(a)), "min": float(a.min()),
            "max": float(a.max()), "std": float(a.std()), "n": int(a.size)}


def summarize(outcomes: list[Outcome]) -> list[Summary]:
    from slameval.core.stats import error_stats
    from slameval.runs.consistency import trial_consistency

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
        consistency = trial_consistency([o.nees_steps for o in ok])
        out.append(Summary(alg, seq, metric, group[0].kind, len(group), len(ok), trials, pooled, failures, consistency))
    return out
