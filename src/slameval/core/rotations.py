"""Vectorised rotation algebra on unit quaternions in (x, y, z, w) order, Hamilton convention.

A quaternion array has shape (N, 4); q and -q are the same rotation. ``R(q) v`` rotates a
vector from the body frame into the world frame. All functions work on whole arrays at once.
"""

from __future__ import annotations

import numpy as np

# a stored quaternion whose norm is off 1 by more than this is reported (and normalised on reading)
QUAT_NORM_TOL = 1e-3


# |q| below this, its square is below the smallest normal float64 (precision lost), and
# components beyond ~1.3e154 overflow their squares to inf: such rows are scaled first
_SQUARE_SAFE = float(np.sqrt(np.finfo(np.float64).tiny))


def vector_norms(v: np.ndarray) -> np.ndarray:
    """|v_i| of the rows of ``v`` (N, 3): ``np.linalg.norm(v, axis=1)`` to the last bit (the
    same sum, (x^2 + y^2) + z^2), column by column, about 4x faster."""
    out = v[:, 0] * v[:, 0]
    out += v[:, 1] * v[:, 1]
    out += v[:, 2] * v[:, 2]
    norms: np.ndarray = np.sqrt(out, out=out)
    return norms


def quat_norm(q: np.ndarray) -> np.ndarray:
    """|q| row-wise: ``np.linalg.norm(q, axis=-1)`` to the last bit where the squared norm is a
    normal float64, and where it overflows or underflows, computed on the components divided
    by the largest |component| first, so that huge or tiny quaternions get their true norm
    (inf only where the norm itself is beyond float64, above ~1.8e308)."""
    with np.errstate(over="ignore", under="ignore"):  # such rows are computed again below
        norm: np.ndarray = np.linalg.norm(q, axis=-1)
    bad = _unsafe(norm)
    if bad.any():
        norm = np.array(norm, dtype=np.float64)  # the norm of one quaternion is a scalar
        scale = np.abs(q[bad]).max(axis=-1)
        with np.errstate(all="ignore"):  # zero rows: 0 / 0, and their norm stays 0
            scaled = q[bad] / scale[..., None]
            norm[bad] = np.where(scale > 0, scale * np.linalg.norm(scaled, axis=-1), scale)
    return norm


def quat_normalize(q: np.ndarray) -> np.ndarray:
    """q / |q| row-wise; rows whose squared norm overflows or underflows (components beyond
    ~1e154, or all below ~1e-154) are divided by their largest |component| first, so they
    give their unit quaternion, not zeros; every other row keeps ``q / np.linalg.norm(q)``'s
    bits. A zero row gives NaN."""
    with np.errstate(over="ignore", under="ignore"):
        norm = np.linalg.norm(q, axis=-1, keepdims=True)
    bad = _unsafe(norm[..., 0])
    if not bad.any():
        unit: np.ndarray = q / norm
        return unit
    with np.errstate(all="ignore"):  # the rows divided by 0 or inf here are computed again
        unit = np.asarray(q / norm)
        scaled = q[bad] / np.abs(q[bad]).max(axis=-1, keepdims=True)
        unit[bad] = scaled / np.linalg.norm(scaled, axis=-1, keepdims=True)
    return unit


