"""Aligning an estimate to the reference before measuring absolute errors.

Every method returns an :class:`Alignment`, the similarity ``p -> s R p + t`` it applies to
the estimate (orientations -> R q), with the number of pose pairs it was estimated from.

- ``none``: identity.
- ``origin``: the estimate's first pose moved onto the reference's first pose (T = Q_0 P_0^-1).
- ``scale``: only the Sim(3) scale of Umeyama's solution, p -> s p (evo's ``-s`` alone).
- ``se3`` / ``sim3``: Umeyama (1991) least squares, with the reflection fix.
- ``posyaw``: rotation about z (gravity) and translation, 4 DoF, as rpg_trajectory_evaluation.

Beyond evo (all off by default, so evo's numbers are unchanged):

- a window: the fit uses only the matched poses within ``t_start`` .. ``t_end``
  (seconds from the reference's first stamp as read, before any ``t_start`` / ``t_end`` crop),
  from ``skip`` seconds after the first matched pose on, then the first ``first``
  of them; the errors are still measured on all matched poses;
- a robust kernel (``robust`` huber or cauchy): iteratively reweighted least squares around the
  weighted fit (:func:`fit_robust`);
- the fit's conditioning (:class:`Conditioning`) and, when the poses leave the rotation or the
  scale undetermined within the noise, an ``alignment_degenerate`` :class:`ResultWarning`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from slameval.core.errors import ResultWarning, SlamevalError
from slameval.core.options import MAX_SECONDS, check_options, option
from slameval.core.rotations import matrix_to_quat, quat_premultiply, quat_to_matrix
from slameval.core.stats import MAD_TO_SIGMA, median
from slameval.core.timestamps import saturating_add, seconds_to_ns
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
FITTED_METHODS = ("scale", "se3", "sim3", "posyaw")
MIN_PAIRS = {"scale": 3, "se3": 3, "sim3": 3, "posyaw": 2}

ROBUST_KERNELS = ("none", "huber", "cauchy")
# tuning constants in units of the residual scale (95 % efficiency under Gaussian noise)
ROBUST_TUNING = {"huber": 1.345, "cauchy": 2.3849}
ROBUST_MAX_ITERATIONS = 50
ROBUST_WEIGHT_TOL = 1e-6
DOWNWEIGHTED = 0.5  # a pose whose final weight is below this is reported as down-weighted

# A fit is degenerate when its poses lie closer (RMS) to a rotation axis than DEGENERACY_FACTOR
# times the fit's residual noise, or span less than that about their centroid for the scale:
# a turn of 1 / DEGENERACY_FACTOR rad (29 deg), or a scale change of 50 %, would then only
# double the fit's mean squared residual.
DEGENERACY_FACTOR = 2.0
SLACK_LIMIT_DEG = float(np.degrees(1.0 / DEGENERACY_FACTOR))
# the resolution of float64 coordinates, relative to their magnitude: the noise of an exact fit
FLOAT_RESOLUTION = 1e-12


@dataclass(frozen=True)
class Conditioning:
    """How well the fit's poses determine it.

    ``singular_values_m``: the singular values of the centred reference positions the fit used,
    divided by sqrt(n) (sigma_k, the RMS extent along each principal axis, in m); with robust
    weights, of the weighted positions. ``extent_m`` = sqrt(sum sigma_k^2), their RMS distance
    from the centroid. ``residual_rms_m``: the fit's RMS residual |ref_i - (s R est_i + t)|
    (weighted likewise); ``noise_m`` the same, at least the float resolution of the coordinates.
    ``rotation_slack_deg``: for each principal axis (posyaw: for z only), the turn about it that
    doubles the fit's mean squared residual, noise / d_k with d_k the RMS distance of the
    positions from that axis (sqrt(extent^2 - sigma_k^2); posyaw: the horizontal extent),
    capped at 180 deg. ``extent_to_noise`` = extent_m / noise_m: a relative scale change of
    1 / extent_to_noise doubles the mean squared residual."""

    singular_values_m: tuple[float, float, float]
    extent_m: float
    residual_rms_m: float
    noise_m: float
    rotation_slack_deg: tuple[float, ...]
    axis_distance_m: tuple[float, ...]

    @property
    def sv_ratios(self) -> tuple[float, float]:
        """sigma_2 / sigma_1 and sigma_3 / sigma_1 (0 when all positions are equal)."""
        s1, s2, s3 = self.singular_values_m
        return (s2 / s1, s3 / s1) if s1 > 0 else (0.0, 0.0)

    @property
    def extent_to_noise(self) -> float:
        return self.extent_m / self.noise_m

    def to_dict(self) -> dict[str, Any]:
        return {
            "singular_values_m": list(self.singular_values_m),
            "sv_ratios": list(self.sv_ratios),
            "extent_m": self.extent_m,
            "residual_rms_m": self.residual_rms_m,
            "noise_m": self.noise_m,
            "axis_distance_m": list(self.axis_distance_m),
            "rotation_slack_deg": list(self.rotation_slack_deg),
            "extent_to_noise": self.extent_to_noise,
        }


@dataclass(frozen=True)
class RobustSummary:
    """What the robust fit did: ``kernel`` and its ``tuning`` constant k, the residual scale c
    (m; ``scale_from`` "mad": 1.4826 median_i |r_i|, the MAD of the residual norms about their
    ideal zero, else "given"), the ``iterations`` and whether the weights ``converged``; the final
    ``weights`` of the fit's poses and their indices into the matched poses, ``used_index``.
    Weights: Huber min(1, k c / |r|), Cauchy 1 / (1 + (|r| / (k c))^2)."""

    kernel: str
    tuning: float
    scale_m: float
    scale_from: str
    iterations: int
    converged: bool
    weights: np.ndarray = field(repr=False)
    used_index: np.ndarray = field(repr=False)
    used_stamps_s: np.ndarray | None = field(default=None, repr=False)

    @property
    def frac_weight_below_0_5(self) -> float:
        return float(np.mean(self.weights < DOWNWEIGHTED))

    def downweighted_runs(self) -> list[dict[str, Any]]:
        """The down-weighted poses as runs of consecutive fit poses: ``first``, ``last``
        (indices into the matched poses) and, with stamps, ``start_s`` / ``end_s`` (seconds
        from the reference's first stamp)."""
        low = self.weights < DOWNWEIGHTED
        edges = np.diff(np.concatenate([[False], low, [False]]).astype(np.int8))
        starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
        runs = []
        for a, b in zip(starts.tolist(), ends.tolist()):
            run: dict[str, Any] = {"first": int(self.used_index[a]), "last": int(self.used_index[b])}
            if self.used_stamps_s is not None:
                run.update(start_s=float(self.used_stamps_s[a]), end_s=float(self.used_stamps_s[b]))
            runs.append(run)
        return runs

    def to_dict(self) -> dict[str, Any]:
        return {
            "kernel": self.kernel,
            "tuning": self.tuning,
            "scale_m": self.scale_m,
            "scale_from": self.scale_from,
            "iterations": self.iterations,
            "converged": self.converged,
            "frac_weight_below_0_5": self.frac_weight_below_0_5,
            "n_downweighted": int(np.count_nonzero(self.weights < DOWNWEIGHTED)),
            "downweighted": self.downweighted_runs(),
        }


@dataclass(frozen=True)
class AlignWindow:
    """Which matched poses the fit used: the options that chose them (``t_start`` / ``t_end``
    in seconds from the reference's first stamp as read, ``skip`` seconds after the first
    matched pose, ``first`` the first N of those), ``n_used`` of ``n_matched``, and the span of
    the used poses (``start_s`` .. ``end_s``, seconds from the reference's first stamp; None
    without stamps)."""

    t_start: float | None
    t_end: float | None
    skip: float | None
    first: int | None
    masked: bool
    n_used: int
    n_matched: int
    start_s: float | None
    end_s: float | None

    @property
    def is_all(self) -> bool:
        """Whether the fit used every matched pose."""
        return self.n_used == self.n_matched

    def to_dict(self) -> dict[str, Any]:
        return {"t_start": self.t_start, "t_end": self.t_end, "skip": self.skip, "first": self.first,
                "masked": self.masked, "n_used": self.n_used, "n_matched": self.n_matched,
                "start_s": self.start_s, "end_s": self.end_s}


@dataclass(frozen=True)
class Alignment:
    """p -> s R p + t applied to the estimate. Applied as ``s R (p - pivot_est) + pivot_ref``
    (the same map) so that large coordinates (UTM) lose no precision. ``conditioning``,
    ``robust`` and ``window`` describe the fit (None for none and origin, ``robust`` None
    without a kernel); ``warnings`` holds an ``alignment_degenerate`` warning when the fit's
    poses leave it undetermined."""

    method: str
    rotation: np.ndarray
    translation: np.ndarray
    scale: float
    n_used: int
    pivot_est: np.ndarray = field(default_factory=lambda: np.zeros(3), repr=False)
    pivot_ref: np.ndarray | None = field(default=None, repr=False)
    conditioning: Conditioning | None = None
    robust: RobustSummary | None = None
    window: AlignWindow | None = None
    warnings: tuple[ResultWarning, ...] = ()

    @property
    def title(self) -> str:
        return METHOD_TITLES[self.method]

    @property
    def scale_warnings(self) -> tuple[ResultWarning, ...]:
        """The warnings about an undetermined scale (what matters to relative errors, which a
        rigid alignment does not change)."""
        return tuple(w for w in self.warnings if w.numbers.get("undetermined") == "scale")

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

    def describe_fit(self) -> list[str]:
        """Lines on how the alignment was fitted, when it was not plain least squares over every
        matched pose: its window (:func:`fit_choices`) and its robust kernel, each saying that
        the errors still cover every matched pose."""
        lines = []
        w = self.window
        if w is not None and not w.is_all:
            chosen = fit_choices(w.t_start, w.t_end, w.skip, w.first) + (["a mask"] if w.masked else [])
            origin = " (from the reference's first stamp)" if w.t_start is not None or w.t_end is not None else ""
            span = f", spanning {w.start_s:.6g} .. {w.end_s:.6g} s" if w.start_s is not None else ""
            lines.append(f"alignment fit: {', '.join(chosen) or 'all'}{origin}: {w.n_used} of the {w.n_matched} "
                         f"matched poses{span}; the errors cover all {w.n_matched}")
        rb = self.robust
        if rb is not None:
            low = rb.downweighted_runs()
            where = ""
            if low:
                shown = ", ".join(f"{r['first']}" if r["first"] == r["last"] else f"{r['first']}..{r['last']}"
                                  for r in low[:5])
                where = f" (matched poses {shown}{', ...' if len(low) > 5 else ''})"
            lines.append(f"robust fit: {rb.kernel} kernel (k {rb.tuning:g}), residual scale {rb.scale_m:.4g} m "
                         f"({'from the MAD' if rb.scale_from == 'mad' else 'given'}), {rb.iterations} iterations"
                         f"{'' if rb.converged else ' (not converged)'}: {100 * rb.frac_weight_below_0_5:.3g} % of "
                         f"the fit's poses weighted below 0.5{where}; the statistics cover all matched poses")
        return lines

    def to_dict(self) -> dict[str, Any]:
        return {
            "method": self.method,
            "rotation": self.rotation.tolist(),
            "translation": self.translation.tolist(),
            "scale": self.scale,
            "n_used": self.n_used,
            "window": None if self.window is None else self.window.to_dict(),
            "robust": None if self.robust is None else self.robust.to_dict(),
            "conditioning": None if self.conditioning is None else self.conditioning.to_dict(),
        }


def fit_choices(t_start: float | None = None, t_end: float | None = None, skip: float | None = None,
                first: int | None = None, robust: str | None = "none", robust_scale: float | None = None
                ) -> list[str]:
    """Short phrases of the alignment options that shape the fit, those set, in the order they
    apply: ``window 2 s .. end`` (``t_start`` .. ``t_end``, seconds from the
    reference's first stamp), ``first 3 s skipped`` (``skip``), ``first 50 poses``
    (``first``, of those), ``robust huber (scale 0.5 m)``. The bench's titles and
    :meth:`Alignment.describe_fit` both say them so."""
    parts = []
    if t_start is not None or t_end is not None:
        lo = "start" if t_start is None else f"{t_start:g} s"
        hi = "end" if t_end is None else f"{t_end:g} s"
        parts.append(f"window {lo} .. {hi}")
    if skip is not None:
        parts.append(f"first {skip:g} s skipped")
    if first is not None:
        parts.append(f"first {first} poses")
    if robust not in (None, "none"):
        scale = f" (scale {robust_scale:g} m)" if robust_scale is not None else ""
        parts.append(f"robust {robust}{scale}")
    return parts


def identity(n_used: int = 0) -> Alignment:
    return Alignment("none", np.eye(3), np.zeros(3), 1.0, n_used)


def _normalised(weights: np.ndarray) -> np.ndarray:
    """W_i = w_i / sum w, divided by the largest weight first so that tiny weights (a robust
    kernel's, far beyond its scale) neither underflow the sum nor divide by zero."""
    top = float(weights.max())
    if not top > 0:
        raise SlamevalError("every weight of the alignment fit is 0: nothing to fit")
    w: np.ndarray = weights / top
    normalised: np.ndarray = w / w.sum()
    return normalised


def _umeyama(est: np.ndarray, ref: np.ndarray, with_scale: bool, weights: np.ndarray | None
             ) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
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
        w = _normalised(weights)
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
            ) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
    """(R, 1, mu_est, mu_ref) of the rotation about z plus translation (no scale), (weighted)
    least squares over the positions: theta = atan2(sum w (de_x dr_y - de_y dr_x),
    sum w (de_x dr_x + de_y dr_y)) on centred positions (weighted centroids with ``weights``)."""
    if weights is None:
        mu_e, mu_r = est.mean(axis=0), ref.mean(axis=0)
        w: np.ndarray | float = 1.0
    else:
        w = _normalised(weights)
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


