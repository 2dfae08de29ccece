"""The life of a worker process (of the pool, of a local Dask cluster): it dies with the
coordinator however that ends, and leaves Ctrl-C to it; and the coordinator's signals held
while it starts a cluster of them (:func:`signals_held`).

* Dies with its parent: on Linux the kernel kills it (``prctl(PR_SET_PDEATHSIG, SIGKILL)``);
  elsewhere, or when that fails, a daemon thread looks every 0.2 s whether the parent is
  still the one that started it.
* Dies with a coordinator that is not its parent (a fork server's worker): a daemon thread
  waits on the coordinator's pidfd (Linux 5.3+), else looks every 0.2 s.
* Ctrl-C at the terminal reaches the whole process group: the workers ignore it, the
  coordinator stops them (instead of a KeyboardInterrupt traceback from each)."""

from __future__ import annotations

import ctypes
import os
import select
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
_WATCH_S = 0.2  # how often the portable fallback looks at the parent


def pool_worker_start(coordinator: int) -> None:
    """The initializer of every pool worker: Ctrl-C is left to the coordinator (which stops
    its workers; a worker interrupted while it waits for work would print a traceback),
    SIGTERM and SIGHUP end it the default way, and it dies with its parent
    (:func:`die_with_parent`)."""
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
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _watch(still: Callable[[], bool]) -> None:
    """A daemon thread that ends this process once ``still()`` is false (looked at every 0.2 s)."""

    def run() -> None:
        while still():
            time.sleep(_WATCH_S)
        os._exit(1)

    threading.Thread(target=run, name="slameval-parent-watch", daemon=True).start()


def _watch_process(pid: int) -> None:
    """End this process when process ``pid`` ends: its pidfd becomes readable then (also while
    it is a zombie not yet reaped); without pidfds, :func:`_alive` every 0.2 s."""
    try:
        fd = os.pidfd_open(pid)  # Linux 5.3+
    except (AttributeError, OSError):
        _watch(lambda: _alive(pid))
        return

    def run() -> None:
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


def dask_setup(worker) -> None:
    """Run by each worker of :func:`~slameval.runs.dask_cluster.local_cluster` as it starts
    (this module is its Dask preload): Ctrl-C at the terminal, which reaches the whole process
    group, is left to the coordinator, instead of a KeyboardInterrupt traceback from every worker. (A worker still
    importing Dask when the Ctrl-C comes has not got here yet.)"""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@contextmanager
def signals_held() -> Iterator[None]:
    """In the coordinator, while it starts worker processes: SIGINT, SIGTERM and SIGHUP held
    back (their Python handlers, in the main thread), then the first one that came raised as
    its handler does: a cluster interrupted half started would not be closed (its processes
    die, but the semaphores of its queues are left to multiprocessing's resource tracker,
    which complains on stderr)."""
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
