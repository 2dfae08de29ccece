"""Relative motions and the error relations that absolute and relative metrics share.

A relation turns an error pose E = (R_E, t_E) into a number: ``trans`` |t_E| (m), ``rot`` the
angle of R_E (deg), ``full`` ||E - I||_F (unitless) = sqrt(||R_E - I||_F^2 + |t_E|^2).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from slameval.core.options import option
from slameval.core.rotations import matrix_to_quat, quat_angle
from slameval.core.trajectory import Trajectory

RELATIONS = ("trans", "rot", "full")
# segment lengths of the relative-error metrics: the KITTI devkit's (m), and rpg's shares of the
# reference's path (kitti, rel, and the diagnosis's drift use them)
KITTI_LENGTHS = (100.0, 200.0, 300.0, 400.0, 500.0, 600.0, 700.0, 800.0)
PATH_FRACTIONS = (0.1, 0.2, 0.3, 0.4, 0.5)
UNITS = {"trans": "m", "rot": "deg", "full": "unitless", "velocity": "m/s"}  # velocity: ape's alone
RELATION_TITLES = {"trans": "translation", "rot": "rotation angle", "full": "full pose", "velocity": "velocity"}


def relation_option() -> Any:
    """The ``relation`` option of ape and rpe."""
    return option("trans", "trans (m), rot (deg) or full (unitless)", choices=RELATIONS)


def relative_motion_matrix(traj: Trajectory, i: np.ndarray, j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """inv(T_i) T_j as (R_i^T R_j, R_i^T (p_j - p_i)), on the stored rotation matrices."""
    r = traj.rotations("relative errors")
    ri_t = np.swapaxes(r[i], 1, 2)
    return ri_t @ r[j], np.einsum("nij,nj->ni", ri_t, traj.positions[j] - traj.positions[i])


def rotation_error_matrix(re: np.ndarray, t_norm: np.ndarray, relation: str) -> np.ndarray:
    """'rot': the angle (deg) of the error rotation matrices, through their normalised
    quaternion as evo's; 'full': ||E - I||_F of the pose (re, t), computed on the matrix
    itself (stored KITTI matrices need not be orthonormal)."""
    if relation == "rot":
        angle: np.ndarray = np.degrees(quat_angle(matrix_to_quat(re)))
        return angle
    d = re - np.eye(3)
    norm: np.ndarray = np.sqrt(np.einsum("nij,nij->n", d, d) + t_norm * t_norm)
    return norm