def _fit(method: str, est: np.ndarray, ref: np.ndarray, weights: np.ndarray | None
         ) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
    if method == "posyaw":
        return _posyaw(est, ref, weights)
    return _umeyama(est, ref, method in ("sim3", "scale"), weights)


def _check_pairs(method: str, n: int) -> None:
    if n < MIN_PAIRS[method]:
        raise SlamevalError(f"{'sim3' if method == 'scale' else method} alignment needs at least "
                            f"{MIN_PAIRS[method]} matched poses, got {n}")


def _fitted(method: str, fit: tuple[np.ndarray, float, np.ndarray, np.ndarray], n: int, **described: Any
            ) -> Alignment:
    """The :class:`Alignment` of a fit (R, s, mu_est, mu_ref) of ``method`` on ``n`` pairs
    (``scale``: s alone), with the fields that describe it (conditioning, robust, ...)."""
    rot, scale, mu_e, mu_r = fit
    if method == "scale":
        return Alignment("scale", np.eye(3), np.zeros(3), scale, n, **described)
    return Alignment(method, rot, mu_r - scale * rot @ mu_e, scale, n, mu_e, mu_r, **described)


def fit_alignment(method: str, est: np.ndarray, ref: np.ndarray) -> Alignment:
    """The plain least-squares alignment ``method`` (none or one of FITTED_METHODS) of the
    positions ``est`` onto ``ref``, over every pair, without the fit's conditioning and
    warnings (:func:`align` adds them): for a caller that only applies it, many times (the
    time offset's objective)."""
    if method == "none":
        return identity(len(est))
    if method not in FITTED_METHODS:
        raise SlamevalError(f"`align.method` {method} is not a least-squares fit: give none or "
                            f"{', '.join(FITTED_METHODS)}")
    _check_pairs(method, len(est))
    return _fitted(method, _fit(method, est, ref, None), len(est))


