"""Rigid transforms from files, and changing a trajectory's world or body frame with them.

A transform is read from a file (or given inline as its numbers) in one of these forms:

- 16 numbers: a 4x4 homogeneous matrix, row-major (last row 0 0 0 1);
- 12 numbers: its first three rows (3x4, as a KITTI pose);
- 7 numbers: ``x y z qx qy qz qw`` (TUM order, Hamilton quaternion);
- a YAML calibration file (EuRoC ``sensor.yaml``, Kalibr ``camchain.yaml``): the first key
  named ``T_...`` and the 16 numbers of its matrix (``data: [...]`` or four rows).

Numbers may be separated by spaces, commas, semicolons or brackets; ``#`` starts a comment.
The rotation must be orthonormal to 1e-4 (it is then re-orthonormalised) and the quaternion of
unit norm to 1e-3 (then normalised).

:func:`transform_trajectory` returns ``L * T_i * R`` for every pose ``T_i``: ``left`` changes
the world frame (``p' = L p``), ``right`` the body frame (``right`` = the new body frame in the
old one, e.g. EuRoC's T_BS camera extrinsic to turn IMU-frame ground truth into camera poses).
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass

import numpy as np

from slameval.core.errors import SlamevalError
from slameval.core.rotations import (
    matrix_to_quat,
    orthonormalize,
    quat_conjugate,
    quat_multiply,
    quat_rotate,
    quat_to_matrix,
)
from slameval.core.trajectory import Trajectory
from slameval.formats.text.source import read_document, special_file_kind

ROTATION_TOL = 1e-4
_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
_T_KEY = re.compile(r"^\s*(T_\w+)\s*:", re.MULTILINE)


@dataclass(frozen=True)
class Transform:
    """A rigid transform: ``rotation_xyzw`` (4,) unit quaternion and ``translation`` (3,)."""

    rotation_xyzw: np.ndarray
    translation: np.ndarray

    @property
    def matrix(self) -> np.ndarray:
        m = np.eye(4)
        m[:3, :3] = quat_to_matrix(self.rotation_xyzw[None])[0]
        m[:3, 3] = self.translation
        return m

    def inverse(self) -> Transform:
        q = quat_conjugate(self.rotation_xyzw)
        return Transform(q, -quat_rotate(q[None], self.translation[None])[0])


def read_transform(spec: str) -> Transform:
    """A transform from the file ``spec`` or, when no such file exists, from ``spec`` itself
    as 7, 12 or 16 numbers (see the module docstring)."""
    if os.path.isfile(spec):
        try:
            text = read_document(spec, "a transform file").decode("utf-8")
        except (OSError, UnicodeDecodeError) as e:
            raise SlamevalError(f"cannot read the transform: {e}", spec) from None
        where = spec
    elif (kind := special_file_kind(spec)) is not None:
        raise SlamevalError(f"is {kind}, not a transform file", spec)
    else:
        text, where = spec, None
        if not re.fullmatch(r"[\s\d.eE+\-,;\[\]]+", spec):  # not a list of numbers: a missing file
            raise SlamevalError("no such transform file", spec)
    return parse_transform(text, where)


def parse_transform(text: str, where: str | None = None) -> Transform:
    """A transform from the text of a file (see the module docstring); ``where`` names it in errors."""
    text = re.sub(r"#[^\n]*", "", text)
    key = _T_KEY.search(text)
    if key:  # a YAML calibration: the matrix of the first T_ key
        body = text[key.end():]
        nxt = re.search(r"^\S[^\n]*:", body, re.MULTILINE)  # the next top-level key ends it
        body = body[: nxt.start()] if nxt else body
        body = re.sub(r"\b(rows|cols)\s*:\s*\d+", "", body)
        body = body.split("data:", 1)[1] if "data:" in body else body
        numbers = [float(x) for x in _NUMBER.findall(body)][:16]
        if len(numbers) != 16:
            raise SlamevalError(f"{key.group(1)} does not hold a 4x4 matrix ({len(numbers)} numbers)", where)
    else:
        numbers = [float(x) for x in _NUMBER.findall(text)]
    values = np.array(numbers, dtype=np.float64)
    if not np.isfinite(values).all():
        raise SlamevalError("the transform has a value that is not finite", where)
    if values.size == 7:
        q = values[3:7]
        norm = float(np.linalg.norm(q))
        if abs(norm - 1.0) > 1e-3:
            raise SlamevalError(f"the quaternion qx qy qz qw has norm {norm:.6g}, not 1 (is the order x y z qx qy qz "
                                "qw?)", where)
        return Transform(q / norm, values[:3].copy())
    if values.size in (12, 16):
        m = values.reshape(-1, 4)
        if values.size == 16 and not np.allclose(m[3], [0, 0, 0, 1], atol=1e-9):
            raise SlamevalError(f"the last row of a 4x4 transform must be 0 0 0 1, got {' '.join(map(str, m[3]))}",
                                where)
        rot, deviation = orthonormalize(m[None, :3, :3])
        if deviation[0] > ROTATION_TOL:
            raise SlamevalError(f"the 3x3 part is not a rotation matrix (R^T R differs from I by {deviation[0]:.3g}"
                                + (", or it is a reflection" if not np.isfinite(deviation[0]) else "") + ")", where)
        return Transform(matrix_to_quat(rot)[0], m[:3, 3].copy())
    raise SlamevalError(f"a transform has 16 numbers (4x4), 12 (3x4) or 7 (x y z qx qy qz qw), got {values.size}",
                        where)


def transform_trajectory(traj: Trajectory, left: Transform | None = None, right: Transform | None = None) -> Trajectory:
    """Every pose T_i becomes L T_i R (see the module docstring); stamps and name are kept."""
    if left is None and right is None:
        return traj
    pos = traj.positions
    q = traj.orientations_xyzw
    if right is not None:
        if q is None:
            raise SlamevalError(f"a body-frame transform (`right`) needs orientations, but "
                                f"{traj.name or 'the trajectory'} has positions only")
        pos = pos + quat_rotate(q, np.broadcast_to(right.translation, pos.shape))
        q = quat_multiply(q, right.rotation_xyzw[None])
    if left is not None:
        pos = quat_rotate(np.broadcast_to(left.rotation_xyzw, (len(pos), 4)), pos) + left.translation
        if q is not None:
            q = quat_multiply(left.rotation_xyzw[None], q)
    return traj.with_poses(pos, q)
