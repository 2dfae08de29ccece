"""The KITTI odometry benchmark's segment errors, computed as the official devkit
(evaluate_odometry.cpp) computes them, float32 effects included.

Segments start every ``step`` frames (10) and have lengths 100, 200, ..., 800 m of
ground-truth path; the last frame is the first whose travelled distance exceeds start + length.
With G the ground truth and P the estimate, E = inv(inv(P_f) P_l) inv(G_f) G_l;
t_err = |t(E)| / length and r_err = angle(E) / length. The overall figures are the plain mean
over all segments of all lengths (and of all sequences, pooled); per length and per speed the
mean over segments within 1 m of the length / 2 m/s of the speed, given from 3 segments on.
Units: t_err in % (100 m/m), r_err in deg/100 m (and deg/m). No alignment is applied.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from slameval.core.associate import SyncArg, SyncInfo, SyncOptions, sync_options, synchronize
from slameval.core.errors import ResultWarning, SlamevalError
from slameval.core.options import MAX_LENGTH_M, check_options, option, with_fields
from slameval.core.trajectory import Trajectory
from slameval.metrics.motion import KITTI_LENGTHS as KITTI_LENGTHS

KITTI_STEP = 10
KITTI_SPEEDS = tuple(float(s) for s in range(2, 25, 2))
_F = np.float32
_RAD_TO_DEG_100M = 180.0 / np.pi * 100.0


@dataclass(frozen=True)
class Segments:
    """One entry per segment: first frame, length (m), t_err (m/m), r_err (rad/m), speed (m/s)."""

    first_frame: np.ndarray
    length: np.ndarray
    t_err: np.ndarray
    r_err: np.ndarray
    speed: np.ndarray
    sequence: np.ndarray

    @staticmethod
    def concatenate(parts: list[Segments]) -> Segments:
        return Segments(*(np.concatenate([getattr(p, f) for p in parts]) for f in Segments.__dataclass_fields__))


@dataclass(frozen=True)
class GroupError:
    """Mean errors of the segments of one length (or speed); None below 3 segments."""

    key: float
    t_err_pct: float | None
    r_err_deg_per_100m: float | None
    n: int


@dataclass(frozen=True)
class KittiResult:
    """The devkit's figures; ``warnings`` those that apply (none so far: no alignment is
    fitted and index association pairs every frame)."""

    t_err_pct: float
    r_err_deg_per_100m: float
    n_segments: int
    lengths: list[GroupError]
    speeds: list[GroupError]
    segments: Segments
    segment_lengths: tuple[float, ...]
    step: int
    syncs: list[SyncInfo] = field(default_factory=list)
    refs: list[Trajectory] = field(default_factory=list)
    ests: list[Trajectory] = field(default_factory=list)
    warnings: tuple[ResultWarning, ...] = ()

    metric = "kitti"

    @property
    def is_kitti_protocol(self) -> bool:
        return tuple(self.segment_lengths) == KITTI_LENGTHS and self.step == KITTI_STEP

    @property
    def ref(self) -> Trajectory:
        return self.refs[0]

    @property
    def est(self) -> Trajectory:
        return self.ests[0]

    def to_dict(self) -> dict[str, Any]:
        return {
            "metric": self.metric,
            "protocol": "kitti" if self.is_kitti_protocol else "custom (not the KITTI benchmark's)",
            "segment_lengths": list(self.segment_lengths),
            "step": self.step,
            "t_err_pct": self.t_err_pct,
            "r_err_deg_per_100m": self.r_err_deg_per_100m,
            "r_err_deg_per_m": self.r_err_deg_per_100m / 100.0,
            "n_segments": self.n_segments,
            "n_sequences": len(self.refs),
            "lengths": [
                {"length": g.key, "t_err_pct": g.t_err_pct, "r_err_deg_per_100m": g.r_err_deg_per_100m, "n": g.n}
                for g in self.lengths
            ],
            "speeds": [
                {"speed": g.key, "t_err_pct": g.t_err_pct, "r_err_deg_per_100m": g.r_err_deg_per_100m, "n": g.n}
                for g in self.speeds
            ],
            "sync": [s.to_dict() for s in self.syncs],
            "warnings": [w.to_dict() for w in self.warnings],
        }

    def values(self) -> dict[str, float | int | None]:
        """The flat values that bench tables, gates and the history read: the overall errors
        and, per segment length with enough segments, ``<L>m.t_err_pct`` and
        ``<L>m.r_err_deg_per_100m``."""
        values: dict[str, float | int | None] = {
            "t_err_pct": self.t_err_pct, "r_err_deg_per_100m": self.r_err_deg_per_100m, "n_segments": self.n_segments}
        for g in self.lengths:
            if g.t_err_pct is not None:
                values[f"{g.key:g}m.t_err_pct"] = g.t_err_pct
                values[f"{g.key:g}m.r_err_deg_per_100m"] = g.r_err_deg_per_100m
        return values

    def pooled_errors(self) -> np.ndarray:
        """The individual errors pooled over trials: each segment's t_err in %."""
        return 100.0 * np.asarray(self.segments.t_err, dtype=np.float64)


def trajectory_distances_f32(positions: np.ndarray) -> np.ndarray:
    """The devkit's float32 travelled distance: d_i = d_{i-1} + sqrtf(dx*dx + dy*dy + dz*dz)
    with float32 dx, dy, dz, summed in order."""
    d = (positions[:-1] - positions[1:]).astype(_F)
    step = np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2])
    return np.concatenate([np.zeros(1, _F), np.cumsum(step, dtype=_F)])


def _poses44(traj: Trajectory) -> np.ndarray:
    m = np.zeros((len(traj), 4, 4))
    m[:, :3, :3] = traj.rotations("the KITTI metric")
    m[:, :3, 3] = traj.positions
    m[:, 3, 3] = 1.0
    return m


