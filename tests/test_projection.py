"""Plane projection (planar ATE) and the Euler angles it uses."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from slameval.core.projection import project_to_plane
from slameval.core.rotations import axis_quat, euler_sxyz, quat_multiply, quat_to_matrix
from slameval.core.trajectory import Trajectory


def _compose(roll: np.ndarray, pitch: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Rz(yaw) Ry(pitch) Rx(roll) as quaternions."""
    return quat_multiply(axis_quat(2, yaw), quat_multiply(axis_quat(1, pitch), axis_quat(0, roll)))


@settings(max_examples=50, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_euler_sxyz_inverts_the_composition(seed: int) -> None:
    rng = np.random.default_rng(seed)
    roll, yaw = rng.uniform(-np.pi + 1e-6, np.pi - 1e-6, (2, 64))
    pitch = rng.uniform(-np.pi / 2 + 1e-4, np.pi / 2 - 1e-4, 64)
    got = euler_sxyz(quat_to_matrix(_compose(roll, pitch, yaw)))
    np.testing.assert_allclose(got, np.c_[roll, pitch, yaw], atol=1e-9)


def test_euler_sxyz_at_gimbal_lock_keeps_the_rotation() -> None:
    m = quat_to_matrix(_compose(np.array([0.3]), np.array([np.pi / 2]), np.array([0.0])))
    roll, pitch, yaw = euler_sxyz(m)[0]
    assert yaw == 0.0 and pitch == pytest.approx(np.pi / 2)
    back = quat_to_matrix(_compose(np.array([roll]), np.array([pitch]), np.array([yaw])))
    np.testing.assert_allclose(back, m, atol=1e-7)


@pytest.mark.parametrize(("plane", "axis"), [("xy", 2), ("xz", 1), ("yz", 0)])
def test_projection_zeroes_the_normal_and_keeps_the_angle_about_it(plane: str, axis: int) -> None:
    rng = np.random.default_rng(7)
    roll, yaw = rng.uniform(-3, 3, (2, 20))
    pitch = rng.uniform(-1.5, 1.5, 20)
    traj = Trajectory(rng.normal(size=(20, 3)), _compose(roll, pitch, yaw), np.arange(20, dtype=np.int64))
    flat = project_to_plane(traj, plane)
    assert (flat.positions[:, axis] == 0).all()
    kept = [a for a in range(3) if a != axis]
    np.testing.assert_array_equal(flat.positions[:, kept], traj.positions[:, kept])
    angles = euler_sxyz(quat_to_matrix(flat.require_orientations("test")))
    np.testing.assert_allclose(angles[:, axis], np.c_[roll, pitch, yaw][:, axis], atol=1e-9)
    np.testing.assert_allclose(angles[:, kept], 0.0, atol=1e-9)


def test_quat_euler_sxyz_equals_the_matrix_form() -> None:
    from slameval.core.rotations import quat_euler_sxyz, quat_normalize

    rng = np.random.default_rng(11)
    q = quat_normalize(rng.normal(size=(500, 4)))
    q[:3] = _compose(np.array([0.3, -1.0, 2.0]), np.array([np.pi / 2, -np.pi / 2, np.pi / 2]), np.zeros(3))
    np.testing.assert_allclose(quat_euler_sxyz(q), euler_sxyz(quat_to_matrix(q)), atol=1e-6)


def test_vector_norms_equal_numpys_to_the_bit() -> None:
    from slameval.core.rotations import vector_norms

    rng = np.random.default_rng(3)
    v = rng.normal(size=(10_000, 3)) * rng.uniform(1e-9, 1e9, (10_000, 1))
    np.testing.assert_array_equal(vector_norms(v), np.linalg.norm(v, axis=1))
    np.testing.assert_array_equal(vector_norms(v[::3]), np.linalg.norm(v[::3], axis=1))  # a strided view