def _unsafe(norm: np.ndarray) -> np.ndarray:
    """Where a norm computed from squares is not to be trusted (NaN included)."""
    ok: np.ndarray = (norm >= _SQUARE_SAFE) & (norm < np.inf)
    return ~ok


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """Inverse of a unit quaternion: (-x, -y, -z, w)."""
    out: np.ndarray = q.copy()
    out[..., :3] *= -1.0
    return out


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b (apply b first, then a)."""
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ],
        axis=-1,
    )


def quat_premultiply(r: np.ndarray, q: np.ndarray) -> np.ndarray:
    """r * q for one quaternion r (4,) and many q (N, 4): one (N, 4) @ (4, 4) product."""
    x, y, z, w = r
    left = np.array([[w, -z, y, x], [z, w, -x, y], [-y, x, w, z], [-x, -y, -z, w]])
    product: np.ndarray = q @ left.T
    return product


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R(q) v for unit quaternions q (N, 4) or (4,) and vectors v (N, 3)."""
    u = q[..., :3]
    w = q[..., 3:4]
    t = 2.0 * np.cross(u, v)
    rotated: np.ndarray = v + w * t + np.cross(u, t)
    return rotated


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (N, 3, 3) of unit quaternions (N, 4)."""
    x, y, z, w = np.moveaxis(q, -1, 0)
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    m = np.empty(q.shape[:-1] + (3, 3))
    m[..., 0, 0] = 1 - 2 * (yy + zz)
    m[..., 0, 1] = 2 * (xy - wz)
    m[..., 0, 2] = 2 * (xz + wy)
    m[..., 1, 0] = 2 * (xy + wz)
    m[..., 1, 1] = 1 - 2 * (xx + zz)
    m[..., 1, 2] = 2 * (yz - wx)
    m[..., 2, 0] = 2 * (xz - wy)
    m[..., 2, 1] = 2 * (yz + wx)
    m[..., 2, 2] = 1 - 2 * (xx + yy)
    return m


def matrix_to_quat(m: np.ndarray) -> np.ndarray:
    """Unit quaternions (N, 4) of rotation matrices (N, 3, 3), w >= 0.

    Shepperd's method: each row uses the largest of w, x, y, z as pivot, so the result is
    accurate for every rotation; the quaternion is normalised at the end.
    """
    m = np.asarray(m, dtype=np.float64)
    tr = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    diag = np.stack([m[..., 0, 0], m[..., 1, 1], m[..., 2, 2], tr], axis=-1)
    pivot = np.argmax(diag, axis=-1)
    q = np.empty(m.shape[:-2] + (4,))
    # pivot w
    s = pivot == 3
    if np.any(s):
        r = m[s]
        t = 1.0 + r[:, 0, 0] + r[:, 1, 1] + r[:, 2, 2]
        q[s] = np.stack(
            [r[:, 2, 1] - r[:, 1, 2], r[:, 0, 2] - r[:, 2, 0], r[:, 1, 0] - r[:, 0, 1], t], axis=-1
        )
    for i in range(3):  # pivot x, y or z
        s = pivot == i
        if not np.any(s):
            continue
        j, k = (i + 1) % 3, (i + 2) % 3
        r = m[s]
        t = 1.0 + r[:, i, i] - r[:, j, j] - r[:, k, k]
        qi = np.empty((r.shape[0], 4))
        qi[:, i] = t
        qi[:, j] = r[:, j, i] + r[:, i, j]
        qi[:, k] = r[:, k, i] + r[:, i, k]
        qi[:, 3] = r[:, k, j] - r[:, j, k]
        q[s] = qi
    q = quat_normalize(q)
    return np.where(q[..., 3:4] < 0, -q, q)


def quat_angle(q: np.ndarray) -> np.ndarray:
    """Rotation angle in radians, in [0, pi]: 2 atan2(|(x, y, z)|, |w|) (accurate near 0 and pi)."""
    angle: np.ndarray = 2.0 * np.arctan2(np.linalg.norm(q[..., :3], axis=-1), np.abs(q[..., 3]))
    return angle


def relative_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """angle(a^-1 b) in radians, in [0, pi], for unit quaternions a, b (..., 4) (broadcast):
    bit for bit ``quat_angle(quat_multiply(quat_conjugate(a), b))``, computed on contiguous
    components without building the product quaternions."""
    ax, ay, az, aw = np.ascontiguousarray(np.moveaxis(a, -1, 0))
    bx, by, bz, bw = np.ascontiguousarray(np.moveaxis(b, -1, 0))
    x = aw * bx - ax * bw - ay * bz + az * by
    y = aw * by + ax * bz - ay * bw - az * bx
    z = aw * bz - ax * by + ay * bx - az * bw
    w = aw * bw + ax * bx + ay * by + az * bz
    angle: np.ndarray = 2.0 * np.arctan2(np.sqrt(x * x + y * y + z * z), np.abs(w))
    return angle


def step_angles(q: np.ndarray) -> np.ndarray:
    """Rotation angle (rad) from each quaternion to the next: angle(q_i^-1 q_{i+1}), N - 1 values."""
    return relative_angle(q[:-1], q[1:])


def quat_slerp(q0: np.ndarray, q1: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Spherical linear interpolation from q0 (t = 0) to q1 (t = 1) along the shorter arc."""
    dot = np.sum(q0 * q1, axis=-1)
    q1 = np.where(dot[..., None] < 0, -q1, q1)
    dot = np.abs(dot)
    t = np.asarray(t, dtype=np.float64)[..., None]
    theta = np.arccos(np.clip(dot, -1.0, 1.0))[..., None]
    sin_theta = np.sin(theta)
    small = sin_theta < 1e-12
    safe = np.where(small, 1.0, sin_theta)
    w0 = np.where(small, 1.0 - t, np.sin((1.0 - t) * theta) / safe)
    w1 = np.where(small, t, np.sin(t * theta) / safe)
    return quat_normalize(w0 * q0 + w1 * q1)


def interpolate_poses(
    positions: np.ndarray, quats_xyzw: np.ndarray | None, i0: np.ndarray, i1: np.ndarray, frac: np.ndarray
) -> tuple[np.ndarray, np.ndarray | None]:
    """Poses a fraction ``frac`` in [0, 1] of the way from poses ``i0`` to ``i1``: positions
    linearly, rotations by slerp; at frac = 0 the pose at ``i0`` exactly."""
    p = positions[i0] + frac[:, None] * (positions[i1] - positions[i0])
    if quats_xyzw is None:
        return p, None
    q = quats_xyzw[i0].copy()
    mid = frac > 0
    if mid.any():
        q[mid] = quat_slerp(quats_xyzw[i0[mid]], quats_xyzw[i1[mid]], frac[mid])
    return p, q


