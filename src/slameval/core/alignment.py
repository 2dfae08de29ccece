"""Aligning an estimate to the reference before measuring absolute errors.

Every method returns an :class:`Alignment`, the similarity ``p -> s R p + t`` it applies to
the estimate (orientations -> R q), with the number of pose pairs it was estimated from.

- ``none``: identity.
- ``origin``: the estimate's first pose moved onto the reference's first pose (T = Q_0 P_0^-1).
- ``scale``: only the Sim(3) scale of Umeyama's solution, p -> s p (evo's ``-s`` alone).
- ``se3`` / ``sim3``: Umeyama (1991) least squares, with the reflection fix.
- ``posyaw``: rotation about z (gravity) and translation, 4 DoF, as rpg_trajectory_evaluation.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from slameval.core.errors import SlamevalError, warn
from slameval.core.options import check_options, option
from slameval.core.rotations import matrix_to_quat, quat_premultiply, quat_to_matrix
from slameval.core.trajectory import Trajectory

ALIGN_METHODS = ("none", "origin", "scale", "se3", "sim3", "posyaw")
METHOD_TITLES = {
    "none": "not aligned",
    "origin": "origin alignment",
    "scale": "Sim(3) scale only",
    "se3": "SE(3) Umeyama alignment",
    "sim3": "Sim(3) Umeyama alignment",
    "posyaw": "position + yaw alignment",
}


@dataclass(frozen=True)
class Alignment:
    """p -> s R p + t applied to the estimate. Applied as ``s R (p - pivot_est) + pivot_ref``
    (the same map) so that large coordinates (UTM) lose no precision."""

    method: str
    rotation: np.ndarray
    translation: np.ndarray
    scale: float
    n_used: int
    pivot_est: np.ndarray = field(default_factory=lambda: np.zeros(3), repr=False)
    pivot_ref: np.ndarray | None = field(default=None, repr=False)

    @property
    def title(self) -> str:
        return METHOD_TITLES[self.method]

    def apply(self, traj: Trajectory) -> Trajectory:
        """The estimate moved by this alignment."""
        if self.method == "none":
            return traj
        pivot_ref = self.translation if self.pivot_ref is None else self.pivot_ref
        p = (traj.positions - self.pivot_est) @ (self.scale * self.rotation).T
        p += pivot_ref
        q = m = None
        if traj.orientations_xyzw is not None:
            q = quat_premultiply(matrix_to_quat(self.rotation[None])[0], traj.orientations_xyzw)
        if traj.rotation_matrices is not None:
            m = self.rotation @ traj.rotation_matrices
        return traj.with_poses(p, q, m)

    def to_dict(self) -> dict[str, Any]:
        return {
            "method": self.method,
            "rotation": self.rotation.tolist(),
            "translation": self.translation.tolist(),
            "scale": self.scale,
            "n_used": self.n_used,
        }


def identity(n_used: int = 0) -> Alignment:
    return Alignment("none", np.eye(3), np.zeros(3), 1.0, n_used)


def align_umeyama(est: np.ndarray, ref: np.ndarray, with_scale: bool) -> Alignment:
    """Umeyama's closed form: argmin over (s, R, t) of sum |ref_i - (s R est_i + t)|^2.

    cov = (1/n) sum (ref_i - mu_ref)(est_i - mu_est)^T = U D V^T,
    R = U S V^T with S = diag(1, 1, sign(det U det V)), s = tr(D S) / var(est), t = mu_ref - s R mu_est.
    """
    n = len(est)
    method = "sim3" if with_scale else "se3"
    if n < 3:
        raise SlamevalError(f"{method} alignment needs at least 3 matched poses, got {n}")
    mu_e, mu_r = est.mean(axis=0), ref.mean(axis=0)
    de, dr = est - mu_e, ref - mu_r
    var_e = float(np.mean(np.einsum("ij,ij->i", de, de)))
    if var_e == 0.0:
        raise SlamevalError(f"{method} alignment is undefined: all {n} estimate positions are equal")
    cov = dr.T @ de / n
    u, d, vt = np.linalg.svd(cov)
    s_diag = np.ones(3)
    if np.linalg.det(u) * np.linalg.det(vt) < 0:
        s_diag[2] = -1.0
    if d[1] <= 1e-12 * d[0]:
        warn(
            f"{method} alignment: the {n} positions are (nearly) collinear, so the rotation "
            "about their line is not determined by the data"
        )
    rot = (u * s_diag) @ vt
    scale = float((d * s_diag).sum() / var_e) if with_scale else 1.0
    t = mu_r - scale * rot @ mu_e
    return Alignment(method, rot, t, scale, n, mu_e, mu_r)


def align_posyaw(est: np.ndarray, ref: np.ndarray) -> Alignment:
    """Rotation about z plus translation (no scale), least squares over the positions:
    theta = atan2(sum(de_x dr_y - de_y dr_x), sum(de_x dr_x + de_y dr_y)) on centred positions."""
    n = len(est)
    if n < 2:
        raise SlamevalError(f"posyaw alignment needs at least 2 matched poses, got {n}")
    mu_e, mu_r = est.mean(axis=0), ref.mean(axis=0)
    de, dr = est - mu_e, ref - mu_r
    a = float(np.sum(de[:, 0] * dr[:, 1] - de[:, 1] * dr[:, 0]))
    b = float(np.sum(de[:, 0] * dr[:, 0] + de[:, 1] * dr[:, 1]))
    if a == 0.0 and b == 0.0:
        raise SlamevalError("posyaw alignment is undefined: no horizontal motion in the matched poses")
    theta = np.arctan2(a, b)
    c, s = np.cos(theta), np.sin(theta)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return Alignment("posyaw", rot, mu_r - rot @ mu_e, 1.0, n, mu_e, mu_r)


def align_origin(ref: Trajectory, est: Trajectory) -> Alignment:
    """T = Q_0 P_0^-1 (rotation and translation), so the estimate's first pose lands on the
    reference's first pose; positions only: a translation."""
    ref_q, est_q = ref.orientations_xyzw, est.orientations_xyzw
    if ref_q is not None and est_q is not None:
        rq = quat_to_matrix(ref_q[:1])[0]
        re = quat_to_matrix(est_q[:1])[0]
        rot = rq @ re.T
    else:
        rot = np.eye(3)
    return Alignment("origin", rot, ref.positions[0] - rot @ est.positions[0], 1.0, 1,
                     est.positions[0].copy(), ref.positions[0].copy())


