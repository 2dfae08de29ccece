"""The diagnosis's results (:func:`slameval.metrics.diagnosis.diagnose`): the jumps, the drift with
the error's trend and the sim3 scale drift, the noise level, the shares of the error's variance
each part explains, and the one line the terminal and the report open with."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

MAX_LINE_JUMPS = 3
WEAK_TREND_R2 = 0.3


@dataclass(frozen=True)
class JumpEvent:
    """A jump: ``index`` of the matched pose after its largest step, ``stamp_s`` the estimate's stamp
    there (None without stamps) and ``t_s`` the same in seconds from the reference's first stamp
    (None without stamps); ``size_m`` the error's net change (m), ``size_deg`` the rotation
    error's change (None without orientations); ``kind`` loop_closure, tracking_failure or
    unknown (see the module docstring); ``error_before_m`` / ``error_after_m`` the mean |e| over
    0.5 s before and after it; ``step_ratio`` its largest step in median steps."""

    index: int
    stamp_s: float | None
    t_s: float | None
    size_m: float
    size_deg: float | None
    kind: str
    error_before_m: float
    error_after_m: float
    step_ratio: float

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def where(self) -> str:
        """Where a person reads it: seconds from the reference's start, else the pose index."""
        return f"pose {self.index}" if self.t_s is None else f"{self.t_s:.2f} s"


@dataclass(frozen=True)
class ScaleDrift:
    """Sim(3) scale of the aligned estimate to the reference over sliding windows of
    ``window_m`` of path: ``n_windows`` windows, their ``min`` / ``max`` and ``range`` = max - min."""

    window_m: float
    n_windows: int
    min: float
    max: float
    range: float

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class ErrorTrend:
    """The least-squares line |e| ~ ``intercept_m`` + ``slope_m_per_m`` s through the error norms
    against the distance s travelled along the reference (m), and its ``r2``; ``weak`` when R^2
    is under WEAK_TREND_R2 (then no line is drawn)."""

    intercept_m: float
    slope_m_per_m: float
    r2: float

    @property
    def weak(self) -> bool:
        return self.r2 < WEAK_TREND_R2

    def fitted(self, distance_m: np.ndarray) -> np.ndarray:
        """The line's |e| (m) at ``distance_m``."""
        out: np.ndarray = self.intercept_m + self.slope_m_per_m * np.asarray(distance_m, dtype=np.float64)
        return out

    def to_dict(self) -> dict[str, Any]:
        return {"intercept_m": self.intercept_m, "slope_m_per_m": self.slope_m_per_m,
                "slope_pct": 100.0 * self.slope_m_per_m, "r2": self.r2, "weak": self.weak}

    def text(self) -> str:
        sign = "+" if self.slope_m_per_m >= 0 else "-"
        slope = f"{sign}{abs(100.0 * self.slope_m_per_m):.2g} m per 100 m"
        return f"error trend {slope} (R^2 {self.r2:.2f}{', weak' if self.weak else ''})"


