"""Normalized estimation error squared (NEES): is the estimator's covariance honest?

For each matched pose, NEES = e^T C^-1 e with e the error and C the covariance the estimator
reported for that pose. When the errors are drawn from those covariances, NEES follows a
chi-square distribution with d = 3 degrees of freedom: its mean is 3, and 95 % of the poses lie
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

Planar NEES (``planar``, 3 dof in x, y, yaw), given when some pose's 3-D position or
orientation covariance is singular and the estimate has both: a planar localiser (AMCL) reports
no z, roll or pitch variance. e = (e_x, e_y, e_yaw): the x and y of the position error above
(reference frame) and e_yaw the z component of the body-frame rotation error above (for motion
in the x-y plane, R_est^T R_ref = Rz(yaw_ref - yaw_est), so it is the yaw difference, wrapped
to (-pi, pi]); C = [[P_ref xx, P_ref xy, 0], [P_ref yx, P_ref yy, 0], [0, 0, O_zz]], the
marginal covariance of those three (the readers keep no position-rotation cross terms, so the
block between them is 0). A marginal of a Gaussian is Gaussian: NEES ~ chi2(3) again, over the
poses whose planar C is regular.

The chi-square distribution of any degrees of freedom (:func:`chi2_cdf`, :func:`chi2_quantile`)
also gives the bounds of the average NEES over N runs (:func:`anees_bounds_95`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from slameval.core.errors import ResultWarning
from slameval.core.rotations import quat_conjugate, quat_log, quat_multiply
from slameval.core.trajectory import Trajectory

# a covariance whose smallest eigenvalue is at most this fraction of its largest is singular
SINGULAR_RATIO = 1e-12


def chi2_cdf(x: float, dof: int) -> float:
    """P(X <= x) for X ~ chi-square with ``dof`` degrees of freedom: the regularised lower
    incomplete gamma function P(dof / 2, x / 2) (:func:`regularized_gamma_p`)."""
    if x <= 0.0:
        return 0.0
    return regularized_gamma_p(dof / 2.0, x / 2.0)


def regularized_gamma_p(a: float, x: float) -> float:
    """P(a, x) = gamma(a, x) / Gamma(a) (a > 0, x >= 0): its power series
    x^a e^-x / Gamma(a + 1) sum_n x^n / ((a + 1) ... (a + n)) for x < a + 1, else 1 - Q(a, x)
    with Q from its continued fraction (modified Lentz), both to float64 resolution."""
    if x <= 0.0:
        return 0.0
    log_front = -x + a * math.log(x) - math.lgamma(a)
    eps, tiny = 2.0 ** -52, 1e-300
    if x < a + 1.0:
        term = total = 1.0 / a
        n = 0
        while abs(term) > abs(total) * eps and n < 10_000:
            n += 1
            term *= x / (a + n)
            total += term
        return min(1.0, total * math.exp(log_front))
    # Q(a, x) = e^-x x^a / Gamma(a) * 1 / (x + 1 - a - 1 (1 - a) / (x + 3 - a - 2 (2 - a) / (x + 5 - a - ...)))
    b = x + 1.0 - a
    c, d = 1.0 / tiny, 1.0 / b
    h = d
    for i in range(1, 10_000):
        an = -i * (i - a)
        b += 2.0
        d = an * d + b
        d = tiny if abs(d) < tiny else d
        c = b + an / c
        c = tiny if abs(c) < tiny else c
        d = 1.0 / d
        step = d * c
        h *= step
        if abs(step - 1.0) <= eps:
            break
    return max(0.0, 1.0 - h * math.exp(log_front))


def chi2_quantile(p: float, dof: int) -> float:
    """The x with chi2_cdf(x, dof) = p (0 < p < 1), by bisection to float64 resolution."""
    lo, hi = 0.0, 1.0
    while chi2_cdf(hi, dof) < p:
        hi *= 2.0
    for _ in range(2000):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        lo, hi = (mid, hi) if chi2_cdf(mid, dof) < p else (lo, mid)
    return 0.5 * (lo + hi)


def anees_bounds_95(dof: int, n_runs: int = 1) -> tuple[float, float]:
    """The two-sided 95 % bounds of the average NEES over ``n_runs`` independent runs of
    ``dof`` degrees of freedom each: N ANEES ~ chi2(N d), so (chi2.ppf(0.025, N d) / N,
    chi2.ppf(0.975, N d) / N); one run: chi2(d)'s own 2.5 % and 97.5 % quantiles."""
    k = dof * n_runs
    return chi2_quantile(0.025, k) / n_runs, chi2_quantile(0.975, k) / n_runs


