"""Process-level start-up settings of the command line: what it sets for its own process
before a command runs (never the library on its own), such as malloc's thresholds."""

from __future__ import annotations

import sys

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
