"""Normalized estimation error squared (NEES): is the estimator's covariance honest?

For each matched pose, NEES = e^T C^-1 e with e the error and C the covariance the estimator
reported for that pose. When the errors are drawn from those covariances, NEES follows a
chi-square distribution with 3 degrees of freedom: its mean is 3, and 95 % of the poses lie
between the 2.5 % and 97.5 % quantiles of chi2(3) (0.2158 and 9.348). A mean above 3 says the
estimator is overconfident, below 3 that it is too cautious.

Frames (the estimate's covariances are as read: :class:`slameval.core.trajectory.Trajectory`):

- position: e = p_est_aligned - p_ref, in the reference frame. The estimate's
  ``position_cov`` P is in the estimate's own world frame; the alignment p -> s R p + t moves
  it into the reference frame: P_ref = s^2 R P R^T (s = 1 but for sim3 and scale).
- orientation: e = Log(R_est_aligned^T R_ref), the rotation vector (rad) taking the aligned
  estimate's orientation to the reference's, in the estimate's body frame (R_ref =
  R_est Exp(e)), as ``orientation_cov`` is taken (ov_eval's convention; the readers turn ROS's
  parent-frame covariance into it). A body-frame covariance does not change with the world
  frame, so the alignment leaves it as it is.

A pose whose covariance is singular (a planar estimator's zero z variance, say) has no NEES
of 3 degrees of freedom: it is left out and counted (``n_singular``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from slameval.core.errors import ResultWarning
from slameval.core.rotations import quat_conjugate, quat_multiply
from slameval.core.trajectory import Trajectory

# a covariance whose smallest eigenvalue is at most this fraction of its largest is singular
SINGULAR_RATIO = 1e-12


def chi2_3_cdf(x: float) -> float:
    """P(X <= x) for X ~ chi-square with 3 degrees of freedom: erf(sqrt(x/2)) - sqrt(2x/pi) exp(-x/2)."""
    if x <= 0.0:
        return 0.0
    return math.erf(math.sqrt(x / 2.0)) - math.sqrt(2.0 * x / math.pi) * math.exp(-x / 2.0)


def chi2_3_quantile(p: float) -> float:
    """The x with chi2_3_cdf(x) = p (0 < p < 1), by bisection to float64 resolution."""
    lo, hi = 0.0, 1.0
    while chi2_3_cdf(hi) < p:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        lo, hi = (mid, hi) if chi2_3_cdf(mid) < p else (lo, mid)
    return 0.5 * (lo + hi)


# the two-sided 95 % bounds of chi2(3), solved once: (0.2158, 9.348)
CHI2_3_BOUNDS_95 = (chi2_3_quantile(0.025), chi2_3_quantile(0.975))


@dataclass(frozen=True)
class NeesStats:
    """The NEES of one part (position or orientation): ``values`` per pose (NaN where the
    covariance is singular), their ``mean`` and the fraction ``frac_outside_95`` of them below
    or above CHI2_3_BOUNDS_95, over the ``n`` poses with a regular covariance."""

    values: np.ndarray = field(repr=False)
    mean: float
    frac_outside_95: float
    n: int
    n_singular: int

    def to_dict(self) -> dict[str, Any]:
        return {"mean": self.mean, "frac_outside_95": self.frac_outside_95, "n": self.n,
                "n_singular": self.n_singular}


@dataclass(frozen=True)
class Nees:
    """Position and orientation NEES (None for a part the estimate has no covariance for, or
    whose covariances are all singular), and warnings about what was left out."""

    position: NeesStats | None
    orientation: NeesStats | None
    warnings: tuple[ResultWarning, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {"position": None if self.position is None else self.position.to_dict(),
                "orientation": None if self.orientation is None else self.orientation.to_dict(),
                "bounds_95": list(CHI2_3_BOUNDS_95), "warnings": [w.to_dict() for w in self.warnings]}


def nees(ref: Trajectory, est_aligned: Trajectory, alignment_rotation: np.ndarray,
         alignment_scale: float) -> Nees | None:
    """The NEES of the matched, aligned estimate ``est_aligned`` against ``ref`` (pose i with
    pose i), the alignment being p -> ``alignment_scale`` ``alignment_rotation`` p + t; None
    when the estimate carries no covariances. Frames: see the module docstring."""
    if len(ref) != len(est_aligned):
        raise ValueError(f"matched trajectories needed, got {len(ref)} and {len(est_aligned)} poses")
    if not est_aligned.has_covariances:
        return None
    warnings: list[ResultWarning] = []
    position = orientation = None
    if est_aligned.position_cov is not None:
        r = np.asarray(alignment_rotation, dtype=np.float64)
        cov = (alignment_scale ** 2) * (r @ est_aligned.position_cov @ r.T)
        position = _stats(est_aligned.positions - ref.positions, cov, "position", warnings)
    q_est, q_ref = est_aligned.orientations_xyzw, ref.orientations_xyzw
    if est_aligned.orientation_cov is not None and q_est is not None:
        if q_ref is None:
            warnings.append(ResultWarning("nees_no_reference_orientation", "the reference has positions only: no "
                                          "orientation NEES"))
        else:
            error = rotation_vectors(quat_multiply(quat_conjugate(q_est), q_ref))
            orientation = _stats(error, est_aligned.orientation_cov, "orientation", warnings)
    return Nees(position, orientation, tuple(warnings))


def rotation_vectors(q_xyzw: np.ndarray) -> np.ndarray:
    """Log of unit quaternions (N, 4): rotation vectors (N, 3), angle in [0, pi] (rad) times
    the unit axis; 2 v near the identity (v the vector part)."""
    q = np.where(q_xyzw[:, 3:4] < 0, -q_xyzw, q_xyzw)  # w >= 0: the angle at most pi
    v = q[:, :3]
    s = np.linalg.norm(v, axis=1)
    angle = 2.0 * np.arctan2(s, q[:, 3])
    factor = np.where(s > 1e-12, angle / np.where(s > 1e-12, s, 1.0), 2.0)
    out: np.ndarray = v * factor[:, None]
    return out


def _stats(error: np.ndarray, cov: np.ndarray, part: str, warnings: list[ResultWarning]) -> NeesStats | None:
    """e^T C^-1 e per pose from C's eigen decomposition (sum of (v_k . e)^2 / w_k), which also
    tells the singular covariances apart."""
    w, v = np.linalg.eigh(cov)
    along = np.einsum("nij,ni->nj", v, error)  # the error along each eigenvector
    # singular: a direction of (relatively) zero variance, or variances so small (subnormal,
    # 5e-324) that e^T C^-1 e is beyond float64
    regular = (w[:, 0] > SINGULAR_RATIO * w[:, 2]) & (w[:, 0] >= np.finfo(np.float64).tiny)
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        values = np.where(regular, (along ** 2 / np.where(regular[:, None], w, 1.0)).sum(axis=1), np.nan)
    regular &= np.isfinite(values)
    n_singular = int((~regular).sum())
    if n_singular:
        warnings.append(ResultWarning(
            f"nees_singular_{part}", f"{n_singular} of {len(cov)} {part} covariances are singular (a direction of "
            "zero variance, or variances too small for float64): those poses have no 3-dof NEES and are left out",
            n_singular=n_singular))
    if n_singular == len(cov):
        return None
    values = np.where(regular, values, np.nan)
    kept = values[regular]
    lo, hi = CHI2_3_BOUNDS_95
    outside = float(((kept < lo) | (kept > hi)).mean())
    return NeesStats(values, float(kept.mean()), outside, int(kept.size), n_singular)
