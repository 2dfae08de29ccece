"""Trajectory files: reading with format detection, and writing.

``read_trajectory(path)`` detects TUM, KITTI and EuRoC from the extension and the content;
``format=`` overrides the detection. Its reading options (format, times, topic, frames,
duplicates...), which the commands and the bench configs set too, are declared once, in
:class:`slameval.formats.options.ReadOptions`.
"""

from __future__ import annotations

import os
from typing import Any

from slameval.core.errors import SlamevalError, warn
from slameval.core.options import build_options, with_fields
from slameval.core.trajectory import Trajectory
from slameval.formats.euroc import read_euroc, write_euroc
from slameval.formats.kitti import read_kitti, write_kitti
from slameval.formats.options import BAG_FORMATS, DUPLICATES, FORMATS, TEXT_FORMATS, ReadOptions
from slameval.formats.text import read_bytes, scan_head
from slameval.formats.text.source import container_of, local_path
from slameval.formats.tum import read_tum, write_tum


def default_label(est_info: dict[str, Any]) -> str:
    """An input's default name in outputs: its file name, ``FILE:TOPIC`` when a bag topic was
    read (``est_info``: its ``path`` and ``topic``)."""
    path = str(est_info.get("path", ""))
    name = os.path.basename(path.rstrip("/")) or path
    topic = est_info.get("topic")
    return f"{name}:{topic}" if topic else name


def detect_format(path: str) -> str:
    """The format of ``path`` from its extension and content: 'tum', 'kitti', 'euroc' for text
    files, 'bag' (ROS 1), 'bag2' (a ROS 2 bag folder or its .db3) or 'mcap'. At most the
    first HEAD_BYTES (1 MiB) of a file are read, and binary data is refused from its first
    64 KiB; a ROS 1 bag or an MCAP file is also told by its first bytes. A stream (a pipe, a
    FIFO, ``-`` for standard input) is read to its end once, into a temporary file that the
    reader then reads (:mod:`slameval.formats.text.source`)."""
    ext = os.path.splitext(path)[1].lower()
    if os.path.isdir(path):
        if os.path.exists(os.path.join(path, "metadata.yaml")):
            return "bag2"
        raise SlamevalError("is a directory, not a trajectory file or a ROS 2 bag folder", path)
    if ext in (".bag", ".mcap", ".db3"):
        return {".bag": "bag", ".mcap": "mcap", ".db3": "bag2"}[ext]
    container = container_of(path)  # a bag or MCAP file by its first bytes (a stream, another name)
    if container is not None:
        return container
    head = scan_head(read_bytes(path, head_only=True))
    if head.first_data is None:
        raise SlamevalError("no data rows (empty or comments only)", path)
    comma = b"," in head.first_data
    tokens = head.first_data.replace(b",", b" ").split()
    n = len(tokens)
    header = head.header.lower()
    if n == 12:
        return "kitti"
    named = _order_from_header(header)
    if named and n >= 8:
        return named
    ns_stamps = tokens[0].isdigit() and len(tokens[0]) >= 13
    if comma and n in (8, 11, 14, 17) and (ns_stamps or n > 8):
        if n == 8:
            warn("no header names the columns: read as EuRoC (ns stamps, then x y z, qw qx qy qz); "
                 "if the quaternion is x y z w give `format` tum", path)
        return "euroc"
    if n in (4, 8, 20):  # 20: ov_eval's TUM rows with covariances
        if comma and n == 8:
            warn("no header names the columns: read as TUM (stamp, x y z, qx qy qz qw); if the "
                 "quaternion is w x y z give `format` euroc", path)
        return "tum"
    raise SlamevalError(
        f"cannot tell the format from a first row of {n} numbers (TUM has 8 or 4, or 20 with "
        "covariances, KITTI 12, "
        "EuRoC CSV 8 to 17, comma-separated); give `format`",
        path,
    )


