"""KITTI odometry pose files: the first three rows of a 4x4 pose, row-major, 12 numbers a line.

No timestamps; a separate times file (one number of seconds a line, as KITTI's times.txt)
can give them. Rotation matrices a little off orthonormal (KITTI prints 7 digits) are
re-orthonormalised; one far from a rotation is an error.
"""

from __future__ import annotations

import numpy as np

from slameval.core.errors import SlamevalError
from slameval.core.rotations import matrix_to_quat, orthonormalize
from slameval.core.trajectory import Trajectory
from slameval.formats.output_paths import atomic_write, format_rows
from slameval.formats.text import read_table
from slameval.formats.validation import checked_trajectory

ROTATION_TOL = 1e-2


def read_kitti(
    path: str, name: str = "", times_path: str | None = None, as_stored: bool = False, *, duplicates: str = "keep",
) -> Trajectory:
    table = read_table(path, {12: (tuple(range(12)),)}, stamp_column=False, what="KITTI")
    m = table.groups[0].reshape(-1, 3, 4)
    rot, deviation = orthonormalize(m[:, :, :3])
    bad = deviation > ROTATION_TOL
    if bad.any():
        row = int(np.argmax(bad))
        raise SlamevalError(
            "the 3x3 part is not a rotation matrix (R^T R differs from I by "
            f"{deviation[row]:.3g}); is this a KITTI pose file?",
            path,
            table.line_of(row),
        )
    stamps = None
    if times_path is not None:
        stamps = read_times(times_path)
        if stamps.size != m.shape[0]:
            raise SlamevalError(
                f"{stamps.size} times for {m.shape[0]} poses in {path}: the counts must be equal",
                times_path,
            )
    return checked_trajectory(
        m[:, :, 3].copy(), matrix_to_quat(rot), stamps, path, table.line_of, name,
        rotation_matrices=np.ascontiguousarray(m[:, :, :3]), as_stored=as_stored, duplicates=duplicates,
    )


def read_times(path: str) -> np.ndarray:
    """A KITTI times file (seconds, one a line) -> int64 ns."""
    table = read_table(path, {1: ()}, stamp_column=True, what="times")
    assert table.stamps_ns is not None  # a stamp column gives them
    return table.stamps_ns


def write_kitti(path: str, traj: Trajectory) -> None:
    """Write 3x4 row-major poses, full precision."""
    m = np.concatenate([traj.rotations("the KITTI format"), traj.positions[:, :, None]], axis=2)
    atomic_write(path, format_rows(m.reshape(-1, 12), None))
