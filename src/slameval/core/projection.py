"""Projecting a trajectory onto a coordinate plane (planar ATE, evo's ``--project_to_plane``).

For the plane ``xy`` (``xz``, ``yz``) the normal axis is z (y, x): each position's normal
coordinate is set to 0, and each orientation is replaced by the rotation about the normal
by its static-axes x-y-z Euler angle about that axis (yaw for ``xy``, pitch for ``xz``,
roll for ``yz``). Applied after the alignment, to both trajectories, as evo does.
"""

from __future__ import annotations

from typing import Any

from slameval.core.options import option
from slameval.core.rotations import axis_quat, euler_sxyz
from slameval.core.trajectory import Trajectory

PLANES = ("xy", "xz", "yz")
_NORMAL_AXIS = {"xy": 2, "xz": 1, "yz": 0}


def project_to_plane_option() -> Any:
    """The ``project_to_plane`` option of a metric."""
    return option(None, "project both trajectories onto this plane after the alignment (planar ATE, as evo)",
                  choices=PLANES, group="alignment")


def project_to_plane(traj: Trajectory, plane: str) -> Trajectory:
    """``traj`` with its normal coordinate zeroed and its rotations kept about the normal only
    (see the module's docstring); stored rotation matrices are replaced by the projected ones."""
    axis = _NORMAL_AXIS[plane]
    p = traj.positions.copy()
    p[:, axis] = 0.0
    q = None
    if traj.orientations_xyzw is not None:
        q = axis_quat(axis, euler_sxyz(traj.rotations())[:, axis])
    return traj.with_poses(p, q)
