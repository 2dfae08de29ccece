"""Running chunks of tasks in a pool of worker processes on this machine (or inline), the
workers stopped at once when the iteration stops early."""

from __future__ import annotations

import multiprocessing
import os
import sys
import threading
from collections.abc import Generator
from concurrent.futures import ProcessPoolExecutor, as_completed

from slameval.runs.evaluation import evaluate_chunk
from slameval.runs.outcome import Outcome, failed_outcomes
from slameval.runs.plan import Task
from slameval.runs.workers import pool_worker_start


def _pool_context():
    # fork starts fastest, but is safe only while this process runs no other thread; else a
    # fork server (started once, thread-free, with slameval already imported)
    methods = multiprocessing.get_all_start_methods()
    if sys.platform.startswith("linux") and "fork" in methods and threading.active_count() == 1:
        return multiprocessing.get_context("fork")
    if "forkserver" in methods:
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(["slameval.runs.pool"])
        return ctx
    return multiprocessing.get_context("spawn")


def iter_pool(chunks: list[list[Task]], jobs: int) -> Generator[list[Outcome], None, None]:
    """The outcomes of ``chunks`` as they come, from a pool of ``jobs`` worker processes
    (inline for one job or one chunk). The workers die with this process however it ends
    (:func:`pool_worker_start`), and are stopped at once when the iteration stops early (an
    exception, Ctrl-C, SIGTERM, the generator closed). The pool's processes are children of
    the thread that iterates first: iterate it from one thread."""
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
                    yield failed_outcomes(futures[fut], f"worker failed: {type(e).__name__}: {e}")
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
    ex.shutdown(wait=False, cancel_futures=True)
    for proc in set(multiprocessing.active_children()) - before:
        try:
            proc.kill()
        except (OSError, ValueError, AttributeError):  # already gone, or closed
            pass