@dataclass(frozen=True)
class Drift:
    """The drift from segment errors (see the module docstring): ``basis`` distance (``trans_pct``
    %, ``rot_deg_per_100m``) or time (``trans_m_per_s``, ``rot_deg_per_s``), over ``n_segments``
    segments of ``lengths`` (m or s: those some segment has); the rotation is None without
    orientations, everything None when no segment fits. ``share`` of the error variance (the
    slow part), the error's ``trend``, and the sim3 ``scale_drift``."""

    basis: str
    trans_pct: float | None
    rot_deg_per_100m: float | None
    trans_m_per_s: float | None
    rot_deg_per_s: float | None
    lengths: tuple[float, ...]
    n_segments: int
    share: float
    trend: ErrorTrend
    scale_drift: ScaleDrift | None

    def to_dict(self) -> dict[str, Any]:
        """The fields, and ``slope_pct``: the drift rate in % of distance (``trans_pct``) under the
        key earlier versions gave it, for the scripts that read it."""
        return {"basis": self.basis, "trans_pct": self.trans_pct, "slope_pct": self.trans_pct,
                "rot_deg_per_100m": self.rot_deg_per_100m,
                "trans_m_per_s": self.trans_m_per_s, "rot_deg_per_s": self.rot_deg_per_s,
                "lengths": list(self.lengths), "n_segments": self.n_segments, "share": self.share,
                "trend": self.trend.to_dict(),
                "scale_drift": None if self.scale_drift is None else self.scale_drift.to_dict()}

    def text(self) -> str:
        if not self.n_segments:
            return "drift: no segment fits the path"
        unit = "m" if self.basis == "distance" else "s"
        span = f"segments {_g(self.lengths[0])}-{_g(self.lengths[-1])} {unit}"
        if self.basis == "distance":
            out = f"drift {self.trans_pct:.2g} % of distance"
            if self.rot_deg_per_100m is not None:
                out += f", {self.rot_deg_per_100m:.2g} deg/100 m"
        else:
            out = f"drift {self.trans_m_per_s:.2g} m/s"
            if self.rot_deg_per_s is not None:
                out += f", {self.rot_deg_per_s:.2g} deg/s"
        out += f" ({span})"
        if self.scale_drift is not None:
            out += f", scale {self.scale_drift.min:.3f} .. {self.scale_drift.max:.3f}"
        return out


@dataclass(frozen=True)
class NoiseLevel:
    """The high-frequency error: ``rms_m`` of the error less its jumps and its moving mean over
    ``window_s`` seconds (or ``window_m`` metres without stamps), its ``share`` of the variance."""

    rms_m: float
    share: float
    window_s: float | None
    window_m: float | None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class Explained:
    """Shares of the error variance, each in [0, 1], adding up to 1: drift (the slow error),
    jumps, noise."""

    drift: float
    jumps: float
    noise: float

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class Diagnosis:
    """What kind of error it is (see the module docstring); ``dominant`` is None when the error
    does not vary."""

    dominant: str | None
    drift: Drift
    jumps: tuple[JumpEvent, ...]
    noise: NoiseLevel
    explained: Explained

    def to_dict(self) -> dict[str, Any]:
        return {"dominant": self.dominant, "drift": self.drift.to_dict(), "jumps": [j.to_dict() for j in self.jumps],
                "noise": self.noise.to_dict(), "explained": self.explained.to_dict()}

    def line(self) -> str:
        """One line for the text output: the dominant pattern first, at most MAX_LINE_JUMPS jumps
        (the largest) and how many more."""
        x = self.explained
        drift = self.drift.text()
        noise = f"noise {self.noise.rms_m:.2g} m RMS"
        n = len(self.jumps)
        if n:
            shown = sorted(largest(self.jumps, MAX_LINE_JUMPS), key=lambda j: j.index)
            listed = ", ".join(_jump_text(j) for j in shown)
            more = f" and {n - MAX_LINE_JUMPS} more" if n > MAX_LINE_JUMPS else ""
            jumps = f"{n} jump{'s' if n > 1 else ''} at {listed}{more}"
        else:
            jumps = "no jumps"
        trend = self.drift.trend.text()
        if self.dominant is None:
            return f"diagnosis: the error does not vary; {drift}; {jumps}"
        parts = {"drift": (drift, x.drift), "noise": (noise, x.noise), "jumps": (jumps, x.jumps)}
        head, share = parts.pop(self.dominant)
        rest = [f"{text} ({_pct(s)})" for _, (text, s) in parts.items()]
        return f"diagnosis: {head} explains {_pct(share)} of the error variance; " + "; ".join(rest) + f"; {trend}"


def largest(jumps: tuple[JumpEvent, ...], k: int) -> tuple[JumpEvent, ...]:
    """The ``k`` largest jumps by size (the first of equal ones first)."""
    return tuple(sorted(jumps, key=lambda j: -j.size_m)[:k])


def _g(x: float) -> str:
    return f"{x:.3g}"


def _pct(share: float) -> str:
    return f"{int(round(100 * share))} %"


def _jump_text(j: JumpEvent) -> str:
    deg = f", {j.size_deg:.2g} deg" if j.size_deg is not None else ""
    return f"{j.where()} ({j.size_m:.2g} m{deg}, {j.kind.replace('_', ' ')})"
