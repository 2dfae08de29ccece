"""How much of the reference an estimate covers: where it tracked, and where pairs were missed.

The estimate's own poses inside the reference's span (in the reference's clock) form tracking
segments, broken where two consecutive estimate poses are more than
``max(10 x the estimate's median period, 1 s)`` apart (so that a keyframe estimate's sparsity is
not lost tracking). Then:

- ``ref_time_fraction``: the part of the reference's time span inside the segments (the
  tracking coverage, what ``coverage_pct`` and every ranking by coverage read);
- ``ref_path_fraction``: the part of the reference's path length inside the segments;
- ``gaps``: the stretches of the reference's span where the estimate has no pose for longer
  than the break limit (before its first and after its last pose included), in seconds from
  the reference's first stamp as read: tracking loss, not missed pairs;
- ``unmatched_est``: estimate poses inside the reference's span that are in no pair (an
  association miss: no reference pose within ``max_dt``, or a reference gap), counted when the
  estimate is not the denser of the two (a denser estimate's poses are left unpaired by design;
  None then). The ``association_misses`` warning says when they are 10 % of the estimate or more.

The reference's span is its poses within the ``t_start`` / ``t_end`` crop of the association
when there is one. Index-matched trajectories (KITTI files without times) are measured the same
way on frame indices (a break: more than 10 frames), so ``gaps`` then hold frame indices; index
association pairs every pose, so there are none.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from slameval.core.associate import SyncInfo, SyncOptions
from slameval.core.errors import ResultWarning
from slameval.core.timestamps import median_period, seconds_to_ns
from slameval.core.trajectory import Trajectory

BREAK_PERIODS = 10.0
BREAK_MIN_S = 1.0


@dataclass(frozen=True)
class Coverage:
    """``n_ref`` / ``n_est`` poses of the reference / estimate (within the crop), ``n_matched``
    pairs, the fractions of the reference's time span and path inside the tracking segments
    (None when the reference has no span or no path), the ``gaps`` [(start, end)] in seconds from
    the reference's first stamp (frame indices when ``basis`` is "index"), the break limit, and
    ``unmatched_est`` (see the module docstring)."""

    n_ref: int
    n_est: int
    n_matched: int
    ref_time_fraction: float | None
    ref_path_fraction: float | None
    gaps: tuple[tuple[float, float], ...]
    break_limit: float
    basis: str = "time"
    unmatched_est: int | None = None

    @property
    def percent(self) -> float | None:
        """100 x ``ref_time_fraction`` (None when that is)."""
        return None if self.ref_time_fraction is None else 100.0 * self.ref_time_fraction

    def to_dict(self) -> dict[str, Any]:
        key = "s" if self.basis == "time" else "index"
        return {
            "n_ref": self.n_ref,
            "n_est": self.n_est,
            "n_matched": self.n_matched,
            "ref_time_fraction": self.ref_time_fraction,
            "ref_path_fraction": self.ref_path_fraction,
            "gaps": [{f"start_{key}": a, f"end_{key}": b} for a, b in self.gaps],
            "break_limit": self.break_limit,
            "basis": self.basis,
            "unmatched_est": self.unmatched_est,
        }

    def warnings(self, sync: SyncInfo) -> tuple[ResultWarning, ...]:
        """``association_misses`` when ``unmatched_est`` is MISSES_WARN or more of the estimate's
        poses, saying what to change for the association ``sync`` that was used."""
        if not self.unmatched_est or self.unmatched_est < MISSES_WARN * self.n_est:
            return ()
        share = 100.0 * self.unmatched_est / self.n_est
        in_gaps = min(sync.n_est_in_ref_gaps or 0, self.unmatched_est)
        rest = self.unmatched_est - in_gaps
        said = []
        if in_gaps:
            said.append(f"{'all' if not rest else in_gaps} lie in gaps of the reference (its poses more than 3 median "
                        "periods apart), which no association pairs")
        if rest:
            if sync.method == "interpolate":
                fix = "give a larger --max-gap"
                why = "lie where the reference's poses are further apart than max-gap"
            else:
                fix = "give a larger --max-dt, or --sync interpolate"
                why = f"have no reference pose within max-dt {sync.max_dt:g} s"
            said.append(f"{'they' if not in_gaps else rest} {why}: to pair them, {fix}")
        return (ResultWarning(
            "association_misses",
            f"{self.unmatched_est} of the {self.n_est} estimate poses ({share:.0f} %) inside the reference's span "
            f"are in no pair, which is not tracking loss: " + "; ".join(said),
            unmatched_est=self.unmatched_est, n_est=self.n_est, in_reference_gaps=in_gaps, method=sync.method,
            max_dt=sync.max_dt),)


# the association_misses warning: unpaired estimate poses inside the reference's span, as a share
# of the estimate's poses
MISSES_WARN = 0.10


def measure_coverage(
    ref_stamps: np.ndarray,
    ref_distance: np.ndarray,
    est_stamps: np.ndarray,
    n_matched: int,
    origin: float,
    min_break: float = BREAK_MIN_S,
    basis: str = "time",
    unmatched_est: int | None = None,
) -> Coverage:
    """The :class:`Coverage` of the estimate's sorted stamps ``est_stamps`` (in the reference's
    clock) over the reference (sorted ``ref_stamps`` with the travelled distance
    ``ref_distance`` at each, m), all float64 in the same unit (seconds, or frame indices with
    ``min_break`` 0 and ``basis`` "index"); ``n_matched`` pairs were formed; ``origin`` is the
    reference's first stamp as read, from which ``gaps`` count."""
    n_ref, n_est = len(ref_stamps), len(est_stamps)
    if n_ref == 0:
        return Coverage(n_ref, n_est, n_matched, 0.0, 0.0, (), min_break, basis, unmatched_est)
    r0, r1 = float(ref_stamps[0]), float(ref_stamps[-1])
    m = est_stamps[(est_stamps >= r0) & (est_stamps <= r1)]
    limit = max(BREAK_PERIODS * median_period(m), min_break)
    if len(m) == 0:
        return Coverage(n_ref, n_est, n_matched, 0.0, 0.0, ((r0 - origin, r1 - origin),) if r1 > r0 else (), limit,
                        basis, unmatched_est)
    breaks = np.flatnonzero(np.diff(m) > limit)
    seg_start = np.concatenate([m[:1], m[breaks + 1]])
    seg_end = np.concatenate([m[breaks], m[-1:]])
    # a lone pose covers no time, but it splits the gap around it: a gap holds no estimate pose
    span = r1 - r0
    time_fraction = float(np.sum(seg_end - seg_start) / span) if span > 0 else None
    path = float(ref_distance[-1])
    path_fraction = None
    if path > 0:
        covered = np.interp(seg_end, ref_stamps, ref_distance) - np.interp(seg_start, ref_stamps, ref_distance)
        path_fraction = float(min(np.sum(covered) / path, 1.0))
    holes_start = np.concatenate([[r0], seg_end])
    holes_end = np.concatenate([seg_start, [r1]])
    long_ = (holes_end - holes_start) > limit
    gaps = tuple((float(a - origin), float(b - origin)) for a, b in zip(holes_start[long_], holes_end[long_]))
    return Coverage(n_ref, n_est, n_matched, time_fraction, path_fraction, gaps, limit, basis, unmatched_est)


