"""Checks every reader applies: unit quaternions, increasing unique stamps.

Defined behaviour (documented in docs/conventions.md, "Checks on load"):
- every quaternion is normalised (one already unit to 1e-15 keeps its bits); one whose norm
  is off by more than 1e-3 gives a warning; a norm below 1e-6 is an error, and so is one
  beyond float64 (components of ~1e308: the norm overflows); components so large that their
  squares overflow (~1e154) are scaled first, so they give their rotation, not zeros;
- a position beyond MAX_COORDINATE_M is an error, and so are stamps spanning more than int64
  nanoseconds hold (292 years), so that no derived number (a path length, a difference of
  stamps) overflows; these errors hold for ``as_stored`` too;
- stamps that are not increasing are sorted (stable) with a warning;
- poses that repeat the stamp of the pose before are kept in file order with a warning (this
  is what evo does, so its numbers are reproduced); with ``duplicates`` first (the
  older ``drop_duplicates`` of read_trajectory) only the first pose of each stamp is kept, with
  last only the last (what the TUM benchmark scripts' dict of stamps keeps);
- covariances (position, orientation: (N, 3, 3)) must be finite and symmetric positive
  semi-definite to within COVARIANCE_TOL of their largest value; a block that is 0 in every
  pose is unknown (ROS's convention) and dropped.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from slameval.core.errors import SlamevalError, warn
from slameval.core.rotations import QUAT_NORM_TOL, quat_norm, quat_normalize, quat_to_matrix
from slameval.core.trajectory import Trajectory

MAX_COORDINATE_M = 1e10  # 67 astronomical units: anything farther is a misread column


def checked_trajectory(
    positions: np.ndarray,
    quats_xyzw: np.ndarray | None,
    stamps_ns: np.ndarray | None,
    path: str,
    line_of: Callable[[int], int],
    name: str = "",
    rotation_matrices: np.ndarray | None = None,
    as_stored: bool = False,
    *,
    duplicates: str = "keep",
    position_cov: np.ndarray | None = None,
    orientation_cov: np.ndarray | None = None,
    orientation_cov_frame: str = "body",
    velocities: np.ndarray | None = None,
    velocity_frame: str = "world",
) -> Trajectory:
    """A validated Trajectory from raw columns; ``line_of(row)`` locates rows in the file.
    ``rotation_matrices``: the matrices as stored, kept beside the quaternions (KITTI).
    ``as_stored``: no fix-ups (``slameval info`` reports what they would fix), only the errors
    of values beyond what the numbers derived from them can hold.

    ``duplicates`` (keep, first, last, as :func:`slameval.formats.read_trajectory` resolved it):
    which poses of a repeated stamp are kept. ``position_cov`` / ``orientation_cov`` (N, 3, 3): checked by
    :func:`checked_covariances`; ``orientation_cov_frame`` 'world' (ROS: rotations about the fixed
    axes of the parent frame) is turned into the body frame the Trajectory holds,
    C_body = R^T C_world R. ``velocities`` (N, 3) m/s, kept row by row with the poses, in the
    world frame; ``velocity_frame`` 'body' (ROS's twist, in the child frame) is turned into it,
    v_world = R v_body (not by ``as_stored``, which leaves them out)."""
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
    position_cov = checked_covariances(position_cov, "position", path, line_of)
    orientation_cov = checked_covariances(orientation_cov if quats_xyzw is not None else None, "orientation", path,
                                          line_of)
    if as_stored:
        return Trajectory(positions, quats_xyzw, stamps_ns, name, rotation_matrices, position_cov, orientation_cov,
                          velocities if velocity_frame == "world" else None)
    if quats_xyzw is not None and norm2 is not None:
        # sqrt is monotonic: the extremes of |q|^2 give the worst norm without a (N,) pass more
        low, high = np.sqrt(norm2.min()), np.sqrt(high2)
        if low < 1e-6 or max(high - 1.0, 1.0 - low) > 1e-15:
            quats_xyzw = _normalised(quats_xyzw, np.sqrt(norm2), path, line_of)
    rotations = rotation_matrices  # the poses' rotations as matrices, made at most once below
    if orientation_cov is not None and quats_xyzw is not None and orientation_cov_frame == "world":
        if rotations is None:
            rotations = quat_to_matrix(quats_xyzw)
        orientation_cov = np.swapaxes(rotations, 1, 2) @ orientation_cov @ rotations
    if velocities is not None and velocity_frame == "body":
        if quats_xyzw is None:
            raise ValueError("body-frame velocities need orientations")
        if rotations is None:
            rotations = quat_to_matrix(quats_xyzw)
        velocities = np.einsum("nij,nj->ni", rotations, velocities)
    rows = [positions, quats_xyzw, rotation_matrices, position_cov, orientation_cov, velocities]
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
            stamps_ns = stamps_ns[order]
            rows = [None if a is None else a[order] for a in rows]
            step = np.diff(stamps_ns)
            line_of = _sorted_lines(line_of, order)
        same = step == 0  # pose i + 1 repeats the stamp of pose i (equal stamps in file order)
        if same.any():
            first = int(np.argmax(same)) + 1
            action = {"keep": "kept (`duplicates` first or last keeps one of each stamp)",
                      "first": "dropped, the first pose of each stamp kept",
                      "last": "dropped, the last pose of each stamp kept (as the TUM scripts)"}[duplicates]
            warn(f"{int(same.sum())} pose(s) repeat the timestamp before; {action}", path, line_of(first))
            if duplicates != "keep":
                keep = np.concatenate([[True], ~same]) if duplicates == "first" else np.concatenate([~same, [True]])
                stamps_ns = stamps_ns[keep]
                rows = [None if a is None else a[keep] for a in rows]
    kept, quats_xyzw, rotation_matrices, position_cov, orientation_cov, velocities = rows
    assert kept is not None  # the positions (typed Optional by the list)
    return Trajectory(kept, quats_xyzw, stamps_ns, name, rotation_matrices, position_cov, orientation_cov, velocities)


# a covariance may be off symmetric and below zero by this much of its largest value (rounding)
COVARIANCE_TOL = 1e-6


def checked_covariances(
    cov: np.ndarray | None, what: str, path: str, line_of: Callable[[int], int]
) -> np.ndarray | None:
    """``cov`` (N, 3, 3) made exactly symmetric, or an error at the first one that is not a
    covariance: a value not finite, or not symmetric positive semi-definite to within
    COVARIANCE_TOL of its largest absolute value. None when every value is 0 (ROS's "unknown")."""
    if cov is None or not cov.size or not cov.any():
        return None
    finite = np.isfinite(cov).all(axis=(1, 2))
    if not finite.all():
        raise SlamevalError(f"the {what} covariance has a value that is not finite (NaN or inf): fix the "
                            "estimator's output, or read without covariances (`ignore_covariances`)",
                            path, line_of(int(np.argmin(finite))))
    scale = np.abs(cov).max(axis=(1, 2))
    asym = np.abs(cov - np.swapaxes(cov, 1, 2)).max(axis=(1, 2)) > COVARIANCE_TOL * scale
    sym = 0.5 * (cov + np.swapaxes(cov, 1, 2))
    low = np.linalg.eigvalsh(sym)[:, 0]
    bad = asym | (low < -COVARIANCE_TOL * scale)
    if bad.any():
        row = int(np.argmax(bad))
        why = "not symmetric" if asym[row] else f"not positive semi-definite (eigenvalue {low[row]:.3g})"
        shown = " ".join("[" + " ".join(f"{x:.4g}" for x in r) + "]" for r in cov[row].tolist())
        raise SlamevalError(f"the {what} covariance [{shown}] is {why}: not a covariance; fix the "
                            "estimator's output, or read without covariances (`ignore_covariances`)",
                            path, line_of(row))
    return sym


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
