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

Only the standard library is imported here: the command line reaches this before numpy.
"""

from __future__ import annotations

import os
import sys
from collections import OrderedDict
from contextlib import suppress
from dataclasses import dataclass, field
from typing import IO, Any


@dataclass
class SpooledStreams:
    """``paths``: a stream's path as given -> the path of the file holding its bytes; ``files``:
    those temporary files, open (an unnamed one lives as long as its descriptor)."""

    paths: dict[str, str] = field(default_factory=dict)
    files: list[IO[bytes]] = field(default_factory=list)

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


@dataclass
class TemporaryFiles:
    """``anonymous``: whether an atomic write can make its file unnamed (``O_TMPFILE``, then
    linked into place); off once that failed here. ``swept``: the (folder, prefix) whose
    leftover temporary files of killed processes this one removed already."""

    anonymous: bool = hasattr(os, "O_TMPFILE") and sys.platform.startswith("linux")
    swept: set[tuple[str, str]] = field(default_factory=set)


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


@dataclass
class ProcessState:
    quiet: bool = False
    spooled: SpooledStreams = field(default_factory=SpooledStreams)
    temporary: TemporaryFiles = field(default_factory=TemporaryFiles)
    references: LastUsed = field(default_factory=lambda: LastUsed(16))
    yaml_loader: type | None = None


STATE = ProcessState()
