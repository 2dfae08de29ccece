"""Relative pose error (RPE) over pose pairs a fixed delta apart.

For a pair (i, j) of matched poses, with reference Q and (aligned) estimate P:
E = inv(inv(Q_i) Q_j) inv(P_i) P_j (evo's convention); ``trans`` |t(E)| (m), ``rot`` the
angle of E (deg), ``full`` ||E - I||_F. Pairs come from the estimate (or the reference with
``pairs_from_ref``), see :mod:`slameval.pairs`.

A rigid alignment leaves these errors unchanged (only a sim3 scale enters them), so of the
alignment's warnings a result keeps those about an undetermined scale. Each result says how
much of the reference the matched estimate covers (:mod:`slameval.core.coverage`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from slameval.core.alignment import Alignment, AlignOptions, align_with, first_stamp
from slameval.core.associate import SyncArg, SyncInfo, SyncOptions, sync_options, synchronize
from slameval.core.coverage import Coverage, trajectory_coverage
from slameval.core.errors import ResultWarning, SlamevalError
from slameval.core.extrinsic_options import check_extrinsic_options, estimate_extrinsic_option, extrinsic_option
from slameval.core.offset_options import OffsetOptions
from slameval.core.options import check_options, nested, option, with_fields
from slameval.core.pairs import DELTA_UNITS, accumulated, pairs_by_delta
from slameval.core.rotations import quat_conjugate, quat_multiply, quat_rotate, relative_angle
from slameval.core.stats import ErrorStats, error_stats
from slameval.core.trajectory import Trajectory
from slameval.metrics.clock_and_body import prepare
from slameval.metrics.motion import UNITS, relation_option, relative_motion_matrix, rotation_error_matrix

if TYPE_CHECKING:
    from slameval.core.extrinsic import Extrinsic
    from slameval.core.time_offset import TimeOffset


@dataclass(frozen=True)
class RpeResult:
    """Errors of the pose pairs (``first``, ``second``: indices into the matched ``ref`` /
    ``est_aligned``), their statistics, and what was done to get them; ``warnings`` those that
    apply (empty when none do), ``coverage`` how much of the reference the matched poses cover,
    ``time_origin_ns`` the reference's first stamp as read (None without stamps)."""

    relation: str
    unit: str
    delta: float
    delta_unit: str
    all_pairs: bool
    alignment: Alignment
    sync: SyncInfo
    stats: ErrorStats
    errors: np.ndarray
    first: np.ndarray
    second: np.ndarray
    ref: Trajectory
    est_aligned: Trajectory
    warnings: tuple[ResultWarning, ...] = ()
    coverage: Coverage | None = None
    time_origin_ns: int | None = None
    extrinsic: Extrinsic | None = None
    time_offset: TimeOffset | None = None

    metric = "rpe"

    def to_dict(self) -> dict[str, Any]:
        out = {
            "metric": self.metric,
            "relation": self.relation,
            "unit": self.unit,
            "delta": self.delta,
            "delta_unit": self.delta_unit,
            "all_pairs": self.all_pairs,
            "n_pairs": int(len(self.errors)),
            "alignment": self.alignment.to_dict(),
            "sync": self.sync.to_dict(),
            "stats": self.stats.to_dict(),
            "warnings": [w.to_dict() for w in self.warnings],
            "coverage": None if self.coverage is None else self.coverage.to_dict(),
        }
        if self.extrinsic is not None:
            out["extrinsic"] = self.extrinsic.to_dict()
        if self.time_offset is not None:
            out["time_offset"] = self.time_offset.to_dict()
        return out

    def values(self) -> dict[str, float | int | None]:
        """The flat values that bench tables, gates and the history read (``coverage_pct``:
        100 x the coverage's ref_time_fraction)."""
        return {**self.stats.to_dict(), "n_matched": self.sync.n_matched,
                "coverage_pct": None if self.coverage is None else self.coverage.percent,
                "n_warnings": len(self.warnings), **({} if self.extrinsic is None else self.extrinsic.values()),
                **({} if self.time_offset is None else {"time_offset_s": self.time_offset.estimated_s})}

    def pooled_errors(self) -> np.ndarray:
        """The individual errors pooled over trials (per pose pair)."""
        return self.errors