def sequence_segments(
    ref: Trajectory, est: Trajectory, lengths: Sequence[float] = KITTI_LENGTHS, step: int = KITTI_STEP,
    sequence: int = 0,
) -> Segments:
    """The segment errors of one index-matched sequence, in the devkit's order."""
    if len(ref) != len(est):
        raise SlamevalError(f"the KITTI metric needs as many estimate poses as ground-truth poses: "
                            f"{len(est)} vs {len(ref)}")
    dist = trajectory_distances_f32(ref.positions)
    first = np.arange(0, len(ref), step)
    lens = np.asarray(lengths, dtype=_F)
    f = np.repeat(first, len(lens))
    L = np.tile(lens, len(first))
    target = dist[f] + L  # float32 + float32
    last = np.searchsorted(dist, target, side="right")
    ok = last < len(dist)
    f, L, last = f[ok], L[ok], last[ok]
    g, p = _poses44(ref), _poses44(est)
    g_inv, p_inv = np.linalg.inv(g), np.linalg.inv(p)
    delta_g = g_inv[f] @ g[last]
    delta_p = p_inv[f] @ p[last]
    e = np.linalg.inv(delta_p) @ delta_g
    a, b, c = (e[:, k, k].astype(_F) for k in range(3))
    d = (0.5 * ((a + b + c).astype(np.float64) - 1.0)).astype(_F)
    r_err = np.arccos(np.clip(d, _F(-1.0), _F(1.0)))
    t = e[:, :3, 3].astype(_F)
    t_err = np.sqrt(t[:, 0] * t[:, 0] + t[:, 1] * t[:, 1] + t[:, 2] * t[:, 2])
    num_frames = (last - f + 1).astype(_F)
    speed = (L.astype(np.float64) / (0.1 * num_frames.astype(np.float64))).astype(_F)
    return Segments(f.astype(np.int64), L, (t_err / L).astype(_F), (r_err / L).astype(_F), speed,
                    np.full(len(f), sequence, dtype=np.int64))


def _mean_f32(x: np.ndarray) -> float:
    """Sum in order in float32, divided by the float32 count, as the devkit."""
    return float(np.cumsum(x, dtype=_F)[-1] / _F(len(x)))


def _group(seg: Segments, values: np.ndarray, keys: Iterable[float], tol: float) -> list[GroupError]:
    out = []
    for k in keys:
        sel = np.abs(values - _F(k)) < tol
        n = int(sel.sum())
        if n > 2.5:
            out.append(GroupError(float(k), 100.0 * _mean_f32(seg.t_err[sel]),
                                  _mean_f32(seg.r_err[sel]) * _RAD_TO_DEG_100M, n))
        else:
            out.append(GroupError(float(k), None, None, n))
    return out


@dataclass(frozen=True)
class KittiOptions:
    """The KITTI protocol: segment ``lengths`` (m) starting every ``step`` frames."""

    # at least 1 mm: the devkit divides by the float32 length, which a smaller one underflows
    lengths: tuple[float, ...] = option(KITTI_LENGTHS, "segment lengths in m", minimum=0.001, maximum=MAX_LENGTH_M,
                                        unit="m", metavar="M")
    step: int = option(KITTI_STEP, "frames between segment starts", minimum=1, maximum=2**62, metavar="N")

    def __post_init__(self) -> None:
        check_options(self)


def kitti_odometry_pooled(
    pairs: list[tuple[Trajectory, Trajectory]],
    options: KittiOptions = KittiOptions(),
    *,
    sync: SyncArg = SyncOptions(),
    **changes: Any,
) -> KittiResult:
    """KITTI segment errors of several (ground truth, estimate) sequences pooled as the
    devkit pools them (segments concatenated in sequence order). Timestamped inputs are
    associated first as in :func:`slameval.ape`."""
    o = with_fields(options, changes, "kitti_odometry", {"sync": SyncOptions})
    sync = sync_options(sync)
    lengths, step = o.lengths, o.step
    parts, syncs, refs, ests = [], [], [], []
    for k, (ref, est) in enumerate(pairs):
        ref_m, est_m, info = synchronize(ref, est, sync)
        parts.append(sequence_segments(ref_m, est_m, lengths, step, k))
        syncs.append(info)
        refs.append(ref_m)
        ests.append(est_m)
    seg = Segments.concatenate(parts)
    if len(seg.t_err) == 0:
        longest = max(trajectory_distances_f32(r.positions)[-1] for r in refs)
        raise SlamevalError(
            f"no KITTI segment: the ground truth's path is {longest:.6g} m, shorter than the "
            f"shortest segment length {min(lengths):g} m; use shorter `lengths`"
        )
    return KittiResult(
        t_err_pct=100.0 * _mean_f32(seg.t_err),
        r_err_deg_per_100m=_mean_f32(seg.r_err) * _RAD_TO_DEG_100M,
        n_segments=len(seg.t_err),
        lengths=_group(seg, seg.length, lengths, 1.0),
        speeds=_group(seg, seg.speed, KITTI_SPEEDS, 2.0),
        segments=seg,
        segment_lengths=lengths,
        step=step,
        syncs=syncs,
        refs=refs,
        ests=ests,
    )


def kitti_odometry(
    ref: Trajectory,
    est: Trajectory,
    options: KittiOptions = KittiOptions(),
    *,
    sync: SyncArg = SyncOptions(),
    **changes: Any,
) -> KittiResult:
    """KITTI odometry segment errors of one sequence (see :func:`kitti_odometry_pooled`)."""
    return kitti_odometry_pooled([(ref, est)], options, sync=sync, **changes)
