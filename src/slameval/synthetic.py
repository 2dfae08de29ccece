"""Realistic synthetic trajectory pairs for demos, tests and benchmarks.

:func:`make_pair` draws a smooth 3D ground-truth path (a wandering figure of Lissajous loops
with a yawing, gently pitching body) at a high rate, and an estimate of it as a SLAM system
would report it: at a lower rate, with a clock offset, white noise, a slow drift, one
loop-closure jump, and expressed in an arbitrary world frame (a random rigid transform).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slameval.core.rotations import quat_multiply, quat_normalize, quat_rotate
from slameval.core.trajectory import Trajectory


@dataclass(frozen=True)
class SyntheticTruth:
    """What was done to the estimate, so that a test can check it is recovered."""

    time_offset_s: float
    world_rotation_xyzw: np.ndarray
    world_translation: np.ndarray
    jump_time_s: float
    jump: np.ndarray


def _ground_truth_at(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions (m) and orientations along the path at times t (s from the start)."""
    w = 2 * np.pi / 60.0
    p = np.stack(
        [4.0 * np.sin(w * t) + 0.5 * np.sin(3.1 * w * t), 3.0 * np.sin(2 * w * t + 0.3),
         1.2 + 0.3 * np.sin(0.7 * w * t)], axis=1,
    )
    v = np.gradient(p, axis=0) if len(t) > 1 else np.array([[1.0, 0.0, 0.0]])
    yaw = np.arctan2(v[:, 1], v[:, 0])
    pitch = 0.05 * np.sin(1.3 * w * t)
    roll = 0.03 * np.sin(2.1 * w * t + 1.0)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    q = np.stack([sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                  cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy], axis=1)
    return p, q


def make_pair(
    n_est: int = 2000,
    ref_rate_hz: float = 100.0,
    est_rate_hz: float = 20.0,
    *,
    time_offset_s: float = 0.004,
    noise_m: float = 0.01,
    noise_rad: float = 0.002,
    drift_m_per_m: float = 0.005,
    jump_m: float = 0.15,
    start_s: float = 1_700_000_000.0,
    seed: int = 0,
) -> tuple[Trajectory, Trajectory, SyntheticTruth]:
    """(ground truth, estimate, truth) with ``n_est`` estimate poses.

    The estimate is sampled at ``est_rate_hz`` and stamped ``time_offset_s`` late; its error
    grows by ``drift_m_per_m`` of the travelled distance, jumps by ``jump_m`` at a loop
    closure two thirds of the way, has white noise, and its world frame is rotated and
    shifted at random.
    """
    rng = np.random.default_rng(seed)
    duration = n_est / est_rate_hz
    n_ref = int(round(duration * ref_rate_hz)) + 1
    start_ns = int(round(start_s * 1e9))
    ref_ns = start_ns + np.round(np.arange(n_ref) * (1e9 / ref_rate_hz)).astype(np.int64)
    p_ref, q_ref = _ground_truth_at((ref_ns - start_ns) / 1e9)
    ref = Trajectory(p_ref, q_ref, ref_ns, "synthetic ground truth")

    t_est_true_ns = start_ns + np.round((1 + np.arange(n_est)) * (1e9 / est_rate_hz)).astype(np.int64)
    t = (t_est_true_ns - start_ns) / 1e9
    p, q = _ground_truth_at(t)
    step = np.linalg.norm(np.diff(p, axis=0), axis=1)
    dist = np.concatenate([[0.0], np.cumsum(step)])
    drift_dir = np.array([0.6, -0.8, 0.1]) / np.linalg.norm([0.6, -0.8, 0.1])
    jump_time = duration * 2 / 3
    jump = jump_m * np.array([0.0, 0.6, 0.8])
    p = p + drift_m_per_m * dist[:, None] * drift_dir + (t > jump_time)[:, None] * jump
    p = p + rng.normal(scale=noise_m, size=p.shape)
    dq = np.concatenate([rng.normal(scale=noise_rad / 2, size=(n_est, 3)), np.ones((n_est, 1))], axis=1)
    q = quat_normalize(quat_multiply(q, dq))
    axis = rng.normal(size=3)
    angle = rng.uniform(0, np.pi)
    r_world = np.concatenate([np.sin(angle / 2) * axis / np.linalg.norm(axis), [np.cos(angle / 2)]])
    t_world = rng.uniform(-10, 10, size=3)
    rb = np.broadcast_to(r_world, (n_est, 4))
    est = Trajectory(
        quat_rotate(rb, p) + t_world,
        quat_normalize(quat_multiply(rb, q)),
        t_est_true_ns + int(round(time_offset_s * 1e9)),
        "synthetic estimate",
    )
    return ref, est, SyntheticTruth(time_offset_s, r_world, t_world, jump_time, jump)