def pair_errors(ref: Trajectory, est: Trajectory, i: np.ndarray, j: np.ndarray, relation: str) -> np.ndarray:
    """E = inv(dQ) dP for each pair; its translation norm, angle (deg) or ||E - I||_F.

    On unit quaternions when neither trajectory keeps stored matrices: |t(E)| = |dt_P - dt_Q|
    (inv(dQ) is a rotation, which keeps lengths) and angle(E) = angle(dq_Q^-1 dq_P), without
    (N, 3, 3) matrices. Stored (KITTI) matrices are not quite rotations: E is composed as is."""
    if relation != "full" and ref.rotation_matrices is None and est.rotation_matrices is None:
        qr, qe = ref.require_orientations("relative errors"), est.require_orientations("relative errors")
        qr_i, qe_i = quat_conjugate(qr[i]), quat_conjugate(qe[i])
        if relation == "trans":
            rt = quat_rotate(qr_i, ref.positions[j] - ref.positions[i])
            et = quat_rotate(qe_i, est.positions[j] - est.positions[i])
            t_err: np.ndarray = np.linalg.norm(et - rt, axis=1)
            return t_err
        dq_ref, dq_est = quat_multiply(qr_i, qr[j]), quat_multiply(qe_i, qe[j])
        angle: np.ndarray = np.degrees(relative_angle(dq_ref, dq_est))
        return angle
    rr, rt = relative_motion_matrix(ref, i, j)
    er, et = relative_motion_matrix(est, i, j)
    rr_t = np.swapaxes(rr, 1, 2)
    t = np.linalg.norm(np.einsum("nij,nj->ni", rr_t, et - rt), axis=1)
    return t if relation == "trans" else rotation_error_matrix(rr_t @ er, t, relation)


@dataclass(frozen=True)
class RpeOptions:
    """Which pose pairs rpe measures, under which relation, after which alignment."""

    delta: float = option(1.0, "pair distance, in delta_unit", positive=True, metavar="D")
    delta_unit: str = option("frames", "frames, m of travelled path, s, deg or rad of accumulated rotation",
                             choices=DELTA_UNITS)
    relation: str = relation_option()
    all_pairs: bool = option(False, "every start pose, not a chain of consecutive pairs")
    delta_tol: float = option(0.1, "with all_pairs: relative tolerance on the delta", minimum=0.0, metavar="TOL")
    pairs_from_ref: bool = option(False, "choose pairs along the reference instead of the estimate")
    align: AlignOptions = nested(AlignOptions)
    offset: OffsetOptions = nested(OffsetOptions)
    estimate_extrinsic: bool = estimate_extrinsic_option()
    extrinsic: tuple[float, ...] | None = extrinsic_option()

    def __post_init__(self) -> None:
        check_options(self)
        check_extrinsic_options(self)


def rpe(
    ref: Trajectory,
    est: Trajectory,
    options: RpeOptions = RpeOptions(),
    *,
    sync: SyncArg = SyncOptions(),
    **changes: Any,
) -> RpeResult:
    """Relative pose error of ``est`` against ``ref`` over pairs ``delta`` ``delta_unit``
    apart (frames, m, s, deg, rad); the estimate is first associated and aligned as in
    :func:`slameval.ape`. Options may also be given by name: ``rpe(ref, est, delta=1,
    delta_unit="m")``."""
    o = with_fields(options, changes, "rpe", {"sync": SyncOptions})
    sync = sync_options(sync)
    ref.require_orientations("rpe")
    est.require_orientations("rpe")
    prepared = prepare(ref, est, sync, o.offset, o.align.method, o.estimate_extrinsic, o.extrinsic)
    est, sync = prepared.est, prepared.sync
    ref_m, est_m, info = synchronize(ref, est, sync)
    alignment = align_with(o.align, ref_m, est_m, time_origin_ns=first_stamp(ref))
    est_a = alignment.apply(est_m)
    basis = ref_m if o.pairs_from_ref else est_a
    i, j = pairs_by_delta(basis, o.delta, o.delta_unit, o.all_pairs, o.delta_tol)
    if len(i) == 0:
        raise SlamevalError(
            f"no pose pair is {o.delta} {o.delta_unit} apart: the {'reference' if o.pairs_from_ref else 'estimate'} "
            f"spans {_extent(basis, o.delta_unit)} over {len(basis)} matched poses; use a smaller `delta`"
        )
    errors = pair_errors(ref_m, est_a, i, j, o.relation)
    coverage = trajectory_coverage(ref, est, info, sync)
    warnings = alignment.scale_warnings + coverage.warnings(info) + prepared.warnings
    return RpeResult(o.relation, UNITS[o.relation], o.delta, o.delta_unit, o.all_pairs, alignment, info,
                     error_stats(errors), errors, i, j, ref_m, est_a, warnings, coverage, first_stamp(ref),
                     prepared.extrinsic, prepared.time_offset)


def _extent(traj: Trajectory, unit: str) -> str:
    if unit == "frames":
        return f"{len(traj)} frames"
    return f"{accumulated(traj, unit)[-1]:.6g} {unit}"
