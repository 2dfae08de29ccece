"""Reading a run's inputs, with the last references read kept for the next runs: a worker
runs many tasks of one reference (:func:`~slameval.runs.coordinator.chunked` groups them so),
which is then parsed once per worker."""

from __future__ import annotations

import hashlib
import os
import warnings

from slameval.core.trajectory import Trajectory
from slameval.formats import file_sha256, read_trajectory
from slameval.process_state import LastUsed

Read = tuple[Trajectory, str, list[str]]  # (trajectory, sha256 of the file [and its times file], warnings)


def read_input(path: str, fmt: str | None, times: str | None, duplicates: str, ignore_covariances: bool) -> Read:
    """(trajectory, sha256, warnings) of an input read with the reading options (``duplicates``,
    ``ignore_covariances``); with a times file the sha256 is that of both files' sha256s."""
    os.stat(path)  # a missing file is FileNotFoundError: the run fails with "file not found: PATH"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        traj = read_trajectory(path, fmt, times=times, duplicates=duplicates, ignore_covariances=ignore_covariances)
    sha = file_sha256(path)
    if times:
        sha = hashlib.sha256((sha + file_sha256(times)).encode()).hexdigest()
    return traj, sha, [str(w.message) for w in caught]


def read_kept(kept: LastUsed, path: str, fmt: str | None, times: str | None, duplicates: str,
              ignore_covariances: bool) -> Read:
    """What :func:`read_input` gives, from ``kept`` when this file was read with these options
    already and has not changed since (the same mtime and size); else read, and kept."""
    st = os.stat(path)
    key = (path, fmt, times, duplicates, ignore_covariances, st.st_mtime_ns, st.st_size)
    entry: Read | None = kept.get(key)
    if entry is None:
        entry = read_input(path, fmt, times, duplicates, ignore_covariances)
        kept.put(key, entry)
    return entry
