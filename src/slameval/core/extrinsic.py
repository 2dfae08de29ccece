"""The body extrinsic X: the estimate's body frame in the reference's body frame (issue 21).

Model: an estimate that tracks another body (a camera, an IMU) than the reference (a marker
body, a GNSS antenna) is, up to noise, ``est(t) = W ref(t + d) X``, with W the world alignment
(a similarity for sim3), d the clock offset (added to the estimate's stamps, as ``--offset``)
and X = (R_x, t_x) constant: R_x the rotation from the estimate's body axes to the
reference's body axes, t_x the estimate body's origin in the reference body's frame (m, the
lever arm). Written with the alignment S = W^-1 that slameval applies to the estimate
(p -> s R p + t), each matched pose i gives six residuals:

- position (m): r_p = s R p_est,i + t - p_ref(t_i + d) - R_ref(t_i + d) t_x;
- rotation (rad): r_R = Log(R_x^T R_ref(t_i + d)^T R R_est,i).

:func:`estimate_extrinsic` fits (R, t, s, R_x, t_x, d) by weighted least squares on both:

1. a closed-form start: S from Umeyama on the positions (the lever arm is small against the
   trajectory), R_x the chordal mean of R_ref,i^T R R_est,i, then (s, t, t_x) linear least
   squares with R and R_x fixed;
2. Levenberg-Marquardt on all of them (left perturbations of R, right of R_x, s -> s e^sigma),
   the reference read at the estimate's stamps + d by linear / slerp interpolation (d's
   column by central differences of that; first a 1-D search of d alone, past the local
   minima that the interpolation's kinks leave), the position and rotation residuals
   weighted by 1 / their RMS, re-estimated twice;
3. observability: the information (normal) matrix of X after the other parameters are
   eliminated (its Schur complement), in units of SLACK_RAD rad and SLACK_M m. An eigen-
   direction u with eigenvalue below the fit's weighted sum of squares is one along which X
   can move by one such unit (0.5 rad or 0.5 m) and at most double the sum of squares: it is
   reported as unobservable (an ``extrinsic_degenerate`` warning naming it, e.g. the lever
   arm along the axis the reference turns about, the vertical of planar driving), held at
   its start (0 for the lever arm) and the rest is estimated;
4. 95 % intervals: a sandwich (batch means) covariance H^-1 V H^-1, V from the gradient's
   sums over N_BLOCKS contiguous blocks of poses (errors correlated over a few seconds
   widen it), t_{N_BLOCKS - 1} quantile; per axis: the rotation about each axis of the
   estimate's body frame (R_x Exp(delta)), the lever arm along each axis of the reference's
   body frame, and the offset.

Given X (``extrinsic`` x y z qx qy qz qw) only S is fitted (for the scale of the lever arm
with sim3). :meth:`Extrinsic.apply` moves the estimate onto the reference's body:
est_i X^-1, i.e. R' = R_est R_x^T, p' = p_est - (1/s) R' t_x (the lever arm in the estimate's
units), after which the metric's own alignment runs as usual.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from slameval.core.alignment import fit_alignment
from slameval.core.associate import INTERPOLATION_GAP_PERIODS, SyncOptions, interpolate_at, synchronize
from slameval.core.errors import ResultWarning, SlamevalError
from slameval.core.extrinsic_options import given_extrinsic
from slameval.core.rotations import (
    matrix_to_quat,
    orthonormalize,
    quat_angle,
    quat_conjugate,
    quat_exp,
    quat_log,
    quat_multiply,
    quat_normalize,
    quat_premultiply,
    quat_rotate,
    quat_to_matrix,
    skew,
)
from slameval.core.time_offset import brent_minimum
from slameval.core.timestamps import median_period, seconds_to_ns
from slameval.core.trajectory import Trajectory

MIN_POSES = 20  # the fewest matched poses the fit takes
MAX_POSES = 10_000  # beyond, an evenly strided subsample of the matched poses is fitted
N_BLOCKS = 40  # blocks of the batch-means covariance
T_975_39 = 2.023  # Student t, 97.5 % quantile, 39 degrees of freedom (N_BLOCKS - 1)
SLACK_RAD = 0.5  # the units of the observability test: a rotation of X by 0.5 rad (28.6 deg) ...
SLACK_M = 0.5  # ... or a lever arm change of 0.5 m that at most doubles the sum of squares is unobservable
MAX_ITERATIONS = 50
REWEIGHTS = 3  # the residual weights are estimated this many times
STEP_TOL = 1e-10  # the LM stops when the scaled step is below this ...
COST_TOL = 1e-9  # ... or a step lowers the cost by less than this fraction
MARGIN_S = 0.1  # with the offset fitted, the poses fitted lie this far inside the reference's ends
OFFSET_STEP_S = 1e-3  # the central difference of the offset's column (s)
OFFSET_SCAN_S = 0.01  # the offset is scanned over +- this (s, at least 2 reference periods) ...
OFFSET_SCAN_POINTS = 21  # ... in this many points before the first Levenberg-Marquardt run, ...
OFFSET_SCAN_POSES = 3000  # ... on at most this many of the poses
AXIS_NAMES = ("x", "y", "z")
PINNED_COMPONENT = 0.1  # an unobservable direction leans on an axis (and a block) by more than this
# the residual scales are at least these: an estimate whose orientations copy the reference's (a
# simulator) has rotation residuals of exactly 0, whose weight would swamp the positions'
SIGMA_FLOOR_M = 1e-4
SIGMA_FLOOR_RAD = 1e-4


@dataclass(frozen=True)
class Extrinsic:
    """X: ``rotation_xyzw`` R_x (estimate body axes -> reference body axes) and
    ``translation_m`` t_x (the estimate body's origin in the reference body's frame, m), so
    that est = W ref X. ``estimated`` False: given, not fitted (no intervals). ``scale``: the
    fit's s (estimate units -> m; 1 for se3). ``rotation_ci95_deg`` / ``translation_ci95_m``:
    95 % half-widths per axis (rotation about the estimate body's axes, lever arm along the
    reference body's), None for an axis an unobservable part leans on (by over
    PINNED_COMPONENT); ``offset_s`` / ``offset_ci95_s`` the
    jointly fitted clock offset (None when it was not fitted); ``unobservable`` the names of
    the parts the motion leaves undetermined; ``residual_rms_m`` / ``residual_rms_deg`` the
    fit's RMS position / rotation residual; ``n_used`` the poses fitted (every
    ``stride``-th matched one)."""

    rotation_xyzw: np.ndarray
    translation_m: np.ndarray
    estimated: bool
    scale: float = 1.0
    rotation_ci95_deg: tuple[float | None, ...] | None = None
    translation_ci95_m: tuple[float | None, ...] | None = None
    offset_s: float | None = None
    offset_ci95_s: tuple[float, float] | None = None
    unobservable: tuple[str, ...] = ()
    residual_rms_m: float | None = None
    residual_rms_deg: float | None = None
    n_used: int = 0
    stride: int = 1
    iterations: int = 0
    method: str = "se3"
    warnings: tuple[ResultWarning, ...] = field(default=(), repr=False)
    applied: bool = True

    @property
    def rotation_deg(self) -> float:
        """The angle of R_x (deg)."""
        return float(np.degrees(quat_angle(self.rotation_xyzw)))

    def apply(self, traj: Trajectory) -> Trajectory:
        """``traj`` (an estimate) moved onto the reference's body: each pose times X^-1,
        R' = R R_x^T, p' = p - (1 / scale) R' t_x; its body-frame orientation covariances
        turned into the reference body's axes (R_x C R_x^T; the position covariances are kept
        as they are, without the lever arm's share of the orientation's uncertainty). Stored
        velocities are dropped: they are the estimate body's, and the reference body's would
        need the angular rate (v' = v - w x R' t_x); the velocity relation then differences the
        moved poses."""
        q_inv = quat_conjugate(self.rotation_xyzw)
        q = quat_multiply(traj.require_orientations("`extrinsic`"), q_inv[None])
        p = traj.positions - quat_rotate(q, np.broadcast_to(self.translation_m / self.scale, traj.positions.shape))
        r_x = quat_to_matrix(self.rotation_xyzw[None])[0]
        m = None if traj.rotation_matrices is None else traj.rotation_matrices @ r_x.T
        moved = replace(traj.with_poses(p, q, m), velocities=None)
        if moved.orientation_cov is None:
            return moved
        # a body-frame orientation covariance in the reference's body axes: R_x C R_x^T
        return replace(moved, orientation_cov=r_x @ moved.orientation_cov @ r_x.T)

    def values(self) -> dict[str, float | int | None]:
        """The flat values of the bench tables: ``extrinsic_rotation_deg``,
        ``extrinsic_translation_m`` (|t_x|) and, fitted jointly, ``extrinsic_offset_s``."""
        out: dict[str, float | int | None] = {"extrinsic_rotation_deg": self.rotation_deg,
                                              "extrinsic_translation_m": float(np.linalg.norm(self.translation_m))}
        if self.offset_s is not None:
            out["extrinsic_offset_s"] = self.offset_s
        return out

    def note(self) -> str:
        """A few words for a figure's title: ``extrinsic 11.7 deg, 7.5 cm estimated and applied``."""
        return (f"extrinsic {self.rotation_deg:.3g} deg, {100 * float(np.linalg.norm(self.translation_m)):.3g} cm "
                f"{'estimated and ' if self.estimated else ''}applied")

    def line(self) -> str:
        """One line: X with its intervals, the offset fitted with it, what is unobservable."""
        t = self.translation_m
        ci_r = ci_t = ""
        if self.rotation_ci95_deg is not None and self.translation_ci95_m is not None:
            ci_r = " (95 % " + "/".join(_half_text(x) for x in self.rotation_ci95_deg) + " deg about x/y/z)"
            ci_t = " (95 % " + "/".join(_half_text(x, 100) for x in self.translation_ci95_m) + " cm)"
        q = self.rotation_xyzw
        how = "estimated" if self.estimated else "given"
        out = (f"extrinsic ({how}, applied): rotation {self.rotation_deg:.4g} deg{ci_r}, lever arm "
               f"{t[0]:+.4f} {t[1]:+.4f} {t[2]:+.4f} m{ci_t}; "
               f"--extrinsic \"{t[0]:.5g} {t[1]:.5g} {t[2]:.5g} {q[0]:.6g} {q[1]:.6g} {q[2]:.6g} {q[3]:.6g}\"")
        if self.offset_s is not None and self.offset_ci95_s is not None:
            lo, hi = self.offset_ci95_s
            out += f"; jointly fitted offset {self.offset_s:+.5f} s (95 % {lo:+.5f} .. {hi:+.5f})"
        if self.unobservable:
            out += f"; unobservable: {', '.join(self.unobservable)}"
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "rotation_xyzw": self.rotation_xyzw.tolist(), "rotation_deg": self.rotation_deg,
            "translation_m": self.translation_m.tolist(),
            "rotation_ci95_deg": None if self.rotation_ci95_deg is None else list(self.rotation_ci95_deg),
            "translation_ci95_m": None if self.translation_ci95_m is None else list(self.translation_ci95_m),
            "estimated": self.estimated, "applied": self.applied, "scale": self.scale,
            "offset_s": self.offset_s,
            "offset_ci95_s": None if self.offset_ci95_s is None else list(self.offset_ci95_s),
            "unobservable": list(self.unobservable), "residual_rms_m": self.residual_rms_m,
            "residual_rms_deg": self.residual_rms_deg, "n_used": self.n_used, "stride": self.stride,
            "iterations": self.iterations, "method": self.method,
        }