# the two-sided 95 % bounds of chi2(3), solved once: (0.2158, 9.348)
CHI2_3_BOUNDS_95 = anees_bounds_95(3)


@dataclass(frozen=True)
class NeesStats:
    """The NEES of one part (position, orientation, or planar x y yaw): ``values`` per pose
    (NaN where the covariance is singular), their ``mean`` and the fraction
    ``frac_outside_95`` of them below or above the 95 % bounds of chi2(``dof``), over the ``n``
    poses with a regular covariance."""

    values: np.ndarray = field(repr=False)
    mean: float
    frac_outside_95: float
    n: int
    n_singular: int
    dof: int = 3

    def to_dict(self) -> dict[str, Any]:
        return {"mean": self.mean, "frac_outside_95": self.frac_outside_95, "n": self.n,
                "n_singular": self.n_singular, "dof": self.dof}


@dataclass(frozen=True)
class Nees:
    """Position and orientation NEES (None for a part the estimate has no covariance for, or
    whose covariances are all singular), the planar NEES (x, y, yaw; None unless some 3-D
    covariance is singular: see the module docstring), and warnings about what was left out."""

    position: NeesStats | None
    orientation: NeesStats | None
    warnings: tuple[ResultWarning, ...] = ()
    planar: NeesStats | None = None

    def to_dict(self) -> dict[str, Any]:
        """``planar`` only when it was computed."""
        out = {"position": None if self.position is None else self.position.to_dict(),
               "orientation": None if self.orientation is None else self.orientation.to_dict(),
               "bounds_95": list(CHI2_3_BOUNDS_95), "warnings": [w.to_dict() for w in self.warnings]}
        if self.planar is not None:
            out["planar"] = self.planar.to_dict()
        return out

    def parts(self) -> dict[str, NeesStats]:
        """The parts computed, by name: position, orientation, planar."""
        found = {"position": self.position, "orientation": self.orientation, "planar": self.planar}
        return {k: v for k, v in found.items() if v is not None}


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
    found: dict[str, np.ndarray] = {}  # the NEES values of each part
    position_error, position_cov, orientation_error = _errors(ref, est_aligned, alignment_rotation, alignment_scale)
    if position_error is not None and position_cov is not None:
        found["position"] = nees_values(position_error, position_cov)
    if est_aligned.orientation_cov is not None and est_aligned.orientations_xyzw is not None:
        if orientation_error is None:
            warnings.append(ResultWarning("nees_no_reference_orientation", "the reference has positions only: no "
                                          "orientation NEES"))
        else:
            found["orientation"] = nees_values(orientation_error, est_aligned.orientation_cov)
    if (position_error is not None and position_cov is not None and orientation_error is not None
            and est_aligned.orientation_cov is not None and any(np.isnan(v).any() for v in found.values())):
        error = np.column_stack([position_error[:, :2], orientation_error[:, 2]])
        cov = np.zeros_like(position_cov)
        cov[:, :2, :2] = position_cov[:, :2, :2]
        cov[:, 2, 2] = est_aligned.orientation_cov[:, 2, 2]
        found["planar"] = nees_values(error, cov)
    note = "; the planar NEES in x, y, yaw is given" if "planar" in found else ""
    stats = {part: _stats(values, part, warnings, note if part != "planar" else "") for part, values in found.items()}
    return Nees(stats.get("position"), stats.get("orientation"), tuple(warnings), stats.get("planar"))


