"""Robust alignment fits: iteratively reweighted least squares (IRLS) with a Huber or Cauchy
kernel around the weighted least-squares fit (:mod:`slameval.core.fits`), and what a robust fit
reports (:class:`RobustSummary`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from slameval.core.errors import SlamevalError
from slameval.core.fits import Fit, fit_positions, float_resolution, residual_norms
from slameval.core.stats import MAD_TO_SIGMA, median

# tuning constants in units of the residual scale (95 % efficiency under Gaussian noise)
ROBUST_TUNING = {"huber": 1.345, "cauchy": 2.3849}
ROBUST_MAX_ITERATIONS = 50
ROBUST_WEIGHT_TOL = 1e-6
DOWNWEIGHTED = 0.5  # a pose whose final weight is below this is reported as down-weighted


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
               ) -> tuple[Fit, np.ndarray, float, int, bool]:
    """Iteratively reweighted least squares: from the plain fit, weights from the residual norms
    of the current fit (:func:`kernel_weights`, c = ``scale_m`` or 1.4826 median |r_i|), the
    weighted fit again, until no weight changes by more than 1e-6 (at most 50 fits).
    Returns (fit, weights, c, iterations, converged). Raises :class:`SlamevalError` naming
    ``robust_scale`` when every weight falls below 0.5: a scale that small calls every pose an
    outlier, and the fit would only reweight them all by their residuals."""
    fit = fit_positions(method, est, ref, None)
    floor = float_resolution(est, ref, 1.0)
    weights = np.ones(len(est))
    c = scale_m or 0.0
    for iteration in range(1, ROBUST_MAX_ITERATIONS + 1):
        r = residual_norms(fit, est, ref)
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
        fit = fit_positions(method, est, ref, weights)
    return fit, weights, c, ROBUST_MAX_ITERATIONS, False