def _half_text(half: float | None, factor: float = 1.0) -> str:
    """A 95 % half-width as the text line shows it ("held" for an axis held by the fit)."""
    return "held" if half is None else f"+-{factor * half:.2g}"


def extrinsic_for(ref: Trajectory, est: Trajectory, given: tuple[float, ...] | None, *, method: str,
                  estimate_offset: bool = False, sync: SyncOptions = SyncOptions()) -> Extrinsic:
    """The extrinsic a metric applies: ``given`` (x y z qx qy qz qw) or estimated
    (:func:`estimate_extrinsic`), with the metric's alignment ``method`` when it is se3 or sim3
    (else se3, the world frame the fit needs)."""
    fit = method if method in ("se3", "sim3") else "se3"
    return estimate_extrinsic(ref, est, method=fit, estimate_offset=estimate_offset, sync=sync, given=given)


class _Problem:
    """The matched poses of the fit and the reference read at their stamps + d."""

    def __init__(self, ref: Trajectory, est: Trajectory, sync: SyncOptions, fit_offset: bool,
                 why: str = "`estimate_extrinsic`"):
        ref.require_orientations(why)
        est.require_orientations(why)
        self.fit_offset = fit_offset
        if fit_offset:
            if ref.stamps_ns is None or est.stamps_ns is None:
                raise SlamevalError("the joint clock offset needs timestamps: give the times files, or leave "
                                    "`estimate_offset` out")
            self.ref = Trajectory(ref.positions, ref.orientations_xyzw, ref.stamps_ns)
            s, e = ref.stamps_ns, est.stamps_ns
            self.ref_period = median_period(s) / 1e9  # s
            # the poses read off the reference where its poses are at most max_gap apart (default: as the
            # interpolating association), and MARGIN_S inside its ends, which d then never leaves
            limit_ns = seconds_to_ns(sync.max_gap if sync.max_gap is not None
                                     else INTERPOLATION_GAP_PERIODS * self.ref_period)
            margin_ns = max(limit_ns, seconds_to_ns(MARGIN_S))
            x = e + seconds_to_ns(sync.offset)
            nxt = np.clip(np.searchsorted(s, x), 1, len(s) - 1)
            keep = (x >= s[0] + margin_ns) & (x <= s[-1] - margin_ns) & (s[nxt] - s[nxt - 1] <= limit_ns)
            if sync.t_start is not None:
                keep &= x >= seconds_to_ns(sync.t_start)
            if sync.t_end is not None:
                keep &= x <= seconds_to_ns(sync.t_end)
            index = np.flatnonzero(keep)
            self.est = est.subset(index)
        else:
            ref_m, est_m, _ = synchronize(ref, est, sync)
            self.ref_m = ref_m
            self.est = est_m
        n = len(self.est)
        if n < MIN_POSES:
            raise SlamevalError(f"the extrinsic fit needs at least {MIN_POSES} matched poses with orientations, "
                                f"it has {n}: check the association (`max_dt`, `offset`)")
        self.stride = max(1, -(-n // MAX_POSES))
        if self.stride > 1:
            self.est = self.est.subset(np.arange(0, n, self.stride))
            if not fit_offset:
                self.ref_m = self.ref_m.subset(np.arange(0, n, self.stride))
        self.q_e = self.est.require_orientations(why)
        self.centre_e = self.est.positions.mean(axis=0)
        self.p_e = self.est.positions - self.centre_e
        self.d0 = float(sync.offset)
        self.centre_r = np.zeros(3)
        ref_p, _ = self.read(self.d0)
        self.centre_r = ref_p.mean(axis=0)

    def thinned(self, most: int) -> _Problem:
        """This problem on at most ``most`` of its poses, evenly strided (the same centres)."""
        step = -(-len(self.est) // most)
        if step <= 1:
            return self
        out = copy.copy(self)
        out.est = self.est.subset(np.arange(0, len(self.est), step))
        out.q_e, out.p_e = self.q_e[::step], self.p_e[::step]
        if not self.fit_offset:
            out.ref_m = self.ref_m.subset(np.arange(0, len(self.est), step))
        return out

    def read(self, d: float) -> tuple[np.ndarray, np.ndarray]:
        """The reference's positions (less its centre, once set) and quaternions at the fitted
        estimate poses, at offset d."""
        if self.fit_offset:
            assert self.est.stamps_ns is not None
            got = interpolate_at(self.ref, self.est.stamps_ns + np.int64(seconds_to_ns(d)))
            p, q = got.positions, got.require_orientations("")
        else:
            p, q = self.ref_m.positions, self.ref_m.require_orientations("")
        return p - self.centre_r, q


@dataclass
class _State:
    q_w: np.ndarray  # R of the alignment S (est -> ref)
    t: np.ndarray
    scale: float
    q_x: np.ndarray
    t_x: np.ndarray
    d: float


def _residuals(pb: _Problem, st: _State, d: float | None = None
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(r_p (N, 3), r_R (N, 3), q_ref, q_E) at the state (offset ``d`` instead of the state's)."""
    p_r, q_r = pb.read(st.d if d is None else d)
    q_we = quat_premultiply(st.q_w, pb.q_e)
    p_pred = st.scale * _rotated(st.q_w, pb.p_e) + st.t
    r_p = p_pred - p_r - quat_rotate(q_r, np.broadcast_to(st.t_x, p_r.shape))
    q_e = quat_multiply(quat_conjugate(st.q_x)[None], quat_multiply(quat_conjugate(q_r), q_we))
    return r_p, quat_log(q_e), q_r, q_e


Residuals = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def _rotated(q: np.ndarray, p: np.ndarray) -> np.ndarray:
    """R(q) p_i of the one rotation ``q`` (4,) over the points ``p`` (N, 3): by its matrix, as
    Alignment.apply does (the fit's cost functions call this for every trial state)."""
    rotated: np.ndarray = p @ quat_to_matrix(q[None])[0].T
    return rotated


def _jacobian(pb: _Problem, st: _State, with_scale: bool, at: Residuals | None = None
              ) -> tuple[np.ndarray, np.ndarray]:
    """(J (N, 6, k), r (N, 6)) of the stacked residuals [r_p, r_R] (``at``: those of
    :func:`_residuals` at ``st``, computed already) in the columns R (3), t (3), R_x (3), t_x (3),
    s (sim3), d (with the offset): left perturbation of R, right of R_x, s -> s e^sigma,
    d + delta."""
    r_p, r_r, q_r, q_err = _residuals(pb, st) if at is None else at
    n = len(r_p)
    k = 12 + with_scale + pb.fit_offset
    jac = np.zeros((n, 6, k))
    srp = st.scale * _rotated(st.q_w, pb.p_e)
    jac[:, :3, 0:3] = -skew(srp)
    jac[:, :3, 3:6] = np.eye(3)
    jac[:, :3, 9:12] = -quat_to_matrix(q_r)
    jac[:, 3:, 0:3] = quat_to_matrix(quat_conjugate(quat_premultiply(st.q_w, pb.q_e)))
    jac[:, 3:, 6:9] = -quat_to_matrix(quat_conjugate(q_err))
    col = 12
    if with_scale:
        jac[:, :3, col] = srp
        col += 1
    if pb.fit_offset:
        h = OFFSET_STEP_S
        rp_hi, rr_hi, _, _ = _residuals(pb, st, st.d + h)
        rp_lo, rr_lo, _, _ = _residuals(pb, st, st.d - h)
        jac[:, :3, col] = (rp_hi - rp_lo) / (2 * h)
        jac[:, 3:, col] = (rr_hi - rr_lo) / (2 * h)
    return jac, np.concatenate([r_p, r_r], axis=1)


def _moved(st: _State, step: np.ndarray, with_scale: bool, fit_offset: bool) -> _State:
    new = replace(st, q_w=quat_multiply(quat_exp(step[0:3]), st.q_w), t=st.t + step[3:6],
                  q_x=quat_multiply(st.q_x, quat_exp(step[6:9])), t_x=st.t_x + step[9:12])
    col = 12
    if with_scale:
        new.scale = st.scale * float(np.exp(step[col]))
        col += 1
    if fit_offset:
        new.d = st.d + float(step[col])
    return new


def _start(pb: _Problem, method: str, given: tuple[np.ndarray, np.ndarray] | None) -> _State:
    """The closed-form start (module, step 1); with ``given`` X, its R_x and t_x."""
    p_r, q_r = pb.read(pb.d0)
    a = fit_alignment(method, pb.p_e, p_r)
    q_w = matrix_to_quat(a.rotation[None])[0]
    if given is not None:
        q_x, t_x = given
    else:
        m = quat_to_matrix(quat_multiply(quat_conjugate(q_r), quat_premultiply(q_w, pb.q_e))).sum(axis=0)
        q_x = matrix_to_quat(orthonormalize(m[None])[0])[0]  # the rotation nearest the mean
        t_x = np.zeros(3)
    # (s, t, t_x) linear in  s R p_e + t - R_ref t_x = p_ref  (s = 1 for se3, t_x fixed when given)
    rp = _rotated(q_w, pb.p_e)
    n = len(rp)
    cols = [np.broadcast_to(np.eye(3), (n, 3, 3))]
    rhs = p_r.copy()
    if given is None:
        cols.append(-quat_to_matrix(q_r))
    else:
        rhs += quat_rotate(q_r, np.broadcast_to(t_x, rhs.shape))
    if method == "sim3":
        cols.append(rp[:, :, None])
    else:
        rhs -= rp
    a_mat = np.concatenate(cols, axis=2)
    normal, moment = _normal(a_mat, rhs, np.ones(3))
    sol = np.linalg.lstsq(normal, moment, rcond=1e-12)[0]
    t = sol[:3]
    if given is None:
        t_x = sol[3:6]
    scale = float(sol[-1]) if method == "sim3" else 1.0
    if not scale > 0:
        raise SlamevalError("the extrinsic fit's start has a scale <= 0: the estimate does not follow the reference")
    return _State(q_w, t, scale, q_x, t_x, pb.d0)


def _schur_x(h: np.ndarray) -> np.ndarray:
    """The information of X (columns 6..11) with the other parameters eliminated."""
    x = np.arange(6, 12)
    o = np.array([i for i in range(len(h)) if not 6 <= i < 12])
    h_oo = h[np.ix_(o, o)]
    h_xo = h[np.ix_(x, o)]
    inv = np.linalg.pinv(h_oo, rcond=1e-14, hermitian=True)
    out: np.ndarray = h[np.ix_(x, x)] - h_xo @ inv @ h_xo.T
    return out


def _turn_axis(q_r: np.ndarray) -> np.ndarray:
    """The axis the reference body turns about most (its body frame): the principal
    eigenvector of sum w w^T over the rotation vectors w of its steps."""
    w = quat_log(quat_multiply(quat_conjugate(q_r[:-1]), q_r[1:]))
    vals, vecs = np.linalg.eigh(w.T @ w)
    axis: np.ndarray = vecs[:, -1]
    return axis


def _name(u: np.ndarray, turn: np.ndarray) -> str:
    """The name of an unobservable direction u (6, scaled: rotation of X, lever arm)."""
    rot, lever = u[:3], u[3:]
    rotation = np.linalg.norm(rot) >= np.linalg.norm(lever)
    part, v = ("rotation about", rot) if rotation else ("the lever arm along", lever)
    v = v / np.linalg.norm(v)
    frame = "the estimate body's" if part == "rotation about" else "the reference body's"
    main = int(np.argmax(np.abs(v)))
    if abs(v[main]) > 0.99:
        where = f"{frame} {AXIS_NAMES[main]} axis"
    else:
        where = f"{frame} axis ({v[0]:+.2f}, {v[1]:+.2f}, {v[2]:+.2f})"
    if abs(float(v @ turn)) > 0.95:
        where += " (the axis the reference turns about most: the vertical, for planar motion)"
    return f"{part} {where}"


def _slack_text(name: str, slack: float) -> str:
    """How far X may move along an unobservable direction named ``name`` (``slack`` units of
    SLACK_RAD or SLACK_M) before the sum of squares doubles."""
    if name.startswith("rotation"):
        return "any turn" if slack * SLACK_RAD >= np.pi else f"a turn of {np.degrees(slack * SLACK_RAD):.3g} deg"
    return "any change" if slack * SLACK_M >= 1e6 else f"a change of {slack * SLACK_M:.3g} m"


def estimate_extrinsic(ref: Trajectory, est: Trajectory, *, method: str = "se3", estimate_offset: bool = False,
                       sync: SyncOptions = SyncOptions(), given: tuple[float, ...] | None = None) -> Extrinsic:
    """X with est = W ref X, fitted jointly with the world alignment (``method`` se3 or sim3)
    and, with ``estimate_offset``, the clock offset started at ``sync.offset`` (see the
    module). ``given`` (x y z qx qy qz qw): X is known, only the alignment's scale is fitted
    (for the lever arm's units in :meth:`Extrinsic.apply`)."""
    if method not in ("se3", "sim3"):
        raise SlamevalError(f"the extrinsic is fitted with an se3 or sim3 world alignment, not {method}")
    if given is not None:
        known = given_extrinsic(given)
        scale = 1.0
        if method == "sim3":  # the lever arm, in m, is applied in the estimate's units
            scale = _start(_Problem(ref, est, sync, False, "`extrinsic`"), method, known).scale
        return Extrinsic(known[0], known[1], False, scale, method=method)
    pb = _Problem(ref, est, sync, estimate_offset)
    st = _start(pb, method, None)
    with_scale = method == "sim3"
    k = 12 + with_scale + pb.fit_offset
    units = np.array([1.0] * 6 + [SLACK_RAD] * 3 + [SLACK_M] * 3 + [1.0] * (k - 12))
    q_r = pb.read(pb.d0)[1]
    turn = _turn_axis(q_r)
    iterations = 0
    jac, r = _jacobian(pb, st, with_scale)
    for rounds in range(REWEIGHTS):
        weights = _weights(r)
        pinned, names, slacks = _unobservable(jac, r, weights, units, turn)
        moved = False
        if len(pinned):  # X along the unobservable parts: none (held there by the fit)
            xv = np.concatenate([quat_log(st.q_x[None])[0], st.t_x]) / units[6:12]
            xv = (xv - pinned.T @ (pinned @ xv)) * units[6:12]
            st, moved = replace(st, q_x=quat_exp(xv[:3]), t_x=xv[3:]), True
        if pb.fit_offset and rounds == 0:
            st, moved = _offset_search(pb, st, weights), True
        if moved:
            jac, r = _jacobian(pb, st, with_scale)
        st, jac, r, used = _levenberg_marquardt(pb, st, jac, r, with_scale, weights, pinned, units)
        iterations += used
    cov = _sandwich(jac, r, weights, pinned, units)
    half = T_975_39 * np.sqrt(np.maximum(np.diag(cov), 0.0))
    r_p, r_r = r[:, :3], r[:, 3:]
    warnings: tuple[ResultWarning, ...] = ()
    if names:
        warnings = (ResultWarning(
            "extrinsic_degenerate",
            "the motion leaves part of the extrinsic unobservable: "
            + "; ".join(f"{name} ({_slack_text(name, k)} would only double the fit's sum of squares)"
                        for name, k in zip(names, slacks))
            + f"; held at 0 (the limits: {np.degrees(SLACK_RAD):.3g} deg, {SLACK_M:g} m), the rest is estimated",
            unobservable=names),)
    offset_s = offset_ci = None
    if pb.fit_offset:
        offset_s, h = float(st.d), float(half[-1])
        offset_ci = (offset_s - h, offset_s + h)
    q_x = quat_normalize(st.q_x)
    return Extrinsic(
        -q_x if q_x[3] < 0 else q_x, st.t_x.copy(), True, float(st.scale),
        _halves(np.degrees(half[6:9]), pinned[:, :3]), _halves(half[9:12], pinned[:, 3:]),
        offset_s, offset_ci, tuple(names),
        float(np.sqrt(np.mean(np.sum(r_p * r_p, axis=1)))),
        float(np.degrees(np.sqrt(np.mean(np.sum(r_r * r_r, axis=1))))),
        len(r), pb.stride, iterations, method, warnings)


def _weights(r: np.ndarray) -> np.ndarray:
    """1 / the RMS of the position and of the rotation residuals (per component), for each
    of the six residual rows."""
    sigma_p = max(float(np.sqrt(np.mean(r[:, :3] ** 2))), SIGMA_FLOOR_M)
    sigma_r = max(float(np.sqrt(np.mean(r[:, 3:] ** 2))), SIGMA_FLOOR_RAD)
    return np.array([1 / sigma_p] * 3 + [1 / sigma_r] * 3)


def _halves(half: np.ndarray, pinned: np.ndarray) -> tuple[float | None, ...]:
    """The per-axis 95 % half-widths, None on the axes the pinned directions (rows, this
    block's part) lean on by over PINNED_COMPONENT: the fit holds them, it does not know them."""
    held = np.zeros(3, dtype=bool)
    for u in pinned:
        if np.linalg.norm(u) > PINNED_COMPONENT:
            held |= np.abs(u / np.linalg.norm(u)) > PINNED_COMPONENT
    return tuple(None if h else float(x) for x, h in zip(half, held))


def _normal(jac: np.ndarray, r: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """J^T W J and J^T W r of the weighted residuals (W = diag(weights)^2)."""
    jw = (jac * weights[None, :, None]).reshape(-1, jac.shape[2])
    rw = (r * weights[None, :]).reshape(-1)
    return jw.T @ jw, jw.T @ rw


def _unobservable(jac: np.ndarray, r: np.ndarray, weights: np.ndarray, units: np.ndarray, turn: np.ndarray
                  ) -> tuple[np.ndarray, list[str], list[float]]:
    """The unobservable directions of X (rows, unit vectors in the scaled 6-space of X),
    their names and the change along each (in SLACK units) that doubles the sum of squares
    (module, step 3)."""
    h, _ = _normal(jac, r, weights)
    scaled = h * units[:, None] * units[None, :]
    info = _schur_x(scaled)
    vals, vecs = np.linalg.eigh(info)
    rw = r * weights[None, :]
    total = float(np.einsum("na,na->", rw, rw))
    low = vals < total
    directions = vecs[:, low].T
    with np.errstate(divide="ignore"):
        slack = np.sqrt(total / np.maximum(vals[low], 0.0))
    return directions, [_name(u, turn) for u in directions], [float(k) for k in slack]


def _pin(h: np.ndarray, pinned: np.ndarray, units: np.ndarray) -> np.ndarray:
    """``h`` with a stiff prior against moving X along the pinned directions."""
    if not len(pinned):
        return h
    stiff = 1e8 * float(np.max(np.abs(np.diag(h))))
    out: np.ndarray = h.copy()
    d = pinned / units[None, 6:12]
    out[6:12, 6:12] += stiff * d.T @ d
    return out


def _offset_search(pb: _Problem, st: _State, weights: np.ndarray) -> _State:
    """``st`` with the offset that minimises the weighted sum of squares, the rest fixed (the
    start of the first Levenberg-Marquardt run): a
    scan of d +- max(OFFSET_SCAN_S, 2 reference periods) in OFFSET_SCAN_POINTS steps, then
    Brent's method between the best point's neighbours, on at most OFFSET_SCAN_POSES of the
    poses (evenly strided). The interpolated reference has kinks
    at its poses, which leave local minima in d that a Gauss-Newton step does not leave."""
    def cost(d: float) -> float:
        r_p, r_r, _, _ = _residuals(pb, st, d)
        return float(np.sum((np.concatenate([r_p, r_r], axis=1) * weights) ** 2))

    pb = pb.thinned(OFFSET_SCAN_POSES)
    half = max(OFFSET_SCAN_S, 2 * pb.ref_period)
    scan = st.d + np.linspace(-half, half, OFFSET_SCAN_POINTS)
    best = int(np.argmin([cost(float(d)) for d in scan]))
    lo, hi = scan[max(best - 1, 0)], scan[min(best + 1, OFFSET_SCAN_POINTS - 1)]
    return replace(st, d=brent_minimum(cost, float(lo), float(hi), tol=1e-6))


def _levenberg_marquardt(pb: _Problem, st: _State, jac: np.ndarray, r: np.ndarray, with_scale: bool,
                         weights: np.ndarray, pinned: np.ndarray, units: np.ndarray
                         ) -> tuple[_State, np.ndarray, np.ndarray, int]:
    """The state minimising the weighted sum of squares from ``st`` (whose Jacobian and
    residuals are ``jac``, ``r``), its Jacobian and residuals, and the iterations."""
    lam = 1e-6
    cost = float(np.sum((r * weights) ** 2))
    for iteration in range(1, MAX_ITERATIONS + 1):
        h, g = _normal(jac, r, weights)
        h = _pin(h, pinned, units)
        diag = np.diag(np.diag(h))
        while True:
            step = -np.linalg.solve(h + lam * diag, g)
            trial = _moved(st, step, with_scale, pb.fit_offset)
            at = _residuals(pb, trial)
            cost_t = float(np.sum((np.concatenate(at[:2], axis=1) * weights) ** 2))
            if cost_t <= cost:
                lam = max(lam / 10, 1e-12)
                break
            lam *= 10
            if lam > 1e8:  # no step lowers the cost: a minimum
                return st, jac, r, iteration
        done = cost - cost_t <= COST_TOL * cost or float(np.max(np.abs(step / units))) < STEP_TOL
        st, cost = trial, cost_t
        jac, r = _jacobian(pb, st, with_scale, at)
        if done:
            return st, jac, r, iteration
    return st, jac, r, MAX_ITERATIONS


def _sandwich(jac: np.ndarray, r: np.ndarray, weights: np.ndarray, pinned: np.ndarray, units: np.ndarray
              ) -> np.ndarray:
    """H^-1 V H^-1 (module, step 4); the pinned directions get no variance."""
    h = _pin(_normal(jac, r, weights)[0], pinned, units)
    g = np.einsum("nak,na->nk", jac * weights[None, :, None], r * weights[None, :])
    blocks = np.array([b.sum(axis=0) for b in np.array_split(g, N_BLOCKS)])
    blocks -= blocks.mean(axis=0)
    v = N_BLOCKS / (N_BLOCKS - 1) * blocks.T @ blocks
    inv = np.linalg.inv(h)
    cov: np.ndarray = inv @ v @ inv
    return cov