def _residual_norms(fit: tuple[np.ndarray, float, np.ndarray, np.ndarray], est: np.ndarray, ref: np.ndarray
                    ) -> np.ndarray:
    """|ref_i - (s R (est_i - mu_est) + mu_ref)| of a fit (R, s, mu_est, mu_ref)."""
    rot, scale, mu_e, mu_r = fit
    d = (est - mu_e) @ (scale * rot).T + (mu_r - ref)
    norms: np.ndarray = np.sqrt(np.einsum("ij,ij->i", d, d))
    return norms


def _resolution(est: np.ndarray, ref: np.ndarray, scale: float) -> float:
    """The float resolution of the fit's coordinates (the residual of an exact fit):
    FLOAT_RESOLUTION times the largest |coordinate| of ``ref`` and of ``scale`` x ``est``."""
    return FLOAT_RESOLUTION * max(float(np.abs(ref).max()), float(np.abs(est).max() * scale), 1e-300)


def kernel_weights(kernel: str, u: np.ndarray) -> np.ndarray:
    """IRLS weights of residuals ``u`` = |r| / c: Huber min(1, k / u), Cauchy 1 / (1 + (u / k)^2)."""
    k = ROBUST_TUNING[kernel]
    if kernel == "huber":
        w: np.ndarray = np.minimum(1.0, k / np.maximum(u, 1e-300))
        return w
    with np.errstate(over="ignore"):  # u far beyond k: the weight is 0
        cauchy: np.ndarray = 1.0 / (1.0 + (u / k) ** 2)
    return cauchy


