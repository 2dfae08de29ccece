"""Trajectory files: reading with format detection, and writing.

``read_trajectory(path)`` detects TUM, KITTI and EuRoC from the extension and the content;
``fmt=`` overrides the detection.
"""

from __future__ import annotations

import os

from ..errors import SlamevalError
from ..trajectory import Trajectory
from .euroc import read_euroc, write_euroc
from .kitti import read_kitti, write_kitti
from .text import read_bytes, scan_head
from .tum import read_tum, write_tum

TEXT_FORMATS = ("tum", "kitti", "euroc")


def detect_format(path: str) -> str:
    """'tum', 'kitti' or 'euroc' from the extension and the first lines of the file."""
    ext = os.path.splitext(path)[1].lower()
    head = scan_head(read_bytes(path))
    if head.first_data is None:
        raise SlamevalError("no data rows (empty or comments only)", path)
    sep = b"," if b"," in head.first_data else None
    tokens = [t for t in head.first_data.split(sep) if t.strip()]
    n = len(tokens)
    header = head.header.lower()
    if n == 12:
        return "kitti"
    if "q_rs_w" in header or ("qw" in header and header.find("qw") < header.find("qx")):
        return "euroc"
    if ext == ".csv" and n >= 8 and tokens[0].strip().isdigit() and len(tokens[0].strip()) >= 13:
        return "euroc"
    if n in (4, 8):
        return "tum"
    if n in (11, 14, 17):
        return "euroc"
    raise SlamevalError(
        f"cannot tell the format from a first row of {n} numbers (TUM has 8, KITTI 12, "
        "EuRoC 8 or 17 with ns stamps); give --ref-format / --est-format",
        path,
    )


def read_trajectory(
    path: str,
    fmt: str | None = None,
    times_path: str | None = None,
    name: str | None = None,
    drop_duplicates: bool = False,
) -> Trajectory:
    """Read a trajectory file; ``fmt`` is 'tum', 'kitti', 'euroc' or None to detect.

    ``times_path``: a KITTI times file; ``drop_duplicates``: keep only the first pose of a
    repeated stamp (default: keep all, as evo).
    """
    fmt = fmt or detect_format(path)
    name = os.path.basename(path) if name is None else name
    if fmt == "tum":
        return read_tum(path, name, drop_duplicates)
    if fmt == "kitti":
        return read_kitti(path, name, times_path, drop_duplicates)
    if fmt == "euroc":
        return read_euroc(path, name, drop_duplicates)
    raise SlamevalError(f"unknown format {fmt!r}; choose one of {', '.join(TEXT_FORMATS)}")


def write_trajectory(path: str, traj: Trajectory, fmt: str) -> None:
    """Write ``traj`` as 'tum', 'kitti' or 'euroc', atomically."""
    writers = {"tum": write_tum, "kitti": write_kitti, "euroc": write_euroc}
    if fmt not in writers:
        raise SlamevalError(f"cannot write format {fmt!r}; choose one of {', '.join(writers)}")
    writers[fmt](path, traj)


__all__ = ["TEXT_FORMATS", "detect_format", "read_trajectory", "write_trajectory"]
