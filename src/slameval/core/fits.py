"""Least-squares fits of matched positions: the transform p -> s R p + t taking the estimate's
positions onto the reference's, for the fitted alignment methods.

- ``scale``: only the Sim(3) scale of Umeyama's solution, p -> s p (evo's ``-s`` alone).
- ``se3`` / ``sim3``: Umeyama (1991) least squares, with the reflection fix.
- ``posyaw``: rotation about z (gravity) and translation, 4 DoF, as rpg_trajectory_evaluation.

A fit is the tuple (R, s, mu_est, mu_ref): p -> s R (p - mu_est) + mu_ref. Optional weights
make it a weighted fit (the robust kernels' IRLS, :mod:`slameval.core.robust_fit`).
"""

from __future__ import annotations

import numpy as np

from slameval.core.errors import SlamevalError

FITTED_METHODS = ("scale", "se3", "sim3", "posyaw")
MIN_PAIRS = {"scale": 3, "se3": 3, "sim3": 3, "posyaw": 2}
# the resolution of float64 coordinates, relative to their magnitude: the noise of an exact fit
FLOAT_RESOLUTION = 1e-12

Fit = tuple[np.ndarray, float, np.ndarray, np.ndarray]  # (R, s, mu_est, mu_ref)


def normalised_weights(weights: np.ndarray) -> np.ndarray:
    """W_i = w_i / sum w, divided by the largest weight first so that tiny weights (a robust
    kernel's, far beyond its scale) neither underflow the sum nor divide by zero."""
    top = float(weights.max())
    if not top > 0:
        raise SlamevalError("every weight of the alignment fit is 0: nothing to fit")
    w: np.ndarray = weights / top
    normalised: np.ndarray = w / w.sum()
    return normalised


def _umeyama(est: np.ndarray, ref: np.ndarray, with_scale: bool, weights: np.ndarray | None
             ) -> Fit:
    """(R, s, mu_est, mu_ref) of Umeyama's closed form: argmin over (s, R, t) of
    sum w_i |ref_i - (s R est_i + t)|^2 (w_i = 1 without ``weights``).

    With W_i = w_i / sum w: mu = sum W_i x_i, cov = sum W_i (ref_i - mu_ref)(est_i - mu_est)^T
    = U D V^T, R = U S V^T with S = diag(1, 1, sign(det U det V)), s = tr(D S) / var(est)
    (var = sum W_i |est_i - mu_est|^2), t = mu_ref - s R mu_est."""
    n = len(est)
    method = "sim3" if with_scale else "se3"
    if weights is None:
        mu_e, mu_r = est.mean(axis=0), ref.mean(axis=0)
        de, dr = est - mu_e, ref - mu_r
        var_e = float(np.mean(np.einsum("ij,ij->i", de, de)))
        cov = dr.T @ de / n
    else:
        w = normalised_weights(weights)
        mu_e, mu_r = w @ est, w @ ref
        de, dr = est - mu_e, ref - mu_r
        var_e = float(w @ np.einsum("ij,ij->i", de, de))
        cov = (dr * w[:, None]).T @ de
    if var_e == 0.0:
        raise SlamevalError(f"{method} alignment is undefined: all {n} estimate positions are equal")
    u, d, vt = np.linalg.svd(cov)
    s_diag = np.ones(3)
    if np.linalg.det(u) * np.linalg.det(vt) < 0:
        s_diag[2] = -1.0
    rot = (u * s_diag) @ vt
    scale = float((d * s_diag).sum() / var_e) if with_scale else 1.0
    return rot, scale, mu_e, mu_r


def _posyaw(est: np.ndarray, ref: np.ndarray, weights: np.ndarray | None
            ) -> Fit:
    """(R, 1, mu_est, mu_ref) of the rotation about z plus translation (no scale), (weighted)
    least squares over the positions: theta = atan2(sum w (de_x dr_y - de_y dr_x),
    sum w (de_x dr_x + de_y dr_y)) on centred positions (weighted centroids with ``weights``)."""
    if weights is None:
        mu_e, mu_r = est.mean(axis=0), ref.mean(axis=0)
        w: np.ndarray | float = 1.0
    else:
        w = normalised_weights(weights)
        mu_e, mu_r = w @ est, w @ ref
    de, dr = est - mu_e, ref - mu_r
    a = float(np.sum(w * (de[:, 0] * dr[:, 1] - de[:, 1] * dr[:, 0])))
    b = float(np.sum(w * (de[:, 0] * dr[:, 0] + de[:, 1] * dr[:, 1])))
    if a == 0.0 and b == 0.0:
        raise SlamevalError("posyaw alignment is undefined: no horizontal motion in the matched poses")
    theta = np.arctan2(a, b)
    c, s = np.cos(theta), np.sin(theta)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return rot, 1.0, mu_e, mu_r


def fit_positions(method: str, est: np.ndarray, ref: np.ndarray, weights: np.ndarray | None
         ) -> Fit:
    if method == "posyaw":
        return _posyaw(est, ref, weights)
    return _umeyama(est, ref, method in ("sim3", "scale"), weights)


def check_pairs(method: str, n: int) -> None:
    if n < MIN_PAIRS[method]:
        raise SlamevalError(f"{'sim3' if method == 'scale' else method} alignment needs at least "
                            f"{MIN_PAIRS[method]} matched poses, got {n}")


def residual_norms(fit: Fit, est: np.ndarray, ref: np.ndarray
                    ) -> np.ndarray:
    """|ref_i - (s R (est_i - mu_est) + mu_ref)| of a fit (R, s, mu_est, mu_ref)."""
    rot, scale, mu_e, mu_r = fit
    d = (est - mu_e) @ (scale * rot).T + (mu_r - ref)
    norms: np.ndarray = np.sqrt(np.einsum("ij,ij->i", d, d))
    return norms


def float_resolution(est: np.ndarray, ref: np.ndarray, scale: float) -> float:
    """The float resolution of the fit's coordinates (the residual of an exact fit):
    FLOAT_RESOLUTION times the largest |coordinate| of ``ref`` and of ``scale`` x ``est``."""
    return FLOAT_RESOLUTION * max(float(np.abs(ref).max()), float(np.abs(est).max() * scale), 1e-300)