def fit_robust(method: str, est: np.ndarray, ref: np.ndarray, kernel: str, scale_m: float | None
               ) -> tuple[tuple[np.ndarray, float, np.ndarray, np.ndarray], np.ndarray, float, int, bool]:
    """Iteratively reweighted least squares: from the plain fit, weights from the residual norms
    of the current fit (:func:`kernel_weights`, c = ``scale_m`` or 1.4826 median |r_i|), the
    weighted fit again, until no weight changes by more than 1e-6 (at most 50 fits).
    Returns (fit, weights, c, iterations, converged). Raises :class:`SlamevalError` naming
    ``robust_scale`` when every weight falls below 0.5: a scale that small calls every pose an
    outlier, and the fit would only reweight them all by their residuals."""
    fit = _fit(method, est, ref, None)
    floor = _resolution(est, ref, 1.0)
    weights = np.ones(len(est))
    c = scale_m or 0.0
    for iteration in range(1, ROBUST_MAX_ITERATIONS + 1):
        r = _residual_norms(fit, est, ref)
        c = scale_m if scale_m is not None else max(MAD_TO_SIGMA * median(r), floor)
        with np.errstate(over="ignore"):
            new = kernel_weights(kernel, r / c)
        if not new.max() >= DOWNWEIGHTED:
            default = max(MAD_TO_SIGMA * median(r), floor)
            raise SlamevalError(
                f"`align.robust_scale` {c:.3g} m is too small for residuals of {float(r.min()):.3g} .. "
                f"{float(r.max()):.3g} m: it gives every pose a {kernel} weight below {DOWNWEIGHTED:g} (the "
                f"largest {float(new.max()):.3g}), as if all were outliers; give a scale near the good poses' "
                f"residuals, or leave it out (the default, {MAD_TO_SIGMA:g} x the median residual, is "
                f"{default:.3g} m here)")
        change = float(np.abs(new - weights).max())
        weights = new
        if change < ROBUST_WEIGHT_TOL:
            return fit, weights, c, iteration, True
        fit = _fit(method, est, ref, weights)
    return fit, weights, c, ROBUST_MAX_ITERATIONS, False