def _order_from_header(header: str) -> str | None:
    """'euroc' or 'tum' when the header names the quaternion columns (w first or last)."""
    if "q_rs_w" in header:
        return "euroc"
    iw, ix = header.find("qw"), header.find("qx")
    if iw < 0 or ix < 0:
        return None
    return "euroc" if iw < ix else "tum"


def read_trajectory(path: str, options: ReadOptions | str | None = None, *, name: str | None = None,
                    as_stored: bool = False, **changes: Any) -> Trajectory:
    """Read a trajectory file by ``options`` (:class:`ReadOptions`, or its ``format`` alone;
    its fields may also be given by name: ``read_trajectory(path, "kitti", times="t.txt")``,
    ``read_trajectory(bag, topic="/odom")``).

    The format is detected when None. ``times``: a KITTI times file. ``duplicates``: of poses
    that repeat a stamp, 'keep' all (the default, as evo), the 'first' or the 'last' (as the
    TUM benchmark scripts). For bags and MCAP: ``topic`` (or ``/tf`` with ``frames=(parent,
    child)``) and ``use_record_time`` instead of header stamps. ``name``: the trajectory's
    name (default the file's); ``as_stored``: text files' poses as stored, without sorting,
    dropping or normalising.

    Covariances are read from ov_eval's 20-column TUM rows and from PoseWithCovarianceStamped
    and Odometry messages (see :class:`slameval.core.trajectory.Trajectory` for their frames),
    unless ``ignore_covariances``.
    """
    o = options if isinstance(options, ReadOptions) else build_options(ReadOptions, {"format": options})
    o = with_fields(o, changes, "read_trajectory")
    fmt = o.format or detect_format(path)
    name = os.path.basename(path.rstrip("/")) if name is None else name
    if fmt in BAG_FORMATS:
        from slameval.formats.bag import read_bag  # lazy: the bag readers are an optional extra

        return read_bag(path, fmt, o.topic, frames=o.frames, use_record_time=o.use_record_time,
                        name=name, duplicates=o.duplicates, covariances=not o.ignore_covariances)
    if o.topic is not None or o.frames is not None:
        raise SlamevalError(f"a topic was given but this is a {fmt} file, not a bag or MCAP", path)
    if fmt == "tum":
        return read_tum(path, name, as_stored=as_stored, duplicates=o.duplicates, covariances=not o.ignore_covariances)
    if fmt == "kitti":
        return read_kitti(path, name, o.times, as_stored=as_stored, duplicates=o.duplicates)
    if fmt == "euroc":
        return read_euroc(path, name, as_stored=as_stored, duplicates=o.duplicates)
    raise SlamevalError(f"unknown format {fmt!r}; choose one of {', '.join(FORMATS)}")


def write_trajectory(path: str, traj: Trajectory, fmt: str) -> None:
    """Write ``traj`` as 'tum', 'kitti' or 'euroc', atomically."""
    writers = {"tum": write_tum, "kitti": write_kitti, "euroc": write_euroc}
    if fmt not in writers:
        raise SlamevalError(f"cannot write format {fmt!r}; choose one of {', '.join(writers)}")
    writers[fmt](path, traj)


def file_sha256(path: str) -> str:
    """sha256 of a file, or of a folder's files (names and contents, sorted: ROS 2 bags)."""
    import hashlib  # ~4 ms to import (OpenSSL): only when a report or history asks

    h = hashlib.sha256()
    if os.path.isdir(path):
        for dirpath, dirnames, filenames in os.walk(path):
            dirnames.sort()
            for name in sorted(filenames):
                p = os.path.join(dirpath, name)
                h.update(os.path.relpath(p, path).encode() + b"\0")
                h.update(bytes.fromhex(file_sha256(p)))
        return h.hexdigest()
    with open(local_path(path), "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


__all__ = ["BAG_FORMATS", "DUPLICATES", "FORMATS", "TEXT_FORMATS", "ReadOptions", "detect_format", "file_sha256",
           "read_trajectory", "write_trajectory"]
