"""Process-level start-up settings of the command line: what the console script sets for its
own process before a command runs (never the library on its own): one OpenBLAS thread, no
cyclic garbage collector, malloc's thresholds; and its immediate exit."""

from __future__ import annotations

import gc
import os
import sys
from typing import NoReturn


def settle_process() -> None:
    """Before numpy is imported (``import slameval`` is lazy):

    OpenBLAS gets one thread unless the user chose otherwise: the threads it starts when numpy
    is imported spin for ~0.1 s waiting for work, taking a core from the file parse, and no
    command does matrix work large enough to gain from them.

    The cyclic garbage collector is off: in a short command it would only re-scan the
    objects of numpy's and our imports again and again (~6 ms of a 0.1 s run); arrays are
    freed by reference counting. ``bench``, which runs long, turns it back on.

    malloc keeps freed memory for reuse (:func:`keep_freed_memory`)."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    gc.disable()
    keep_freed_memory()


def exit_now(status: int) -> NoReturn:
    """Flush the output and exit at once with ``status``: the interpreter's teardown (freeing
    every module and array, ~15 ms) is skipped; commands close their files, pools and
    databases themselves before they return. A full disk under ``> file`` makes the output
    incomplete: exit 2 with a line saying so."""
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        pass
    except OSError as e:
        print(f"slameval: error: cannot write the output: {e.strerror}", file=sys.stderr)
        status = 2
    try:
        sys.stderr.flush()
    except OSError:
        pass
    os._exit(status)

_malloc_tuned = False


def keep_freed_memory() -> None:
    """Ask glibc's malloc to keep freed memory for reuse (trim threshold 64 MB, mmap threshold
    32 MB) instead of returning it to the system after every chunk, which makes every chunk's
    temporaries page-fault anew (a fifth of the parse time; more in virtual machines). Once per
    process; elsewhere than glibc it does nothing. A process-wide setting, so the command line
    makes it (for its own process), never the library on its own."""
    global _malloc_tuned
    if _malloc_tuned or not sys.platform.startswith("linux"):
        return
    _malloc_tuned = True
    try:
        import ctypes

        mallopt = ctypes.CDLL(None).mallopt
        mallopt(-1, 64 << 20)  # M_TRIM_THRESHOLD
        mallopt(-3, 32 << 20)  # M_MMAP_THRESHOLD
    except (OSError, AttributeError):
        pass
