"""What kind of error an estimate has: drift, jumps or noise.

:func:`diagnose` reads matched, aligned poses (p the aligned estimate, q the reference, in
metres; e_i = p_i - q_i the position error) and says:

- **jumps**: step changes of the error that a person sees in its curve. Step i (pose i to
  i + 1) changes the error by d_i = e_{i+1} - e_i. A step is a candidate when |d_i| is more than
  ``JUMP_MEDIANS`` times the median |d| and does not cross a stretch where the estimate has no
  pose (that is tracking loss, counted in the coverage); candidates fewer than ``MIN_SIDE``
  steps apart make one event. An event is a jump when (a) its largest step is at least
  ``JUMP_NEIGHBOURS`` times the second largest step within +-1 s around it (the steps next to
  it left out): a smooth turn, whose steps are all large, is not one; (b) its net change
  D = e_after - e_before is at least half its largest departure (a lone wrong pose returns and
  is not one); (c) it persists: the median error over the poses after it, minus the median
  over the poses before it (+-0.5 s, at least 5 poses, stopping at the neighbouring events),
  has at least ``PERSIST`` of |D| along D, and over +-2 s ``PERSIST_FAR`` of it; two events
  within those 2 s whose changes undo each other (an excursion and its return) are none;
  (d) at least ``MIN_SIDE`` poses lie on either side; (e) a step over a stretch without pairs
  (longer than 10 median intervals and 1 s: the reference lost the platform, or pairs were
  missed), over which the error also drifts unseen, only when it is one of the two largest such
  steps of the run and ``JUMP_NEIGHBOURS`` times the third largest. With
  ``relation`` rot or full the rotation error (as a rotation vector, degrees) is searched the
  same way. A jump's ``kind``: ``loop_closure`` when the mean error |e| over 0.5 s after it is
  smaller than over 0.5 s before it by half the jump's size or more (it takes error back),
  ``tracking_failure`` when it is larger by as much, else ``unknown``.
- **drift**: the growth of the error with the distance travelled, from the relative errors over
  segments (alignment-free, as the KITTI devkit and rpg measure it): segments of the KITTI
  lengths (100 .. 800 m) on paths of 200 m or more, else of 10 .. 50 % of the path, starting
  every ceil(n / 1000) poses; for each, with G the reference and P
  the estimate from its first pose f to its last l (the first whose travelled distance exceeds
  f's by the length),
  E = inv(inv(P_f) P_l) inv(G_f) G_l, and drift = mean |t(E)| / length (%) and
  mean angle(E) / length (deg/100 m). A platform that travels under ``MOVING_MIN_M`` gets it per
  second instead (segments of 10 .. 50 % of the duration: m/s, deg/s). Beside it, ``trend``: the
  least-squares line through the error norms |e_i| against the distance (the curve a figure
  draws), with its R^2; under ``WEAK_TREND_R2`` the trend is weak and no line is drawn. For
  sim3 also the Sim(3) scale of windows of 10 % of the path every 5 %: its range.
- **shares**, the variance of e explained step by step (var(x) = mean |x - mean x|^2): the jumps
  J (the event changes D, cumulated) explain var(e) - var(e - J); the slow part S of the rest
  (its moving mean over ~1 s, or ~1 m without stamps) explains var(e - J) - var(e - J - S); the
  noise is what is left, var(e - J - S). Each share is that over var(e): each in [0, 1], the
  three add up to 1 (a part that would not lower the variance explains 0 and is not taken
  out). ``noise.rms_m`` is the RMS of e - J - S. ``dominant`` is the part with the largest share.

:func:`~slameval.metrics.motion_jumps.motion_outliers` is the step detector on a lone
trajectory's own motion, for ``slameval info``.

This module computes the shares and puts the diagnosis together; the jumps are found by
:mod:`slameval.metrics.diagnosis_jumps`, the drift measured by :mod:`slameval.metrics.diagnosis_drift`,
the moving windows come from :mod:`slameval.metrics.windows` and the result types from
:mod:`slameval.metrics.diagnosis_results`.
"""

