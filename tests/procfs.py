"""What /proc tells of processes (Linux): their status fields, whether they run, whether
slameval's signal handlers are in place, their descendants; and a polling wait. Shared by
tests/test_processes.py and perf/soak.py (which puts this folder on its path); not part of
the package."""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Callable


def status(pid: int) -> dict[str, str]:
    """The fields of /proc/PID/status ({} for a process that is gone)."""
    try:
        with open(f"/proc/{pid}/status") as f:
            return dict(line.rstrip("\n").split(":\t", 1) for line in f if ":\t" in line)
    except OSError:
        return {}


def alive(pid: int) -> bool:
    """Running (a zombie, dead but not yet reaped, is not)."""
    return status(pid).get("State", "Z")[:1] not in ("Z", "X", "")


def handles_signals(pid: int) -> bool:
    """slameval's handlers are in place: SIGTERM is caught (Python alone catches only SIGINT)."""
    caught = status(pid).get("SigCgt")
    return caught is not None and bool(int(caught, 16) & (1 << (signal.SIGTERM - 1)))


def descendants(pid: int) -> list[int]:
    """The processes below ``pid`` (children, theirs, ...), from every process's PPid."""
    parents: dict[int, list[int]] = {}
    for name in os.listdir("/proc"):
        if name.isdigit():
            ppid = status(int(name)).get("PPid")
            if ppid is not None:
                parents.setdefault(int(ppid), []).append(int(name))
    out: list[int] = []
    todo = [pid]
    while todo:
        kids = parents.get(todo.pop(), [])
        out += kids
        todo += kids
    return out


def wait_for(predicate: Callable[[], bool], timeout: float, every: float = 0.002) -> bool:
    """Whether ``predicate()`` became true within ``timeout`` seconds, asked every ``every``."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(every)
    return predicate()