def conditioning(method: str, est: np.ndarray, ref: np.ndarray, fit: tuple[np.ndarray, float, np.ndarray, np.ndarray],
                 weights: np.ndarray | None = None) -> Conditioning:
    """The :class:`Conditioning` of ``fit`` (R, s, mu_est, mu_ref) on the positions it used."""
    n = len(ref)
    w = np.full(n, 1.0 / n) if weights is None else _normalised(weights)
    mu = w @ ref
    dr = ref - mu
    sv = np.zeros(3)  # fewer than 3 poses (posyaw) have fewer singular values: the others are 0
    found = np.linalg.svd(dr * np.sqrt(w)[:, None], compute_uv=False)
    sv[: len(found)] = found
    extent = float(np.sqrt(np.sum(sv**2)))
    r = _residual_norms(fit, est, ref)
    residual = float(np.sqrt(w @ (r * r)))
    floor = _resolution(est, ref, fit[1])
    noise = max(residual, floor)
    if method == "posyaw":
        dist = np.array([np.sqrt(w @ (dr[:, 0] ** 2 + dr[:, 1] ** 2))])
    else:
        dist = np.sqrt(np.maximum(extent**2 - sv**2, 0.0))
    with np.errstate(divide="ignore"):
        slack = np.minimum(np.degrees(noise / dist), 180.0)
    return Conditioning((float(sv[0]), float(sv[1]), float(sv[2])), extent, residual, noise,
                        tuple(float(x) for x in slack), tuple(float(x) for x in dist))