from __future__ import annotations

import numpy as np

from slameval.core.rotations import quat_conjugate, quat_log, quat_multiply, vector_norms
from slameval.core.stats import median
from slameval.core.timestamps import median_period
from slameval.core.trajectory import Trajectory
from slameval.metrics.diagnosis_drift import error_trend, scale_drift, segment_drift
from slameval.metrics.diagnosis_jumps import (
    LEVEL_FAR,
    LEVEL_POSES,
    LEVEL_S,
    NEIGHBOUR_MIN_STEPS,
    NEIGHBOUR_S,
    jump_event,
    level_shifts,
    merge_events,
)
from slameval.metrics.diagnosis_results import Diagnosis, Drift, ErrorTrend, Explained, NoiseLevel
from slameval.metrics.windows import moving_mean, poses_per, variance, window_bounds

__all__ = ["Diagnosis", "diagnose"]  # Diagnosis: the result, from diagnosis_results

HOLE_PERIODS, HOLE_S = 10.0, 1.0  # a step over max(10 median intervals, 1 s) spans a stretch without pairs
SLOW_WINDOW_S = 1.0  # the slow part: the moving mean over 1 s ...
SLOW_WINDOW_M = 1.0  # ... or over 1 m of the reference's path without stamps


def diagnose(ref: Trajectory, est_aligned: Trajectory, errors: np.ndarray | None = None, *, align: str,
             relation: str = "trans", time_origin_ns: int | None = None,
             tracking_gaps_s: tuple[tuple[float, float], ...] = ()) -> Diagnosis:
    """The diagnosis of matched, aligned poses (``ApeResult.ref``, ``.est_aligned``); ``errors``
    are the per-pose trans errors (m) when ``relation`` is trans (``ApeResult.errors``), else they
    are computed from the positions; ``align`` the alignment method used; ``time_origin_ns`` the
    reference's first stamp as read (jumps' ``t_s`` count from it; the first matched stamp
    without it); ``tracking_gaps_s`` the coverage's gaps (seconds from that origin), across which
    no step is a jump. See the module docstring."""
    n = len(ref)
    if len(est_aligned) != n:
        raise ValueError(f"ref and est_aligned must be matched pairs, got {n} and {len(est_aligned)} poses")
    e = est_aligned.positions - ref.positions
    if relation == "trans" and errors is not None:
        norm = np.asarray(errors, dtype=np.float64)
        if norm.shape != (n,):
            raise ValueError(f"errors must have shape ({n},), got {norm.shape}")
    else:
        norm = vector_norms(e)
    stamps = est_aligned.stamps_ns
    dist = ref.distances()
    scale = scale_drift(ref.positions, est_aligned.positions, dist) if align == "sim3" else None
    trend = error_trend(norm, dist) if n else ErrorTrend(0.0, 0.0, 0.0)

    basis, lengths, rates, n_segments = segment_drift(ref, est_aligned, dist)

    def drift(share: float) -> Drift:
        per_100 = 100.0 if basis == "distance" else 1.0
        trans = None if rates["trans"] is None else per_100 * rates["trans"]
        rot = None if rates["rot"] is None else per_100 * rates["rot"]
        if basis == "distance":
            return Drift(basis, trans, rot, None, None, lengths, n_segments, share, trend, scale)
        return Drift(basis, None, None, trans, rot, lengths, n_segments, share, trend, scale)

    var_e = variance(e) if n else 0.0
    # below ~64 ulps of the coordinates the error is round-off: it does not vary
    resolution = 64 * np.finfo(np.float64).eps * max(1.0, float(np.abs(ref.positions).max()) if n else 1.0)
    if n < 2 or not var_e > resolution * resolution:
        return Diagnosis(None, drift(0.0), (), NoiseLevel(0.0, 0.0, None, None), Explained(0.0, 0.0, 0.0))
    # jumps: in the position error, and for rot / full in the rotation error too
    allowed = np.ones(n - 1, dtype=bool)
    ref_stamps = ref.stamps_ns  # the reference's clock, where t_s and the gaps count
    origin_ns = time_origin_ns if time_origin_ns is not None else (None if ref_stamps is None else int(ref_stamps[0]))
    if ref_stamps is not None and tracking_gaps_s:
        assert origin_ns is not None
        middles = np.array([0.5 * (a + b) for a, b in tracking_gaps_s])
        k = np.searchsorted((ref_stamps - origin_ns) * 1e-9, middles) - 1  # the step over each gap's middle
        allowed[k[(k >= 0) & (k < n - 1)]] = False
    period = 0.0 if stamps is None else median_period(stamps)
    hole = np.zeros(n - 1, dtype=bool)
    if stamps is not None:  # steps over a stretch without pairs: max(HOLE_PERIODS median intervals, HOLE_S)
        hole = np.diff(stamps) > max(HOLE_PERIODS * period, HOLE_S * 1e9)
    neighbours = poses_per(period, NEIGHBOUR_S, NEIGHBOUR_MIN_STEPS, 10**6, NEIGHBOUR_MIN_STEPS)
    level = poses_per(period, LEVEL_S, *LEVEL_POSES, LEVEL_POSES[0])
    far = poses_per(period, LEVEL_FAR * LEVEL_S, level, LEVEL_FAR * LEVEL_POSES[1], LEVEL_FAR * LEVEL_POSES[0])
    events = level_shifts(e, allowed, hole, neighbours, level, far)
    rot_err = None
    q_ref, q_est = ref.orientations_xyzw, est_aligned.orientations_xyzw
    if q_ref is not None and q_est is not None and (events or relation in ("rot", "full")):
        rot_err = quat_multiply(quat_conjugate(q_ref), q_est)  # the rotation error R_ref^T R_est
        if relation in ("rot", "full"):
            rot_events = level_shifts(np.degrees(quat_log(rot_err)), allowed, hole, neighbours, level, far)
            events = merge_events(events, rot_events)
    # shares, step by step: the jumps, the slow part of the rest, the noise that is left
    rest = e
    share_jumps = 0.0
    if events:
        first = np.array([a for a, _ in events])
        last = np.array([b for _, b in events])
        changes = np.zeros((n - 1, 3))
        changes[last] = e[last + 1] - e[first]  # each event's net change, from the pose after it
        jump_part = np.zeros_like(e)
        np.cumsum(changes, axis=0, out=jump_part[1:])
        var_j = variance(e - jump_part)
        if var_j < var_e:
            rest, share_jumps = e - jump_part, (var_e - var_j) / var_e
    if stamps is not None:
        lo, hi = window_bounds(stamps, int(SLOW_WINDOW_S * 1e9))
    else:
        lo, hi = window_bounds(dist, SLOW_WINDOW_M)
    slow = moving_mean(rest, lo, hi)
    var_rest, var_noise = variance(rest), variance(rest - slow)
    share_drift = 0.0
    noise_part = rest
    if var_noise < var_rest:
        noise_part, share_drift = rest - slow, (var_rest - var_noise) / var_e
    share_noise = max(0.0, 1.0 - share_jumps - share_drift)
    explained = Explained(share_drift, share_jumps, share_noise)
    centred = noise_part - noise_part.mean(axis=0)
    noise = NoiseLevel(float(np.sqrt(np.einsum("ij,ij->", centred, centred) / n)), share_noise,
                       SLOW_WINDOW_S if stamps is not None else None, None if stamps is not None else SLOW_WINDOW_M)
    step = vector_norms(np.diff(e, axis=0))
    step_median = max(median(step), 1e-300)
    jumps = tuple(jump_event(a, b, e, step, step_median, norm, rot_err, stamps, ref_stamps, origin_ns, level)
                  for a, b in events)
    shares = {"drift": share_drift, "jumps": share_jumps, "noise": share_noise}
    return Diagnosis(max(shares, key=lambda k: shares[k]), drift(share_drift), jumps, noise, explained)
