"""A tiny progress bar on stderr for work that takes more than about a second.

It draws only when its stream is a terminal and progress is not silenced (``--quiet``), and
only once ``delay`` seconds have passed, so quick work prints nothing. It redraws at most ten
times a second and clears its line when done, leaving stderr as it was::

    with Progress(total=len(lines), label="reading gt.txt") as bar:
        for chunk in chunks:
            ...
            bar.update(len(chunk))

    for path in progress.iterate(paths, label="estimates"):
        ...

No dependency; not thread-safe (one bar at a time, from one thread).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Iterable, Iterator, Sized
from typing import IO, Any, TypeVar

from slameval.output.markup import plain_text
from slameval.process_state import STATE

T = TypeVar("T")


def set_quiet(quiet: bool = True) -> None:
    """Silence (or allow again) every progress bar of this process, for ``--quiet``."""
    STATE.quiet = bool(quiet)


def is_quiet() -> bool:
    return STATE.quiet


class Progress:
    """``Progress(total, label, enabled)``: ``update(n)`` adds done work, ``set(done)`` sets
    it, ``close()`` (or leaving the ``with`` block) clears the line. ``total`` None draws a
    count instead of a bar. ``enabled`` False (e.g. ``not args.quiet``) silences it."""

    def __init__(
        self,
        total: float | None = None,
        label: str = "",
        enabled: bool = True,
        *,
        stream: IO[str] | None = None,
        delay: float = 1.0,
        interval: float = 0.1,
    ) -> None:
        self.total = total
        self.label = plain_text(label)  # a file name in it: no ESC reaches the terminal
        self.done = 0.0
        self.stream = sys.stderr if stream is None else stream
        self.delay = delay
        self.interval = interval
        self.start = time.monotonic()
        self._last_draw = -1.0
        self._drawn = False
        self._closed = False
        self.active = bool(enabled) and not STATE.quiet and _isatty(self.stream)

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def update(self, n: float = 1) -> None:
        self.set(self.done + n)

    def set(self, done: float, label: str | None = None) -> None:
        self.done = done
        if label is not None:
            self.label = plain_text(label)
        if not self.active or self._closed:
            return
        now = time.monotonic()
        if now - self.start < self.delay or now - self._last_draw < self.interval:
            return
        self._last_draw = now
        self._draw(now)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self._drawn:
            self.stream.write("\r\x1b[K")
            self.stream.flush()

    def line(self, now: float | None = None) -> str:
        """The text drawn (without the carriage return), fitted to the terminal width."""
        elapsed = (time.monotonic() if now is None else now) - self.start
        import shutil  # only once a bar is drawn: it imports bz2 and lzma (~2 ms)

        width = shutil.get_terminal_size((80, 24)).columns - 1
        tail = f" {elapsed:5.1f} s"
        if self.total:
            frac = min(max(self.done / self.total, 0.0), 1.0)
            tail = f" {100 * frac:3.0f}%" + tail
            room = width - len(self.label) - len(tail) - 4
            bar_w = max(min(room, 40), 0)
            filled = int(round(frac * bar_w))
            bar = f" [{'#' * filled}{'.' * (bar_w - filled)}]" if bar_w >= 5 else ""
        else:
            bar = f" {self.done:g}"
        return (self.label + bar + tail)[:width]

    def _draw(self, now: float) -> None:
        self.stream.write("\r" + self.line(now) + "\x1b[K")
        self.stream.flush()
        self._drawn = True


def iterate(
    items: Iterable[T], label: str = "", enabled: bool = True, total: int | None = None, **kwargs: Any
) -> Iterator[T]:
    """Yield ``items``, advancing a :class:`Progress` by one each (``total`` defaults to len)."""
    if total is None and isinstance(items, Sized):
        total = len(items)
    with Progress(total, label, enabled, **kwargs) as bar:
        for item in items:
            yield item
            bar.update(1)


def _isatty(stream: IO[str]) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False