def degeneracy_warnings(method: str, c: Conditioning, n: int) -> tuple[ResultWarning, ...]:
    """``alignment_degenerate`` warnings of a fit of ``method`` on ``n`` poses with conditioning
    ``c``: the rotation is undetermined about an axis when the positions lie closer to it (RMS)
    than twice the noise (its rotation slack exceeds 28.6 deg); the scale (sim3, scale) when
    the positions span less than twice the noise about their centroid."""
    out = []
    eps = c.residual_rms_m
    common = {"method": method, "n_used": n, "sv_ratios": list(c.sv_ratios), "extent_m": c.extent_m,
              "residual_rms_m": eps}
    limit = DEGENERACY_FACTOR * c.noise_m
    if method != "scale" and c.axis_distance_m[0] < limit:
        slack = max(c.rotation_slack_deg)
        turn = "any turn" if slack >= 180.0 else f"a turn of {slack:.3g} deg"
        if method == "posyaw":
            what = (f"the horizontal extent of its {n} reference positions ({c.axis_distance_m[0]:.3g} m RMS) is "
                    f"within twice the fit's residual ({eps:.3g} m RMS), so the yaw is undetermined")
        elif c.axis_distance_m[1] < limit:
            what = (f"its {n} reference positions span only {c.extent_m:.3g} m (RMS about their centroid), "
                    f"within twice the fit's residual ({eps:.3g} m RMS), so the rotation is undetermined")
        else:
            what = (f"its {n} reference positions lie on a line within the noise ({c.axis_distance_m[0]:.3g} m RMS "
                    f"off it, the fit's residual {eps:.3g} m RMS), so the rotation about that line is undetermined")
        out.append(ResultWarning(
            "alignment_degenerate",
            f"{method} alignment is degenerate: {what} ({turn} would only double the mean squared residual); "
            "fit on more poses or a wider window",
            undetermined="rotation", **common, axis_distance_m=c.axis_distance_m[0], rotation_slack_deg=slack,
            limit_deg=SLACK_LIMIT_DEG))
    if method in ("sim3", "scale") and c.extent_m < limit:
        out.append(ResultWarning(
            "alignment_degenerate",
            f"{method} alignment is degenerate: its {n} reference positions span only {c.extent_m:.3g} m (RMS about "
            f"their centroid), within twice the fit's residual ({eps:.3g} m RMS), so the scale is undetermined "
            f"(a change of {100.0 / c.extent_to_noise:.3g} % would only double the mean squared residual); "
            "fit on more poses or a wider window",
            undetermined="scale", **common, extent_to_noise=c.extent_to_noise, limit=DEGENERACY_FACTOR))
    return tuple(out)


