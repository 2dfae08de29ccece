"""Checks every reader applies: unit quaternions, increasing unique stamps.

Defined behaviour (documented in the README):
- every quaternion is normalised (one already unit to 1e-15 keeps its bits); one whose norm
  is off by more than 1e-3 gives a warning; a norm below 1e-6 is an error, and so is one
  beyond float64 (components of ~1e308: the norm overflows); components so large that their
  squares overflow (~1e154) are scaled first, so they give their rotation, not zeros;
- a position beyond MAX_COORDINATE_M is an error, and so are stamps spanning more than int64
  nanoseconds hold (292 years), so that no derived number (a path length, a difference of
  stamps) overflows; these errors hold for ``as_stored`` too;
- stamps that are not increasing are sorted (stable) with a warning;
- poses that repeat the stamp of the pose before are kept in file order with a warning (this
  is what evo does, so its numbers are reproduced); with ``drop_duplicates`` only the first
  pose of each stamp is kept.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from slameval.core.errors import SlamevalError, warn
from slameval.core.rotations import QUAT_NORM_TOL, quat_norm, quat_normalize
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
    ``as_stored``: no fix-ups (``slameval info`` reports what they would fix), only the errors
    of values beyond what the numbers derived from them can hold."""
    if len(positions) and max(positions.max(), -positions.min()) > MAX_COORDINATE_M:
        row = int(np.argmax((np.abs(positions) > MAX_COORDINATE_M).any(axis=1)))
        raise SlamevalError(
            f"position {positions[row].tolist()} is beyond {MAX_COORDINATE_M:.0e} m: not a position in "
            "metres (wrong columns or format?)", path, line_of(row))
    if stamps_ns is not None and stamps_ns.size > 1:
        _check_span(stamps_ns, path, line_of)
    norm2, high2 = None, 0.0
    if quats_xyzw is not None and len(quats_xyzw):
        with np.errstate(over="ignore"):  # inf for components beyond ~1e154: their true norms below
            norm2 = np.einsum("ij,ij->i", quats_xyzw, quats_xyzw)
        high2 = float(norm2.max())
        if not high2 < np.inf:
            _check_huge(quats_xyzw, norm2, path, line_of)
    if as_stored:
        return Trajectory(positions, quats_xyzw, stamps_ns, name, rotation_matrices)
    if quats_xyzw is not None and norm2 is not None:
        # sqrt is monotonic: the extremes of |q|^2 give the worst norm without a (N,) pass more
        low, high = np.sqrt(norm2.min()), np.sqrt(high2)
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
    over = ~(norm < np.inf)
    if over.any():  # the squares overflowed: the true norms (finite: _check_huge saw to it)
        norm[over] = quat_norm(quats_xyzw[over])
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


def _check_huge(quats_xyzw: np.ndarray, norm2: np.ndarray, path: str, line_of: Callable[[int], int]) -> None:
    """An error for a quaternion whose norm is beyond float64 (``norm2``: the squared norms, inf
    where the squares overflowed)."""
    over = np.flatnonzero(~(norm2 < np.inf))
    norm = quat_norm(quats_xyzw[over])
    if not norm.max() < np.inf:
        row = int(over[np.argmax(~(norm < np.inf))])
        raise SlamevalError(f"quaternion {quats_xyzw[row].tolist()} has a norm beyond float64: not a rotation "
                            "(wrong columns or format?)", path, line_of(row))


_I64_MAX = int(np.iinfo(np.int64).max)


def _check_span(stamps_ns: np.ndarray, path: str, line_of: Callable[[int], int]) -> None:
    """An error for stamps whose differences do not fit int64 nanoseconds (292 years)."""
    lo, hi = int(stamps_ns.min()), int(stamps_ns.max())
    if hi - lo > _I64_MAX:
        raise SlamevalError(
            f"timestamps span {(hi - lo) / 1e9:.4g} s, more than int64 nanoseconds hold (292 years): not "
            "timestamps (wrong columns or format?)", path, line_of(int(np.argmax(stamps_ns))))


def _sorted_lines(line_of: Callable[[int], int], order: np.ndarray) -> Callable[[int], int]:
    return lambda row: line_of(int(order[row]))
