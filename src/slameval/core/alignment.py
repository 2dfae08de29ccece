"""Aligning an estimate to the reference before measuring absolute errors.

Every method returns an :class:`Alignment`, the similarity ``p -> s R p + t`` it applies to
the estimate (orientations -> R q), with the number of pose pairs it was estimated from.

- ``none``: identity.
- ``origin``: the estimate's first pose moved onto the reference's first pose (T = Q_0 P_0^-1).
- ``scale``, ``se3``, ``sim3``, ``posyaw``: least-squares fits of the matched positions
  (:mod:`slameval.core.fits`).

Beyond evo (all off by default, so evo's numbers are unchanged):

- a window: the fit uses only the matched poses within ``t_start`` .. ``t_end``
  (seconds from the reference's first stamp as read, before any ``sync.t_start`` / ``sync.t_end`` crop),
  from ``skip`` seconds after the first matched pose on, then the first ``first``
  of them; the errors are still measured on all matched poses;
- a robust kernel (``robust`` huber or cauchy): iteratively reweighted least squares around the
  weighted fit (:mod:`slameval.core.robust_fit`);
- the fit's conditioning and, when the poses leave the rotation or the scale undetermined
  within the noise, an ``alignment_degenerate`` warning (:mod:`slameval.core.conditioning`).

This module holds the :class:`Alignment` value, its options (:class:`AlignOptions`), the fit's
window and :func:`align`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from slameval.core.conditioning import Conditioning, conditioning, degeneracy_warnings
from slameval.core.errors import ResultWarning, SlamevalError
from slameval.core.fits import FITTED_METHODS, MIN_PAIRS, Fit, check_pairs, fit_positions
from slameval.core.options import MAX_SECONDS, check_options, option
from slameval.core.rotations import matrix_to_quat, quat_premultiply, quat_to_matrix
from slameval.core.timestamps import saturating_add, seconds_to_ns
from slameval.core.trajectory import Trajectory

if TYPE_CHECKING:
    from slameval.core.robust_fit import RobustSummary

ALIGN_METHODS = ("none", "origin", "scale", "se3", "sim3", "posyaw")
ROBUST_KERNELS = ("none", "huber", "cauchy")  # the IRLS kernels of core.robust_fit, "none" a plain fit
METHOD_TITLES = {
    "none": "not aligned",
    "origin": "origin alignment",
    "scale": "Sim(3) scale only",
    "se3": "SE(3) Umeyama alignment",
    "sim3": "Sim(3) Umeyama alignment",
    "posyaw": "position + yaw alignment",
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


def _fitted(method: str, fit: Fit, n: int, **described: Any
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
    check_pairs(method, len(est))
    return _fitted(method, fit_positions(method, est, ref, None), len(est))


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
    check_pairs(method, n)
    summary = None
    weights = None
    if o.robust == "none":
        fit = fit_positions(method, e, r, None)
    else:
        from slameval.core.robust_fit import ROBUST_TUNING, RobustSummary, fit_robust  # only for a robust fit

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