def trajectory_coverage(ref: Trajectory, est: Trajectory, sync_info: SyncInfo,
                        sync: SyncOptions = SyncOptions()) -> Coverage:
    """The :class:`Coverage` of ``est`` over ``ref`` as read, within ``sync``'s ``t_start`` /
    ``t_end`` crop, for the association ``sync_info`` that
    :func:`~slameval.core.associate.synchronize` returned for them under ``sync``. The
    trajectories' stamps are sorted (as read and as associated)."""
    if ref.stamps_ns is None or est.stamps_ns is None:
        # index-matched: the frame indices stand for the stamps (every pose is paired)
        return measure_coverage(np.arange(len(ref), dtype=np.float64), ref.distances(),
                                np.arange(len(est), dtype=np.float64), sync_info.n_matched, 0.0, 0.0, "index", 0)
    origin_ns = int(ref.stamps_ns[0])
    rs = ref.stamps_ns - origin_ns
    es = (est.stamps_ns + np.int64(seconds_to_ns(sync.offset))) - np.int64(origin_ns)  # in range: synchronize checked
    ref_w = ref
    if sync.t_start is not None or sync.t_end is not None:
        big = int(np.iinfo(np.int64).max)
        lo = -big if sync.t_start is None else max(seconds_to_ns(sync.t_start) - origin_ns, -big)
        hi = big if sync.t_end is None else min(seconds_to_ns(sync.t_end) - origin_ns, big)
        inside = (rs >= lo) & (rs <= hi)
        ref_w, rs, es = ref.subset(inside), rs[inside], es[(es >= lo) & (es <= hi)]
    unmatched = None
    if sync_info.n_est_inside is not None and sync_info.n_est_paired is not None and len(es) <= len(rs):
        unmatched = sync_info.n_est_inside - sync_info.n_est_paired
    return measure_coverage(rs / 1e9, ref_w.distances(), es / 1e9, sync_info.n_matched, 0.0,
                            unmatched_est=unmatched)


# results are ranked against each other (a "best" mark) only when their coverages are within
# this many percentage points of the best coverage among them
COMPARABLE_POINTS = 5.0


def is_comparable(percent: float | None, best_percent: float | None) -> bool:
    """Whether a result covering ``percent`` % may be ranked beside the best coverage
    ``best_percent`` % (within :data:`COMPARABLE_POINTS`); an unknown coverage takes part."""
    return percent is None or best_percent is None or percent >= best_percent - COMPARABLE_POINTS
