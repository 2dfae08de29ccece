"""What this process keeps from one piece of work to the next: all of it is here, in
:data:`STATE`, so that none hides in a module's globals.

* ``quiet``: progress bars silenced (``--quiet``; :func:`slameval.output.progress.set_quiet`).
* ``spooled``: the streams read so far (a pipe, ``-``) and the temporary files holding their
  bytes (:mod:`slameval.formats.text.source`): a stream can be read only once, so its path
  stands for what it gave until :meth:`SpooledStreams.remove` (at the end of a command, and at
  exit).
* ``temporary``: how atomic writes make their temporary files here, and the folders whose
  leftovers were swept already (:mod:`slameval.formats.output_paths`).
* ``references``: the references a bench worker has read, for its next tasks
  (:mod:`slameval.runs.read_cache`).
* ``yaml_loader``: the bounded YAML loader class, made at the first YAML document
  (:mod:`slameval.runs.document`).

Only the standard library is imported here: the command line reaches this before numpy. The
holders are plain classes, not dataclasses: mutable state that is never compared, copied or
printed, which every command would otherwise pay ~1 ms of class building for at start-up.
"""

from __future__ import annotations

import os
import sys
from collections import OrderedDict
from contextlib import suppress
from typing import IO, Any


class SpooledStreams:
    """``paths``: a stream's path as given -> the path of the file holding its bytes; ``files``:
    those temporary files, open (an unnamed one lives as long as its descriptor)."""

    def __init__(self) -> None:
        self.paths: dict[str, str] = {}
        self.files: list[IO[bytes]] = []

    def remove(self) -> None:
        """Close and remove the temporary files (a later read of the same stream would find
        it read already)."""
        for tmp in self.files:
            tmp.close()
            if isinstance(tmp.name, str):  # a named one (an unnamed one's name is its descriptor)
                with suppress(FileNotFoundError):
                    os.unlink(tmp.name)
        self.files.clear()
        self.paths.clear()


class TemporaryFiles:
    """``anonymous``: whether an atomic write can make its file unnamed (``O_TMPFILE``, then
    linked into place); off once that failed here. ``swept``: the (folder, prefix) whose
    leftover temporary files of killed processes this one removed already."""

    def __init__(self) -> None:
        self.anonymous = hasattr(os, "O_TMPFILE") and sys.platform.startswith("linux")
        self.swept: set[tuple[str, str]] = set()


class LastUsed:
    """At most ``size`` values by key, the least recently used one dropped first."""

    def __init__(self, size: int) -> None:
        self.size = size
        self._entries: OrderedDict[Any, Any] = OrderedDict()

    def get(self, key: Any) -> Any:
        """The value of ``key`` (now the most recently used), None when there is none."""
        value = self._entries.get(key)
        if value is not None:
            self._entries.move_to_end(key)
        return value

    def put(self, key: Any, value: Any) -> None:
        self._entries[key] = value
        while len(self._entries) > self.size:
            self._entries.popitem(last=False)


class ProcessState:
    """The state the module docstring lists, one attribute each."""

    def __init__(self) -> None:
        self.quiet = False
        self.spooled = SpooledStreams()
        self.temporary = TemporaryFiles()
        self.references = LastUsed(16)
        self.yaml_loader: type | None = None


STATE = ProcessState()