def _errors(ref: Trajectory, est_aligned: Trajectory, alignment_rotation: np.ndarray, alignment_scale: float
            ) -> tuple[np.ndarray | None, np.ndarray | None, np.ndarray | None]:
    """(position error (N, 3) and its covariance in the reference frame, orientation error
    (N, 3) in the body frame), each None where the estimate has no such covariance (the
    orientation error also when the reference has no orientations). Frames: the module's."""
    position_error = position_cov = orientation_error = None
    if est_aligned.position_cov is not None:
        r = np.asarray(alignment_rotation, dtype=np.float64)
        position_cov = (alignment_scale ** 2) * (r @ est_aligned.position_cov @ r.T)
        position_error = est_aligned.positions - ref.positions
    q_est, q_ref = est_aligned.orientations_xyzw, ref.orientations_xyzw
    if est_aligned.orientation_cov is not None and q_est is not None and q_ref is not None:
        orientation_error = quat_log(quat_multiply(quat_conjugate(q_est), q_ref))
    return position_error, position_cov, orientation_error


AXES = ("x", "y", "z", "roll", "pitch", "yaw")


def axis_errors(ref: Trajectory, est_aligned: Trajectory, alignment_rotation: np.ndarray,
                alignment_scale: float) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per axis, (error, standard deviation) (N,) each, of the matched, aligned estimate: x, y, z
    the position error p_est - p_ref (m) in the reference frame with sqrt of the diagonal of the
    rotated covariance; roll, pitch, yaw the components (rad) of the body-frame rotation error
    Log(R_est^T R_ref) about the body's x, y, z axes (the roll, pitch and yaw errors for small
    errors) with sqrt of the diagonal of ``orientation_cov``. Axes without a covariance are left
    out (empty without covariances)."""
    position_error, position_cov, orientation_error = _errors(ref, est_aligned, alignment_rotation, alignment_scale)
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    if position_error is not None and position_cov is not None:
        for k in range(3):
            out[AXES[k]] = (position_error[:, k], np.sqrt(np.maximum(position_cov[:, k, k], 0.0)))
    if orientation_error is not None and est_aligned.orientation_cov is not None:
        for k in range(3):
            out[AXES[3 + k]] = (orientation_error[:, k], np.sqrt(np.maximum(est_aligned.orientation_cov[:, k, k], 0.0)))
    return out


def nees_values(error: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """e^T C^-1 e per pose (N,) from C's eigen decomposition (sum of (v_k . e)^2 / w_k), NaN
    where C is singular: a direction of (relatively) zero variance, or variances so small
    (subnormal, 5e-324) that e^T C^-1 e is beyond float64."""
    w, v = np.linalg.eigh(cov)
    along = np.einsum("nij,ni->nj", v, error)  # the error along each eigenvector
    regular = (w[:, 0] > SINGULAR_RATIO * w[:, -1]) & (w[:, 0] >= np.finfo(np.float64).tiny)
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        values = np.where(regular, (along ** 2 / np.where(regular[:, None], w, 1.0)).sum(axis=1), np.nan)
    out: np.ndarray = np.where(np.isfinite(values), values, np.nan)
    return out


_PART_TEXT = {"position": "position", "orientation": "orientation", "planar": "planar (x, y, yaw)"}


def _stats(values: np.ndarray, part: str, warnings: list[ResultWarning], note: str = "") -> NeesStats | None:
    """The statistics of the NEES ``values`` (NaN: singular) of ``part``; a warning (``note``
    added to it) counts the singular ones; None when all are."""
    regular = np.isfinite(values)
    n_singular = int((~regular).sum())
    if n_singular:
        warnings.append(ResultWarning(
            f"nees_singular_{part}", f"{n_singular} of {len(values)} {_PART_TEXT[part]} covariances are singular (a "
            "direction of zero variance, or variances too small for float64): those poses have no 3-dof NEES and are "
            f"left out{note}", n_singular=n_singular))
    if n_singular == len(values):
        return None
    kept = values[regular]
    lo, hi = CHI2_3_BOUNDS_95
    outside = float(((kept < lo) | (kept > hi)).mean())
    return NeesStats(values, float(kept.mean()), outside, int(kept.size), n_singular)
