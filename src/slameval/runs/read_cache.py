"""Reading a run's inputs, with the last references read kept for the next runs: a worker
runs many tasks of one reference (:func:`~slameval.runs.coordinator.chunked` groups them so),
which is then parsed once per worker."""

from __future__ import annotations

import hashlib
import os
import warnings

from slameval.core.trajectory import Trajectory
from slameval.formats import file_sha256, read_trajectory
from slameval.formats.options import ReadOptions
from slameval.process_state import LastUsed

Read = tuple[Trajectory, str, list[str]]  # (trajectory, sha256 of the file [and its times file], warnings)


def read_input(path: str, read: ReadOptions) -> Read:
    """(trajectory, sha256, warnings) of an input read with the reading options ``read``; with
    a times file the sha256 is that of both files' sha256s."""
    os.stat(path)  # a missing file is FileNotFoundError: the run fails with "file not found: PATH"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        traj = read_trajectory(path, read)
    sha = file_sha256(path)
    if read.times:
        sha = hashlib.sha256((sha + file_sha256(read.times)).encode()).hexdigest()
    return traj, sha, [str(w.message) for w in caught]


def read_kept(kept: LastUsed, path: str, read: ReadOptions) -> Read:
    """What :func:`read_input` gives, from ``kept`` when this file was read with these options
    already and has not changed since (the same mtime and size); else read, and kept."""
    st = os.stat(path)
    key = (path, read, st.st_mtime_ns, st.st_size)
    entry: Read | None = kept.get(key)
    if entry is None:
        entry = read_input(path, read)
        kept.put(key, entry)
    return entry