@dataclass(frozen=True)
class AlignOptions:
    """How the estimate is aligned: ``method``, fitted to the matched pairs of a window:
    ``t_start`` / ``t_end`` in seconds from the reference's first stamp as read (before any
    ``sync.t_start`` / ``sync.t_end`` crop), from ``skip`` seconds after the first matched
    pose (a bootstrap), of those the ``first`` N (all when None), with the IRLS kernel
    ``robust`` and its residual scale ``robust_scale`` (m). A metric's options hold one as
    ``align``; ``align="se3"`` is short for ``align={"method": "se3"}``."""

    SHORTHAND: ClassVar[str] = "method"

    method: str = option("none", "how the estimate is aligned to the reference", choices=ALIGN_METHODS,
                         flag="--align", group="alignment")
    first: int | None = option(None, "estimate the alignment from the first N matched poses only (of the window)",
                               minimum=1, maximum=2**62, metavar="N", group="alignment")
    robust: str = option("none", "robust kernel of the alignment fit (IRLS); the errors still cover every matched "
                         "pose", choices=ROBUST_KERNELS, flag="--robust", group="alignment")
    robust_scale: float | None = option(None, "the robust kernel's residual scale (default: 1.4826 x the median "
                                        "residual norm)", positive=True, maximum=1e12, unit="m", metavar="M",
                                        flag="--robust-scale", group="alignment")
    t_start: float | None = option(None, "fit the alignment to poses from S seconds after the reference's first "
                                   "stamp (as read, before any --t-start crop)", minimum=0.0, maximum=MAX_SECONDS,
                                   unit="s", metavar="S", group="alignment")
    t_end: float | None = option(None, "fit the alignment to poses up to S seconds after the reference's first "
                                 "stamp (as read, before any --t-start crop)", minimum=0.0, maximum=MAX_SECONDS,
                                 unit="s", metavar="S", group="alignment")
    skip: float | None = option(None, "leave the first S seconds of the matched poses (a bootstrap) out of the "
                                "alignment fit", minimum=0.0, maximum=MAX_SECONDS, unit="s", metavar="S",
                                group="alignment")

    def __post_init__(self) -> None:
        check_options(self)
        if self.t_start is not None and self.t_end is not None and self.t_end <= self.t_start:
            raise SlamevalError(f"`align.t_end` ({self.t_end:g} s) must be after `align.t_start` ({self.t_start:g} s)")
        if self.robust_scale is not None and self.robust == "none":
            raise SlamevalError("`align.robust_scale` is the scale of a robust kernel: give `align.robust` huber or "
                                "cauchy too")
        if self.method not in FITTED_METHODS:
            used = [f"`align.{f}`" for f in ("robust", *_WINDOW_FIELDS) if getattr(self, f) not in (None, "none")]
            if used:
                verb = "shapes" if len(used) == 1 else "shape"
                raise SlamevalError(f"{' and '.join(used)} {verb} the alignment fit, but `align.method` {self.method} "
                                    f"fits nothing; use `align.method` {', '.join(FITTED_METHODS)}")

    @property
    def windowed(self) -> bool:
        """Whether a time window (t_start, t_end or skip) limits the fit."""
        return any(getattr(self, f) is not None for f in _WINDOW_FIELDS)


_WINDOW_FIELDS = ("t_start", "t_end", "skip")