def align_option(default: str = "none") -> Any:
    """The ``align`` option of a metric (its default is the metric's)."""
    return option(default, "how the estimate is aligned to the reference", choices=ALIGN_METHODS, group="alignment")


def align_first_option() -> Any:
    """The ``align_first`` option of a metric."""
    return option(None, "estimate the alignment from the first N matched poses only", minimum=1, metavar="N",
                  group="alignment")


@dataclass(frozen=True)
class AlignOptions:
    """How the estimate is aligned: ``align`` the method, ``align_first`` the number of
    matched poses the fit uses (all when None)."""

    align: str = align_option()
    align_first: int | None = align_first_option()

    def __post_init__(self) -> None:
        check_options(self)


def align(method: str, ref: Trajectory, est: Trajectory, first_n: int | None = None) -> Alignment:
    """The alignment ``method`` of matched ``est`` onto ``ref``, estimated from the first
    ``first_n`` pairs (all when None)."""
    AlignOptions(method, first_n)  # validates both
    if method == "none":
        return identity(len(ref))
    if method == "origin":
        return align_origin(ref, est)
    n = len(ref) if first_n is None else min(first_n, len(ref))
    e, r = est.positions[:n], ref.positions[:n]
    if method == "posyaw":
        return align_posyaw(e, r)
    found = align_umeyama(e, r, with_scale=method in ("sim3", "scale"))
    if method == "scale":
        return Alignment("scale", np.eye(3), np.zeros(3), found.scale, n)
    return found
