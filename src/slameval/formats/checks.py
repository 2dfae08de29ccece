"""Checks every reader applies: unit quaternions, increasing unique stamps.

Defined behaviour (documented in the README):
- every quaternion is normalised (one already unit to 1e-15 keeps its bits); one whose norm
  is off by more than 1e-3 gives a warning; a norm below 1e-6 is an error;
- stamps that are not increasing are sorted (stable) with a warning;
- poses that repeat the stamp of the pose before are kept in file order with a warning (this
  is what evo does, so its numbers are reproduced); with ``drop_duplicates`` only the first
  pose of each stamp is kept.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from slameval.core.errors import SlamevalError, warn
from slameval.core.rotations import QUAT_NORM_TOL, quat_normalize
from slameval.core.trajectory import Trajectory

MAX_COORDINATE_M = 1e10  # 67 astronomical units: anything farther is a misread column


def checked_trajectory(
    positions: np.ndarray,
    quats_xyzw: np.ndarray | None,
    stamps_ns: np.ndarray | None,
    path: str,
    line_of: Callable[[int], int],
    name: str = "",
    drop_duplicates: bool = False,
    rotation_matrices: np.ndarray | None = None,
    as_stored: bool = False,
) -> Trajectory:
    """A validated Trajectory from raw columns; ``line_of(row)`` locates rows in the file.
    ``rotation_matrices``: the matrices as stored, kept beside the quaternions (KITTI).
    ``as_stored``: no checks or fix-ups at all (``slameval info`` reports what they would fix)."""
    if as_stored:
        return Trajectory(positions, quats_xyzw, stamps_ns, name, rotation_matrices)
    if len(positions) and max(positions.max(), -positions.min()) > MAX_COORDINATE_M:
        row = int(np.argmax((np.abs(positions) > MAX_COORDINATE_M).any(axis=1)))
        raise SlamevalError(
            f"position {positions[row].tolist()} is beyond {MAX_COORDINATE_M:.0e} m: not a position in "
            "metres (wrong columns or format?)", path, line_of(row))
    if quats_xyzw is not None and len(quats_xyzw):
        # sqrt is monotonic: the extremes of |q|^2 give the worst norm without a (N,) pass more
        norm2 = np.einsum("ij,ij->i", quats_xyzw, quats_xyzw)
        low, high = np.sqrt(norm2.min()), np.sqrt(norm2.max())
        if low < 1e-6 or max(high - 1.0, 1.0 - low) > 1e-15:
            quats_xyzw = _normalised(quats_xyzw, np.sqrt(norm2), path, line_of)
    # strictly increasing stamps (the usual case) need nothing more
    if stamps_ns is not None and stamps_ns.size > 1 and (step := np.diff(stamps_ns)).min() <= 0:
        if (step < 0).any():
            first = int(np.argmax(step < 0)) + 1
            warn(
                f"{int((step < 0).sum())} timestamp(s) earlier than the one before; poses sorted by time",
                path,
                line_of(first),
            )
            order = np.argsort(stamps_ns, kind="stable")
            positions, stamps_ns = positions[order], stamps_ns[order]
            quats_xyzw = None if quats_xyzw is None else quats_xyzw[order]
            rotation_matrices = None if rotation_matrices is None else rotation_matrices[order]
            step = np.diff(stamps_ns)
            line_of = _sorted_lines(line_of, order)
        dup = np.concatenate([[False], step == 0])
        if dup.any():
            first = int(np.argmax(dup))
            action = "dropped" if drop_duplicates else "kept (`drop_duplicates` drops them)"
            warn(f"{int(dup.sum())} pose(s) repeat the timestamp before; {action}", path, line_of(first))
            if drop_duplicates:
                keep = ~dup
                positions, stamps_ns = positions[keep], stamps_ns[keep]
                quats_xyzw = None if quats_xyzw is None else quats_xyzw[keep]
                rotation_matrices = None if rotation_matrices is None else rotation_matrices[keep]
    return Trajectory(positions, quats_xyzw, stamps_ns, name, rotation_matrices)


def _normalised(quats_xyzw: np.ndarray, norm: np.ndarray, path: str, line_of: Callable[[int], int]) -> np.ndarray:
    """Unit quaternions from ``quats_xyzw`` and their norms; an error for a norm below 1e-6, a
    warning for one off by more than QUAT_NORM_TOL. Rows already unit to 1e-15 keep their bits,
    so write -> read round-trips."""
    if norm.min() < 1e-6:
        raise SlamevalError("quaternion has zero norm: not a rotation", path, line_of(int(np.argmin(norm))))
    dev = np.abs(norm - 1.0)
    if dev.max() > QUAT_NORM_TOL:
        off = dev > QUAT_NORM_TOL
        first = int(np.argmax(off))
        warn(f"{int(off.sum())} quaternion(s) not of unit norm (first: {norm[first]:.6g}); normalised",
             path, line_of(first))
    inexact = dev > 1e-15
    quats_xyzw = quats_xyzw.copy()
    quats_xyzw[inexact] = quat_normalize(quats_xyzw[inexact])
    return quats_xyzw


def _sorted_lines(line_of: Callable[[int], int], order: np.ndarray) -> Callable[[int], int]:
    return lambda row: line_of(int(order[row]))
