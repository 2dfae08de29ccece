"""Time association: which estimate pose goes with which reference pose.

All stamps are int64 nanoseconds and all arithmetic on them is exact. Every function works
on sorted stamp arrays with ``searchsorted``; none scans pairs.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from slameval.core.errors import SlamevalError, warn
from slameval.core.options import MAX_SECONDS, build_options, check_options, option
from slameval.core.rotations import interpolate_poses
from slameval.core.timestamps import (
    check_span,
    median_period,
    ns_to_float_seconds,
    saturating_add,
    seconds_to_ns,
    shift_stamps,
)
from slameval.core.trajectory import Trajectory

# Decisions closer than this to a tie or to max_dt are taken as evo takes them, comparing
# float64 seconds (whose rounding at ~1e9 s is ~240 ns), so that the same pairs form.
FLOAT_AMBIGUITY_NS = 2000


def associate_nearest(
    ref_ns: np.ndarray, est_ns: np.ndarray, max_dt_ns: int, offset_ns: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """evo's pairs: each pose of the trajectory with fewer poses (the estimate when both have
    as many) takes the pose of the other whose stamp is nearest, if |dt| <= max_dt.

    ``offset_ns`` is added to the estimate stamps. A tie goes to the earlier stamp; among
    equal stamps the candidate below is the last of them and the one above the first. A pose
    of the longer trajectory may serve twice. Ties and |dt| = max_dt to within 2 us are
    decided in float64 seconds, as evo does, so that the same pairs form.
    Returns (ref_index, est_index), int64.
    """
    est_ns = est_ns + offset_ns
    ref_is_short = len(ref_ns) < len(est_ns)
    short, long_ = (ref_ns, est_ns) if ref_is_short else (est_ns, ref_ns)
    short_idx, long_idx = _nearest(short, long_, max_dt_ns)
    return (short_idx, long_idx) if ref_is_short else (long_idx, short_idx)


def _nearest(short: np.ndarray, long_: np.ndarray, max_dt_ns: int) -> tuple[np.ndarray, np.ndarray]:
    if len(long_) == 0 or len(short) == 0:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty
    above = np.searchsorted(long_, short, side="right")
    above_c = np.minimum(above, len(long_) - 1)
    below_c = np.maximum(above - 1, 0)
    d_above = np.where(above < len(long_), long_[above_c] - short, np.iinfo(np.int64).max)
    d_below = np.where(above > 0, short - long_[below_c], np.iinfo(np.int64).max)
    take_above = d_above < d_below
    d_best = np.where(take_above, d_above, d_below)
    ok = d_best <= max_dt_ns
    near_tie = np.abs(d_above - d_below) <= FLOAT_AMBIGUITY_NS
    near_limit = np.abs(d_best - max_dt_ns) <= FLOAT_AMBIGUITY_NS
    amb = np.flatnonzero((near_tie | near_limit) & (above > 0) & (above < len(long_)))
    if amb.size:
        s = ns_to_float_seconds(short[amb])
        fa = ns_to_float_seconds(long_[above_c[amb]]) - s
        fb = s - ns_to_float_seconds(long_[below_c[amb]])
        limit = max_dt_ns / 1e9
        take_above[amb] = (fa <= limit) & (fa < fb)
        ok[amb] = take_above[amb] | ((fb <= limit) & (fb <= fa))
    best = np.where(take_above, above_c, below_c)
    return np.flatnonzero(ok).astype(np.int64), best[ok].astype(np.int64)


def associate_one_to_one(
    ref_ns: np.ndarray, est_ns: np.ndarray, max_dt_ns: int, offset_ns: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """The TUM benchmark's (and rpg's) greedy one-to-one matching.

    Candidates are all pairs with |t_ref - (t_est + offset)| < max_dt (strict); taken in order
    of (|dt|, ref index, est index), each pose at most once. |dt| is compared in float64
    seconds as those scripts compute it, so near-ties resolve as theirs do. Computed by rounds
    of locally dominant candidates, which gives exactly the greedy result. Returns pairs
    sorted by ref.
    """
    margin = max_dt_ns + FLOAT_AMBIGUITY_NS
    shifted = est_ns + offset_ns
    lo = np.searchsorted(ref_ns, saturating_add(shifted, -margin), side="left")
    hi = np.searchsorted(ref_ns, saturating_add(shifted, margin), side="right")
    counts = np.maximum(hi - lo, 0)
    ei = np.repeat(np.arange(len(est_ns), dtype=np.int64), counts)
    starts = np.repeat(lo - np.concatenate([[0], np.cumsum(counts)[:-1]]), counts)
    ri = (np.arange(counts.sum(), dtype=np.int64) + starts).astype(np.int64)
    dt = np.abs(ns_to_float_seconds(ref_ns[ri]) - (ns_to_float_seconds(est_ns[ei]) + offset_ns / 1e9))
    inside = dt < max_dt_ns / 1e9
    ri, ei, dt = ri[inside], ei[inside], dt[inside]
    order = np.lexsort((ei, ri, dt))
    ri, ei = ri[order], ei[order]
    rank = np.arange(len(ri))
    out_r, out_e = [], []
    while len(ri):
        best_r = np.full(len(ref_ns), len(ri), dtype=np.int64)
        best_e = np.full(len(est_ns), len(ri), dtype=np.int64)
        np.minimum.at(best_r, ri, rank)
        np.minimum.at(best_e, ei, rank)
        take = (best_r[ri] == rank) & (best_e[ei] == rank)
        out_r.append(ri[take])
        out_e.append(ei[take])
        used_r = np.zeros(len(ref_ns), dtype=bool)
        used_e = np.zeros(len(est_ns), dtype=bool)
        used_r[ri[take]] = True
        used_e[ei[take]] = True
        keep = ~(used_r[ri] | used_e[ei])
        ri, ei = ri[keep], ei[keep]
        rank = np.arange(len(ri))
    r = np.concatenate(out_r) if out_r else np.zeros(0, dtype=np.int64)
    e = np.concatenate(out_e) if out_e else np.zeros(0, dtype=np.int64)
    order = np.argsort(r, kind="stable")
    return r[order], e[order]


def interpolate_at(traj: Trajectory, stamps_ns: np.ndarray) -> Trajectory:
    """Poses of ``traj`` at ``stamps_ns``: linear in position, slerp in rotation.

    Stamps before the first or after the last pose take that end pose (never extrapolated).
    Covariances are not interpolated: each stamp takes the nearer bracketing pose's; velocities
    are, linearly.
    ``traj`` must have stamps.
    """
    s = _stamps(traj)
    n = len(traj)
    if n < 2:
        raise SlamevalError(f"cannot interpolate {traj.name or 'a trajectory'}: it has {n} pose(s)")
    nxt = np.clip(np.searchsorted(s, stamps_ns, side="left"), 1, n - 1)
    prv = nxt - 1
    gap = s[nxt] - s[prv]
    # the fraction as evo computes it, from float64 seconds, so that its numbers are reproduced
    t, t0, t1 = (ns_to_float_seconds(x) for x in (stamps_ns, s[prv], s[nxt]))
    frac = np.where(gap > 0, (t - t0) / np.where(gap > 0, t1 - t0, 1.0), 0.0)
    frac = np.clip(frac, 0.0, 1.0)
    p, q = interpolate_poses(traj.positions, traj.orientations_xyzw, prv, nxt, frac)
    pos_cov = ori_cov = None
    if traj.has_covariances:  # the nearer pose's rows only, not a subset of every array
        near = np.where(frac <= 0.5, prv, nxt)
        pos_cov = None if traj.position_cov is None else traj.position_cov.take(near, axis=0)
        ori_cov = None if traj.orientation_cov is None else traj.orientation_cov.take(near, axis=0)
    v = None
    if traj.velocities is not None:  # linear, as the positions
        v = traj.velocities[prv] + frac[:, None] * (traj.velocities[nxt] - traj.velocities[prv])
    return Trajectory(p, q, stamps_ns, traj.name, position_cov=pos_cov, orientation_cov=ori_cov, velocities=v)


SYNC_METHODS = ("nearest", "interpolate")


@dataclass(frozen=True)
class SyncOptions:
    """How poses are paired (times in seconds; the offset is added to the estimate's stamps)."""

    method: str = option("nearest", "nearest stamp, or the denser trajectory interpolated", choices=SYNC_METHODS,
                         flag="--sync", group="association")
    max_dt: float = option(0.01, "largest stamp difference of a pair", minimum=0.0, maximum=MAX_SECONDS, unit="s",
                           metavar="S", group="association")
    offset: float = option(0.0, "seconds added to the estimate's stamps", minimum=-MAX_SECONDS, maximum=MAX_SECONDS,
                           unit="s", metavar="S", group="association")
    one_to_one: bool = option(False, "greedy one-to-one matching with strict |dt| < max_dt (TUM / rpg scripts)",
                              group="association")
    max_gap: float | None = option(None, "with interpolation: pair every pose whose two poses around it on the "
                                         "denser trajectory are at most this far apart (default: 3 of its median "
                                         "periods, and every pair within max_dt as evo)",
                                   minimum=0.0, maximum=MAX_SECONDS, unit="s", metavar="S", group="association")
    t_start: float | None = option(None, "ignore poses before this time (reference clock)", minimum=-MAX_SECONDS,
                                   maximum=MAX_SECONDS, unit="s", metavar="S", group="association")
    t_end: float | None = option(None, "ignore poses after this time (reference clock)", minimum=-MAX_SECONDS,
                                 maximum=MAX_SECONDS, unit="s", metavar="S", group="association")

    def __post_init__(self) -> None:
        check_options(self)


SyncArg = SyncOptions | Mapping[str, Any]  # what the metrics take as ``sync``


def sync_options(sync: SyncArg) -> SyncOptions:
    """``sync`` as :class:`SyncOptions`: itself, or a mapping of its fields (``{"max_dt":
    0.02}``), validated like the class."""
    return sync if isinstance(sync, SyncOptions) else build_options(SyncOptions, sync)


@dataclass(frozen=True)
class SyncInfo:
    """What association did: method, options, how many pairs, and |dt| statistics (s);
    ``n_est_inside`` estimate poses lie within the reference's first .. last stamp, of which
    ``n_est_paired`` are in a pair (by index: every pose; None when not measured) and
    ``n_est_in_ref_gaps`` of the rest lie in gaps of the reference, where no pair can form."""

    method: str
    max_dt: float | None
    offset: float
    n_matched: int
    n_ref: int
    n_est: int
    dt_mean: float | None = None
    dt_max: float | None = None
    n_est_inside: int | None = None
    n_est_paired: int | None = None
    n_est_in_ref_gaps: int | None = None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def synchronize(
    ref: Trajectory, est: Trajectory, options: SyncOptions = SyncOptions()
) -> tuple[Trajectory, Trajectory, SyncInfo]:
    """Matched copies (ref_i, est_i) of equal length, and what was done.

    Trajectories without stamps (KITTI) are paired by index and must have equal lengths.
    """
    if not ref.has_stamps or not est.has_stamps:
        if ref.has_stamps != est.has_stamps:
            missing = est.name if ref.has_stamps else ref.name
            raise SlamevalError(
                f"{missing or 'one trajectory'} has no timestamps and the other has; give its "
                "times file or use two index-matched KITTI files"
            )
        if len(ref) != len(est):
            raise SlamevalError(
                f"KITTI files are matched by index but have {len(ref)} (reference) and "
                f"{len(est)} (estimate) poses; the counts must be equal (or give their times files)"
            )
        if options != SyncOptions(max_dt=options.max_dt):
            warn("poses without timestamps are matched by index: `offset`, `method` interpolate, "
                 "`one_to_one`, `t_start` and `t_end` do not apply")
        return ref, est, SyncInfo("index", None, 0.0, len(ref), len(ref), len(est), n_est_inside=len(est),
                                  n_est_paired=len(est))
    offset_ns = seconds_to_ns(options.offset)
    max_dt_ns = seconds_to_ns(options.max_dt)
    # the estimate's stamps plus the offset, and every difference of stamps, stay within int64
    shifted = shift_stamps(_stamps(est), offset_ns, f"`offset` {options.offset:g} s")
    check_span("the reference and the estimate (plus `offset`)", _stamps(ref), shifted)
    ref_w, est_w = _window(ref, est, options, offset_ns)
    ref_s, est_s = _stamps(ref_w), _stamps(est_w)
    if options.one_to_one:
        ri, ei = associate_one_to_one(ref_s, est_s, max_dt_ns, offset_ns)
        method = "nearest-one-to-one"
    else:
        ri, ei = associate_nearest(ref_s, est_s, max_dt_ns, offset_ns)
        method = "nearest"
    if len(ri) == 0 and options.method != "interpolate":
        raise SlamevalError(_no_match_message(ref_w, est_w, options))
    if options.method == "interpolate":
        for traj in (ref_w, est_w):
            if len(traj) < 2:
                raise SlamevalError(f"cannot interpolate {traj.name or 'a trajectory'}: it has {len(traj)} pose(s)"
                                    f"{' within `t_start` .. `t_end`' if options.t_start or options.t_end else ''}")
        if len(ref_w) >= len(est_w):  # resample the denser reference at the estimate's stamps
            ei, dense_at, dt_ns = _interpolation_pairs(ref_s, est_s + offset_ns, ei, options.max_gap)
            est_m = est_w.subset(ei)
            ref_m = interpolate_at(ref_w, _stamps(est_m) + offset_ns)
            paired_est = ei
        else:
            ri, dense_at, dt_ns = _interpolation_pairs(est_s + offset_ns, ref_s, ri, options.max_gap)
            ref_m = ref_w.subset(ri)
            est_m = interpolate_at(est_w, _stamps(ref_m) - offset_ns)
            paired_est = dense_at
        if len(ref_m) == 0:
            raise SlamevalError("no pose could be interpolated: none lies where the denser trajectory's poses are "
                                "at most `max_gap` apart (default 3 of its median periods), nor within `max_dt` "
                                "of one; " + _no_match_message(ref_w, est_w, options).split("; ", 1)[1])
        info = SyncInfo("interpolate", options.max_dt, options.offset, len(ref_m), len(ref), len(est),
                        float(dt_ns.mean()) / 1e9, float(dt_ns.max()) / 1e9,
                        **_est_counts(ref_s, est_s, offset_ns, paired_est))
        return ref_m, est_m, info
    dt = np.abs(est_s[ei] + offset_ns - ref_s[ri]) / 1e9
    info = SyncInfo(method, options.max_dt, options.offset, len(ri), len(ref), len(est), float(dt.mean()),
                    float(dt.max()), **_est_counts(ref_s, est_s, offset_ns, ei))
    return ref_w.subset(ri), est_w.subset(ei), info


# with interpolation, a stamp is paired when the two dense poses around it are at most this many
# of the dense trajectory's median periods apart (unless ``max_gap`` is given)
INTERPOLATION_GAP_PERIODS = 3.0


def _interpolation_pairs(dense: np.ndarray, sparse: np.ndarray, nearest: np.ndarray,
                         max_gap: float | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Which ``sparse`` stamps (sorted, ns) are read off the ``dense`` trajectory (sorted, ns) by
    interpolation: those inside its span whose two bracketing dense poses are at most ``max_gap``
    s apart, or an exact or end stamp; without ``max_gap``, at most INTERPOLATION_GAP_PERIODS
    dense median periods apart, and also every stamp of ``nearest`` (the indices that nearest
    matching paired within ``max_dt``, evo's pairs). Returns (sorted indices into ``sparse``,
    the index of the dense pose nearest each, |dt| to it in ns)."""
    nxt = np.clip(np.searchsorted(dense, sparse, side="left"), 1, max(len(dense) - 1, 1))
    prv = nxt - 1
    inside = (sparse >= dense[0]) & (sparse <= dense[-1])
    exact = (dense[prv] == sparse) | (dense[nxt] == sparse)
    limit_ns = INTERPOLATION_GAP_PERIODS * median_period(dense) if max_gap is None else seconds_to_ns(max_gap)
    keep = inside & ((dense[nxt] - dense[prv] <= limit_ns) | exact)
    if max_gap is None:
        keep[nearest] = True
    idx = np.flatnonzero(keep)
    d_prv, d_nxt = np.abs(sparse[idx] - dense[prv[idx]]), np.abs(dense[nxt[idx]] - sparse[idx])
    near = np.where(d_prv <= d_nxt, prv[idx], nxt[idx])
    return idx, near, np.minimum(d_prv, d_nxt)


def _est_counts(ref_s: np.ndarray, est_s: np.ndarray, offset_ns: int, paired: np.ndarray) -> dict[str, int]:
    """``n_est_inside``: the estimate stamps (plus the offset) within the reference's first ..
    last stamp; ``n_est_paired``: how many of those are in ``paired`` (estimate indices, repeats
    allowed); ``n_est_in_ref_gaps``: how many of the others lie in a gap of the reference (its two
    poses around them more than INTERPOLATION_GAP_PERIODS median periods apart), which no
    association pairs."""
    shifted = est_s + offset_ns
    lo = int(np.searchsorted(shifted, ref_s[0], side="left"))
    hi = int(np.searchsorted(shifted, ref_s[-1], side="right"))
    used = np.zeros(len(est_s), dtype=bool)
    used[paired] = True
    unpaired = shifted[lo:hi][~used[lo:hi]]
    nxt = np.clip(np.searchsorted(ref_s, unpaired, side="left"), 1, max(len(ref_s) - 1, 1))
    in_gaps = 0
    if len(ref_s) > 1 and unpaired.size:
        in_gaps = int(np.count_nonzero(ref_s[nxt] - ref_s[nxt - 1] > INTERPOLATION_GAP_PERIODS * median_period(ref_s)))
    return {"n_est_inside": hi - lo, "n_est_paired": int(used[lo:hi].sum()), "n_est_in_ref_gaps": in_gaps}


def _stamps(traj: Trajectory) -> np.ndarray:
    """The stamps of ``traj``, which has them (synchronize has checked; subsets and
    interpolated trajectories keep them)."""
    s = traj.stamps_ns
    assert s is not None, "a trajectory without stamps"
    return s


def _window(ref: Trajectory, est: Trajectory, options: SyncOptions, offset_ns: int) -> tuple[Trajectory, Trajectory]:
    if options.t_start is None and options.t_end is None:
        return ref, est
    lo = -np.iinfo(np.int64).max if options.t_start is None else seconds_to_ns(options.t_start)
    hi = np.iinfo(np.int64).max if options.t_end is None else seconds_to_ns(options.t_end)
    rs, es = _stamps(ref), _stamps(est) + offset_ns
    ref_w = ref.subset((rs >= lo) & (rs <= hi))
    est_w = est.subset((es >= lo) & (es <= hi))
    if len(ref_w) == 0 or len(est_w) == 0:
        raise SlamevalError(
            f"the window `t_start` .. `t_end` leaves no pose of the "
            f"{'reference' if len(ref_w) == 0 else 'estimate'} ({_range(ref if len(ref_w) == 0 else est)})"
        )
    return ref_w, est_w


def _range(t: Trajectory) -> str:
    s = _stamps(t)
    return f"{s[0] / 1e9:.6f} .. {s[-1] / 1e9:.6f} s"


def _no_match_message(ref: Trajectory, est: Trajectory, options: SyncOptions) -> str:
    rs, es = _stamps(ref), _stamps(est)
    r0, r1 = rs[0] / 1e9, rs[-1] / 1e9
    e0, e1 = (es[0] / 1e9 + options.offset), (es[-1] / 1e9 + options.offset)
    msg = (
        f"no pose pairs within `max_dt` {options.max_dt} s: reference {r0:.6f} .. {r1:.6f} s, "
        f"estimate {e0:.6f} .. {e1:.6f} s (offset {options.offset} s)"
    )
    big, small = max(abs(r0), abs(e0)), max(min(abs(r0), abs(e0)), 1e-300)
    if big / small > 1e5:
        return msg + "; one file's stamps look like nanoseconds or frame indices, the other's like seconds"
    if e1 < r0 or e0 > r1:
        return msg + "; the time ranges do not overlap: different clocks? set `offset`"
    return msg + "; the ranges overlap but no stamps are close: try a larger `max_dt`, or set `offset`"