def orthonormalize(m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nearest rotation matrices (polar decomposition U V^T) and each input's distance from one.

    Returns ``(rotations, deviation)`` where deviation = max |M^T M - I| per matrix, and
    det(M) <= 0 gives deviation = inf (a reflection or a singular matrix is no rotation), as
    does a matrix so large (~1e154) that M^T M overflows.
    """
    u, _, vt = np.linalg.svd(m)
    r = u @ vt
    det = np.linalg.det(r)
    flip = det < 0
    if np.any(flip):
        u[flip, :, 2] *= -1.0
        r[flip] = u[flip] @ vt[flip]
    with np.errstate(over="ignore", invalid="ignore"):  # such matrices get deviation inf below
        gram = np.swapaxes(m, -1, -2) @ m - np.eye(3)
        deviation = np.abs(gram).max(axis=(-1, -2))
        bad = ~(np.linalg.det(m) > 0) | ~(deviation < np.inf)  # NaN too
    deviation = np.where(bad, np.inf, deviation)
    return r, deviation


def euler_sxyz(m: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (rad), shape (N, 3), of rotation matrices (N, 3, 3) in the static-axes
    x-y-z convention, R = Rz(yaw) Ry(pitch) Rx(roll):
    roll = atan2(R21, R22), pitch = atan2(-R20, hypot(R00, R10)), yaw = atan2(R10, R00).
    At gimbal lock (hypot(R00, R10) ~ 0) yaw is 0 and roll = atan2(-R12, R11)."""
    m = np.asarray(m, dtype=np.float64)
    cy = np.hypot(m[:, 0, 0], m[:, 1, 0])
    locked = cy < 4 * np.finfo(np.float64).eps
    out = np.empty((len(m), 3))
    out[:, 0] = np.where(locked, np.arctan2(-m[:, 1, 2], m[:, 1, 1]), np.arctan2(m[:, 2, 1], m[:, 2, 2]))
    out[:, 1] = np.arctan2(-m[:, 2, 0], cy)
    out[:, 2] = np.where(locked, 0.0, np.arctan2(m[:, 1, 0], m[:, 0, 0]))
    return out


def quat_euler_sxyz(q: np.ndarray) -> np.ndarray:
    """:func:`euler_sxyz` of unit quaternions (N, 4) (x, y, z, w) without building matrices:
    roll = atan2(2(wx + yz), 1 - 2(x^2 + y^2)), pitch = atan2(2(wy - xz), hypot of the matrix's
    first column), yaw = atan2(2(wz + xy), 1 - 2(y^2 + z^2)); at gimbal lock as euler_sxyz."""
    x, y, z, w = (np.asarray(q, dtype=np.float64)[:, i] for i in range(4))
    r00, r10, r20 = 1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)
    cy = np.hypot(r00, r10)
    locked = cy < 4 * np.finfo(np.float64).eps
    out = np.empty((len(x), 3))
    out[:, 0] = np.where(locked, np.arctan2(-2 * (y * z - w * x), 1 - 2 * (x * x + z * z)),
                         np.arctan2(2 * (y * z + w * x), 1 - 2 * (x * x + y * y)))
    out[:, 1] = np.arctan2(-r20, cy)
    out[:, 2] = np.where(locked, 0.0, np.arctan2(r10, r00))
    return out


def axis_quat(axis: int, angle: np.ndarray) -> np.ndarray:
    """Quaternions (N, 4) of rotations by ``angle`` (rad) about the coordinate axis ``axis``
    (0 x, 1 y, 2 z)."""
    angle = np.asarray(angle, dtype=np.float64)
    out = np.zeros(angle.shape + (4,))
    out[..., axis] = np.sin(angle / 2)
    out[..., 3] = np.cos(angle / 2)
    return out


def quat_log(q: np.ndarray) -> np.ndarray:
    """Log of unit quaternions (..., 4) xyzw: the rotation vectors (..., 3), the angle
    2 atan2(|v|, w) in [0, pi] (rad) along the vector part v (2 v near the identity)."""
    q = np.where(q[..., 3:4] < 0, -q, q)  # w >= 0: the angle at most pi
    v = q[..., :3]
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, q[..., 3:4])
    factor = np.where(s > 1e-12, angle / np.where(s > 1e-12, s, 1.0), 2.0)
    out: np.ndarray = v * factor
    return out


def quat_exp(w: np.ndarray) -> np.ndarray:
    """Exp of one rotation vector (3,) (rad) as a unit quaternion (4,) xyzw."""
    angle = float(np.linalg.norm(w))
    if angle < 1e-12:
        return quat_normalize(np.concatenate([w / 2, [1.0]]))
    return np.concatenate([np.sin(angle / 2) * w / angle, [np.cos(angle / 2)]])


def skew(v: np.ndarray) -> np.ndarray:
    """The cross-product matrices [v]x of vectors (N, 3): (N, 3, 3)."""
    z = np.zeros(len(v))
    return np.stack([np.stack([z, -v[:, 2], v[:, 1]], -1), np.stack([v[:, 2], z, -v[:, 0]], -1),
                     np.stack([-v[:, 1], v[:, 0], z], -1)], axis=1)
