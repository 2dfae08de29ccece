"""How well the fit's poses determine an alignment (:class:`Conditioning`), and the
``alignment_degenerate`` warnings when they leave its rotation or scale undetermined within the
noise."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from slameval.core.errors import ResultWarning
from slameval.core.fits import Fit, float_resolution, normalised_weights, residual_norms

# A fit is degenerate when its poses lie closer (RMS) to a rotation axis than DEGENERACY_FACTOR
# times the fit's residual noise, or span less than that about their centroid for the scale:
# a turn of 1 / DEGENERACY_FACTOR rad (29 deg), or a scale change of 50 %, would then only
# double the fit's mean squared residual.
DEGENERACY_FACTOR = 2.0
SLACK_LIMIT_DEG = float(np.degrees(1.0 / DEGENERACY_FACTOR))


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


def conditioning(method: str, est: np.ndarray, ref: np.ndarray, fit: Fit,
                 weights: np.ndarray | None = None) -> Conditioning:
    """The :class:`Conditioning` of ``fit`` (R, s, mu_est, mu_ref) on the positions it used."""
    n = len(ref)
    w = np.full(n, 1.0 / n) if weights is None else normalised_weights(weights)
    mu = w @ ref
    dr = ref - mu
    sv = np.zeros(3)  # fewer than 3 poses (posyaw) have fewer singular values: the others are 0
    found = np.linalg.svd(dr * np.sqrt(w)[:, None], compute_uv=False)
    sv[: len(found)] = found
    extent = float(np.sqrt(np.sum(sv**2)))
    r = residual_norms(fit, est, ref)
    residual = float(np.sqrt(w @ (r * r)))
    floor = float_resolution(est, ref, fit[1])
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
