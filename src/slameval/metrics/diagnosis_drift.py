"""The drift of the diagnosis (see :mod:`slameval.metrics.diagnosis`): the relative error over
segments of the KITTI lengths or of shares of the path (per distance; per second for a platform
that hardly moves), the least-squares trend of the error norm against the distance, and the
sim3 scale over windows of the path."""

from __future__ import annotations

import numpy as np

from slameval.core.rotations import quat_conjugate, quat_multiply, quat_rotate, relative_angle, vector_norms
from slameval.core.trajectory import Trajectory
from slameval.metrics.diagnosis_results import ErrorTrend, ScaleDrift
from slameval.metrics.motion import KITTI_LENGTHS, PATH_FRACTIONS

SCALE_WINDOW = 0.10  # sim3 scale drift: windows of 10 % of the path ...
SCALE_STRIDE = 0.05  # ... every 5 %
KITTI_MIN_PATH_M = 200.0  # paths this long get the KITTI lengths (those that fit), else rpg's shares of the path
MAX_SEGMENT_STARTS = 1000  # segments start every ceil(n / 1000) poses
MOVING_MIN_M = 1.0  # a platform travelling less gets the drift per second


def segment_drift(ref: Trajectory, est: Trajectory, dist: np.ndarray
                   ) -> tuple[str, tuple[float, ...], dict[str, float | None], int]:
    """(basis, the lengths some segment has, {trans, rot}, n_segments) of the segment errors (see
    the module docstring): trans in m per m or m/s, rot in deg per m or deg/s."""
    n = len(ref)
    path = float(dist[-1]) if n else 0.0
    if path >= MOVING_MIN_M or ref.stamps_ns is None:
        basis, along = "distance", dist
        lengths = KITTI_LENGTHS if path >= KITTI_MIN_PATH_M else tuple(f * path for f in PATH_FRACTIONS)
    else:
        basis = "time"
        along = (ref.stamps_ns - ref.stamps_ns[0]) * 1e-9
        lengths = tuple(f * float(along[-1]) for f in PATH_FRACTIONS)
    step = max(1, -(-n // MAX_SEGMENT_STARTS))
    first = np.arange(0, n, step)
    lens = np.asarray(lengths, dtype=np.float64)
    f = np.repeat(first, len(lens))
    length = np.tile(lens, len(first))
    last = np.searchsorted(along, along[f] + length, side="right")
    ok = (last < n) & (length > 0)
    f, length, last = f[ok], length[ok], last[ok]
    out: dict[str, float | None] = {"trans": None, "rot": None}
    used = tuple(float(x) for x in lens if np.any(length == x))
    if not f.size:
        return basis, used, out, 0
    dq = ref.positions[last] - ref.positions[f]
    dp = est.positions[last] - est.positions[f]
    qg, qp = ref.orientations_xyzw, est.orientations_xyzw
    if qg is not None and qp is not None:
        # t(E) = R_p,f^T (p_l - p_f) against R_g,f^T (g_l - g_f), each in its first pose's frame;
        # angle(E) = angle((q_p,f^-1 q_p,l)^-1 (q_g,f^-1 q_g,l)) (the quaternions of the segments'
        # ends only)
        t_err = vector_norms(quat_rotate(quat_conjugate(qg[f]), dq) - quat_rotate(quat_conjugate(qp[f]), dp))
        moved_g = quat_multiply(quat_conjugate(qg[f]), qg[last])
        moved_p = quat_multiply(quat_conjugate(qp[f]), qp[last])
        out["rot"] = float(np.mean(np.degrees(relative_angle(moved_p, moved_g)) / length))
    else:  # positions only: the difference of the two displacements, in the aligned frame
        t_err = vector_norms(dq - dp)
    out["trans"] = float(np.mean(t_err / length))
    return basis, used, out, int(f.size)


def error_trend(norm: np.ndarray, dist: np.ndarray) -> ErrorTrend:
    """The least-squares line through (dist_i, norm_i) and its R^2 (0 when either is constant)."""
    s = dist - dist.mean()
    y = norm - norm.mean()
    ss, yy = float(s @ s), float(y @ y)
    if ss <= 0:
        return ErrorTrend(float(norm.mean()), 0.0, 0.0)
    slope = float(s @ y) / ss
    r2 = slope * slope * ss / yy if yy > 0 else 0.0
    return ErrorTrend(float(norm.mean()) - slope * float(dist.mean()), slope, min(r2, 1.0))


def scale_drift(ref: np.ndarray, est: np.ndarray, dist: np.ndarray) -> ScaleDrift | None:
    """Umeyama's Sim(3) scale of ``est`` to ``ref`` (n, 3) in windows of SCALE_WINDOW of the path
    every SCALE_STRIDE: s = tr(D S) / var(est) from each window's covariance (a loop over the
    ~19 windows, each centred on its own means)."""
    length = float(dist[-1])
    if length <= 0:
        return None
    starts = np.arange(0.0, 1.0 - SCALE_WINDOW + 1e-9, SCALE_STRIDE) * length
    lo = np.searchsorted(dist, starts, side="left")
    hi = np.searchsorted(dist, starts + SCALE_WINDOW * length, side="right")
    keep = hi - lo >= 3
    lo, hi = lo[keep], hi[keep]
    if not lo.size:
        return None
    cov = np.empty((lo.size, 3, 3))
    var_e = np.empty(lo.size)
    for w, (a, b) in enumerate(zip(lo, hi)):
        de = est[a:b] - est[a:b].mean(axis=0)
        dr = ref[a:b] - ref[a:b].mean(axis=0)
        cov[w] = dr.T @ de / (b - a)
        var_e[w] = np.einsum("ij,ij->", de, de) / (b - a)
    u, dd, vt = np.linalg.svd(cov)
    sign = np.where(np.linalg.det(u) * np.linalg.det(vt) < 0, -1.0, 1.0)
    trace = dd[:, 0] + dd[:, 1] + sign * dd[:, 2]
    ok = var_e > 0
    if not ok.any():
        return None
    scales = trace[ok] / var_e[ok]
    return ScaleDrift(SCALE_WINDOW * length, int(scales.size), float(scales.min()), float(scales.max()),
                      float(scales.max() - scales.min()))