def _fit_index(method: str, ref: Trajectory, o: AlignOptions, mask: np.ndarray | None,
               time_origin_ns: int | None) -> tuple[np.ndarray | None, AlignWindow]:
    """The indices of the matched pairs the fit uses (None: the first n, a slice) and the window."""
    n = len(ref)
    windowed = o.windowed
    stamps = ref.stamps_ns
    origin = None
    if stamps is not None and n:
        origin = int(stamps[0]) if time_origin_ns is None else int(time_origin_ns)
    if windowed and stamps is None:
        named = " and ".join(f"`align.{f}`" for f in _WINDOW_FIELDS if getattr(o, f) is not None)
        raise SlamevalError(f"{named} need timestamps, but the poses are matched by index (KITTI files without "
                            "times files); give the times files or use `align.first`")
    index: np.ndarray | None = None
    if windowed or mask is not None:
        keep = np.ones(n, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        if keep.shape != (n,):
            raise SlamevalError(f"the alignment mask has shape {keep.shape}, the matched poses are {n}")
        if windowed and stamps is not None and origin is not None:
            rel = stamps - origin
            if o.t_start is not None:
                keep = keep & (rel >= seconds_to_ns(o.t_start))
            if o.t_end is not None:
                keep = keep & (rel <= seconds_to_ns(o.t_end))
            if o.skip is not None:
                keep = keep & (stamps >= saturating_add(stamps[:1], seconds_to_ns(o.skip))[0])
        index = np.flatnonzero(keep)
        if o.first is not None:
            index = index[: o.first]
        n_used = len(index)
    else:
        n_used = n if o.first is None else min(o.first, n)
    if (windowed or mask is not None) and n_used < MIN_PAIRS[method]:
        raise SlamevalError(_window_message(o, mask is not None, n_used, n, method, ref, origin))
    span: tuple[float | None, float | None] = (None, None)
    if stamps is not None and origin is not None and n_used:
        a, b = (index[0], index[-1]) if index is not None else (0, n_used - 1)
        span = ((int(stamps[a]) - origin) / 1e9, (int(stamps[b]) - origin) / 1e9)
    window = AlignWindow(o.t_start, o.t_end, o.skip, o.first, mask is not None, n_used, n,
                         *span)
    return index, window


def _window_message(o: AlignOptions, masked: bool, n_used: int, n: int, method: str, ref: Trajectory,
                    origin: int | None) -> str:
    named = [f"`align.{f}` {getattr(o, f):g} s" for f in _WINDOW_FIELDS if getattr(o, f) is not None]
    if o.first is not None:
        named.append(f"`align.first` {o.first}")
    if masked:
        named.append("the mask")
    span = ""
    if ref.stamps_ns is not None and origin is not None and n:
        span = (f" (the matched poses span {(int(ref.stamps_ns[0]) - origin) / 1e9:.6g} .. "
                f"{(int(ref.stamps_ns[-1]) - origin) / 1e9:.6g} s from the reference's first stamp)")
    return (f"the alignment window ({', '.join(named)}) leaves {n_used} of the {n} matched poses{span}; "
            f"{method} alignment needs at least {MIN_PAIRS[method]}")


def first_stamp(traj: Trajectory) -> int | None:
    """The first stamp of ``traj`` (ns; None without stamps): the origin of the alignment
    window's seconds."""
    return None if traj.stamps_ns is None or len(traj) == 0 else int(traj.stamps_ns[0])


def align(method: str, ref: Trajectory, est: Trajectory, first: int | None = None, *, robust: str = "none",
          robust_scale: float | None = None, t_start: float | None = None, t_end: float | None = None,
          skip: float | None = None, mask: np.ndarray | None = None, time_origin_ns: int | None = None) -> Alignment:
    """The alignment ``method`` of matched ``est`` onto ``ref`` (the parameters are the fields
    of :class:`AlignOptions`; :func:`align_with` takes one whole).

    The fit uses the matched pairs within ``t_start`` .. ``t_end`` (seconds from
    ``time_origin_ns``, the reference's first stamp as read; default: the first matched
    reference stamp), from ``skip`` seconds after the first matched pose on, where ``mask``
    (boolean, one per pair) holds, and of those the ``first`` N (all when None). ``robust``
    huber or cauchy fits by IRLS (:func:`fit_robust`) with the residual scale ``robust_scale``
    (m; default from the MAD). The result carries the fit's conditioning and its
    ``alignment_degenerate`` warnings."""
    o = AlignOptions(method, first, robust, robust_scale, t_start, t_end, skip)  # validates all
    return align_with(o, ref, est, mask=mask, time_origin_ns=time_origin_ns)


def align_with(o: AlignOptions, ref: Trajectory, est: Trajectory, *, mask: np.ndarray | None = None,
               time_origin_ns: int | None = None) -> Alignment:
    """:func:`align` by the options ``o``."""
    method = o.method
    if method == "none":
        return identity(len(ref))
    if method == "origin":
        return align_origin(ref, est)
    index, window = _fit_index(method, ref, o, mask, time_origin_ns)
    if index is None:
        e, r = est.positions[: window.n_used], ref.positions[: window.n_used]
    else:
        e, r = est.positions[index], ref.positions[index]
    n = len(e)
    _check_pairs(method, n)
    summary = None
    weights = None
    if o.robust == "none":
        fit = _fit(method, e, r, None)
    else:
        fit, weights, c, iterations, converged = fit_robust(method, e, r, o.robust, o.robust_scale)
        used = np.arange(n) if index is None else index
        stamps_s = None
        if ref.stamps_ns is not None:
            origin = int(ref.stamps_ns[0]) if time_origin_ns is None else int(time_origin_ns)
            stamps_s = (ref.stamps_ns[used] - origin) / 1e9
        summary = RobustSummary(o.robust, ROBUST_TUNING[o.robust], c, "mad" if o.robust_scale is None else "given",
                                iterations, converged, weights, used, stamps_s)
    cond = conditioning(method, e, r, fit, weights)
    return _fitted(method, fit, n, conditioning=cond, robust=summary, window=window,
                   warnings=degeneracy_warnings(method, cond, n))
