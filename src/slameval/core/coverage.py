"""How much of the reference a matched estimate covers.

The matched poses (in the reference's clock) form segments, broken where two consecutive
matched poses are more than ``max(10 x the median period, 1 s)`` apart, the period being the
sparser trajectory's (the estimate's, unless the reference is sparser: matched poses can be no
denser than either). The longer of the two, so that neither a keyframe estimate's sparsity nor
the jitter of a fast one counts as lost tracking. Then:

- ``ref_time_fraction``: the part of the reference's time span inside the segments;
- ``ref_path_fraction``: the part of the reference's path length inside the segments;
- ``gaps``: the stretches of the reference's span outside every segment that are longer than
  the break limit (before the first and after the last matched pose included), in seconds
  from the reference's first stamp as read.

The reference's span is its poses within the ``t_start`` / ``t_end`` crop of the association
when there is one. Index-matched trajectories (KITTI files without times) are measured the same
way on frame indices (a break: more than 10 frames), so ``gaps`` then hold frame indices; index
association pairs every pose, so there are none.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from slameval.core.associate import SyncOptions
from slameval.core.timestamps import median_period, seconds_to_ns
from slameval.core.trajectory import Trajectory

BREAK_PERIODS = 10.0
BREAK_MIN_S = 1.0


@dataclass(frozen=True)
class Coverage:
    """``n_ref`` / ``n_est`` poses of the reference / estimate (within the crop), ``n_matched``
    pairs, the fractions of the reference's time span and path inside the matched segments
    (None when the reference has no span or no path), the ``gaps`` [(start, end)] in seconds from
    the reference's first stamp (frame indices when ``basis`` is "index"), and the break limit."""

    n_ref: int
    n_est: int
    n_matched: int
    ref_time_fraction: float | None
    ref_path_fraction: float | None
    gaps: tuple[tuple[float, float], ...]
    break_limit: float
    basis: str = "time"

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
        }


def measure_coverage(
    ref_stamps: np.ndarray,
    ref_distance: np.ndarray,
    est_stamps: np.ndarray,
    matched_stamps: np.ndarray,
    origin: float,
    min_break: float = BREAK_MIN_S,
    basis: str = "time",
) -> Coverage:
    """The :class:`Coverage` of the sorted ``matched_stamps`` (the matched pairs' reference-clock
    stamps, in order as every association returns them) over the reference (sorted
    ``ref_stamps`` with the travelled distance ``ref_distance`` at each, m) and the estimate's
    sorted stamps ``est_stamps`` (in the reference's clock), all float64 in the same unit
    (seconds, or frame indices with ``min_break`` 0 and ``basis`` "index"); ``origin`` is the
    reference's first stamp as read, from which ``gaps`` count."""
    m = matched_stamps
    period = max(median_period(est_stamps), median_period(ref_stamps))
    limit = max(BREAK_PERIODS * period, min_break)
    n_ref, n_est, n_matched = len(ref_stamps), len(est_stamps), len(m)
    if n_matched == 0 or n_ref == 0:
        return Coverage(n_ref, n_est, n_matched, 0.0, 0.0, (), limit, basis)
    breaks = np.flatnonzero(np.diff(m) > limit)
    r0, r1 = float(ref_stamps[0]), float(ref_stamps[-1])
    seg_start = np.clip(np.concatenate([m[:1], m[breaks + 1]]), r0, r1)
    seg_end = np.clip(np.concatenate([m[breaks], m[-1:]]), r0, r1)
    # a lone matched pose covers no time: its neighbouring gaps are one
    lasting = seg_end > seg_start
    if lasting.any():
        seg_start, seg_end = seg_start[lasting], seg_end[lasting]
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
    return Coverage(n_ref, n_est, n_matched, time_fraction, path_fraction, gaps, limit, basis)


def trajectory_coverage(ref: Trajectory, est: Trajectory, matched_ref: Trajectory,
                        sync: SyncOptions = SyncOptions()) -> Coverage:
    """The :class:`Coverage` of the matched reference poses ``matched_ref`` (what
    :func:`~slameval.core.associate.synchronize` returned for ``ref`` and ``est`` under
    ``sync``) over ``ref`` as read, within ``sync``'s ``t_start`` / ``t_end`` crop. The
    trajectories' stamps are sorted (as read and as associated)."""
    if ref.stamps_ns is None or est.stamps_ns is None or matched_ref.stamps_ns is None:
        # index-matched: the frame indices stand for the stamps (every pose is paired)
        return measure_coverage(np.arange(len(ref), dtype=np.float64), ref.distances(),
                                np.arange(len(est), dtype=np.float64),
                                np.arange(len(matched_ref), dtype=np.float64), 0.0, 0.0, "index")
    origin_ns = int(ref.stamps_ns[0])
    rs = ref.stamps_ns - origin_ns
    es = est.stamps_ns + (seconds_to_ns(sync.offset) - origin_ns)
    ref_w = ref
    if sync.t_start is not None or sync.t_end is not None:
        big = int(np.iinfo(np.int64).max)
        lo = -big if sync.t_start is None else max(seconds_to_ns(sync.t_start) - origin_ns, -big)
        hi = big if sync.t_end is None else min(seconds_to_ns(sync.t_end) - origin_ns, big)
        inside = (rs >= lo) & (rs <= hi)
        ref_w, rs, es = ref.subset(inside), rs[inside], es[(es >= lo) & (es <= hi)]
    return measure_coverage(rs / 1e9, ref_w.distances(), es / 1e9, (matched_ref.stamps_ns - origin_ns) / 1e9, 0.0)


# results are ranked against each other (a "best" mark) only when their coverages are within
# this many percentage points of the best coverage among them
COMPARABLE_POINTS = 5.0


def is_comparable(percent: float | None, best_percent: float | None) -> bool:
    """Whether a result covering ``percent`` % may be ranked beside the best coverage
    ``best_percent`` % (within :data:`COMPARABLE_POINTS`); an unknown coverage takes part."""
    return percent is None or best_percent is None or percent >= best_percent - COMPARABLE_POINTS
