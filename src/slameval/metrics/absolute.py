"""Absolute pose error (ATE): associate, align, then the error of each matched pose.

With E_i = inv(Q_i) P_i (Q reference, P aligned estimate):
- ``trans``: |t(E_i)| = |p_i - q_i| in metres;
- ``rot``: the rotation angle of E_i in degrees;
- ``full``: ||E_i - I||_F (unitless) = sqrt(||R_E - I||_F^2 + |p_i - q_i|^2), evo's ``full``;
- ``velocity`` (beyond evo): |v_est - v_ref| in m/s (:mod:`slameval.metrics.velocity`).

Beyond evo (each off unless asked, the diagnosis on by default):
- ``estimate_offset``: the estimate's clock offset is estimated first
  (:mod:`slameval.core.time_offset`, fitted with ``align``, se3 when that is none/origin/scale)
  and the evaluation uses it;
- ``project_to_plane``: both trajectories projected onto a plane after the alignment
  (:mod:`slameval.core.projection`, evo's planar ATE);
- ``diagnosis``: drift, jumps and noise of the error (:mod:`slameval.metrics.diagnosis`);
- ``ci``: the RMSE's confidence interval (:mod:`slameval.core.bootstrap`);
- NEES, when the estimate carries covariances (:mod:`slameval.core.nees`, before a projection);
- ``breakdown``: the statistics of the signed error components (:func:`error_breakdown`).

The statistics always cover every matched pose (within the ``t_start`` / ``t_end`` crop), also
when the alignment is fitted to a window of them or with a robust kernel. Each result says how
much of the reference the matched estimate covers (:mod:`slameval.core.coverage`) and carries
the warnings that apply (``alignment_degenerate``: :mod:`slameval.core.alignment`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from slameval.core.alignment import Alignment, AlignOptions, align_with, first_stamp
from slameval.core.associate import SyncArg, SyncInfo, SyncOptions, sync_options, synchronize
from slameval.core.bootstrap import ci_option, rmse_interval, seed_option
from slameval.core.coverage import Coverage, trajectory_coverage
from slameval.core.errors import ResultWarning
from slameval.core.extrinsic_options import check_extrinsic_options, estimate_extrinsic_option, extrinsic_option
from slameval.core.offset_options import OffsetOptions
from slameval.core.options import check_companions, check_options, nested, with_fields
from slameval.core.projection import project_to_plane, project_to_plane_option
from slameval.core.rotations import (
    euler_sxyz,
    quat_conjugate,
    quat_euler_sxyz,
    quat_multiply,
    relative_angle,
    vector_norms,
)
from slameval.core.stats import ErrorStats, error_stats
from slameval.core.trajectory import Trajectory
from slameval.metrics.clock_and_body import prepare
from slameval.metrics.diagnosis_options import diagnosis_option, skipped_warning
from slameval.metrics.motion import UNITS, rotation_error_matrix
from slameval.metrics.velocity import (
    ape_relation_option,
    check_velocity_options,
    velocity_errors,
    velocity_source_option,
)

if TYPE_CHECKING:
    from slameval.core.extrinsic import Extrinsic
    from slameval.core.nees import Nees
    from slameval.core.time_offset import TimeOffset
    from slameval.metrics.diagnosis_results import Diagnosis


@dataclass(frozen=True)
class ApeResult:
    """Errors of matched poses with their statistics, the alignment and the association.

    ``path_length`` (m) is the reference's over the matched poses; ``rmse_pct`` the trans RMSE
    as a percentage of it (None for other relations); ``warnings`` those that apply (empty
    when none do); ``coverage`` how much of the reference the matched poses cover;
    ``time_origin_ns`` the reference's first stamp as read (where the times a person reads count
    from; None without stamps)."""

    relation: str
    unit: str
    alignment: Alignment
    sync: SyncInfo
    stats: ErrorStats
    errors: np.ndarray
    ref: Trajectory
    est_aligned: Trajectory
    path_length: float
    rmse_pct: float | None
    warnings: tuple[ResultWarning, ...] = ()
    coverage: Coverage | None = None
    rmse_ci: tuple[float, float] | None = None
    ci_level: float | None = None
    diagnosis: Diagnosis | None = None
    time_offset: TimeOffset | None = None
    nees: Nees | None = None
    plane: str | None = None
    time_origin_ns: int | None = None
    extrinsic: Extrinsic | None = None

    metric = "ape"

    @property
    def stamps_ns(self) -> np.ndarray | None:
        """The estimate's stamps of the matched poses (None for index-matched KITTI files)."""
        return self.est_aligned.stamps_ns

    def to_dict(self) -> dict[str, Any]:
        """The result as --json prints it: evo's numbers first, then what slameval adds;
        ``stats.rmse_ci`` [lo, hi] (with ``stats.ci_level`` %), ``diagnosis``, ``time_offset``,
        ``nees`` and ``projected_to`` only when they were computed."""
        stats = self.stats.to_dict()
        if self.rmse_ci is not None:
            stats.update(rmse_ci=list(self.rmse_ci), ci_level=self.ci_level)
        out = {
            "metric": self.metric,
            "relation": self.relation,
            "unit": self.unit,
            "alignment": self.alignment.to_dict(),
            "sync": self.sync.to_dict(),
            "stats": stats,
            "path_length": self.path_length,
            "rmse_pct": self.rmse_pct,
            "warnings": [w.to_dict() for w in self.warnings],
            "coverage": None if self.coverage is None else self.coverage.to_dict(),
            "breakdown": {k: error_stats(v).to_dict() for k, v in self.breakdown().items()},
        }
        extra = {"diagnosis": self.diagnosis, "time_offset": self.time_offset, "nees": self.nees,
                 "extrinsic": self.extrinsic}
        out.update({k: v.to_dict() for k, v in extra.items() if v is not None})
        if self.diagnosis is None and any(w.code == "diagnosis_skipped" for w in self.warnings):
            out["diagnosis"] = None  # asked for, and too few pairs: the warning says why
        if self.plane is not None:
            out["projected_to"] = self.plane
        return out

    def breakdown(self) -> dict[str, np.ndarray]:
        """The signed per-pose error components: :func:`error_breakdown` of the matched poses."""
        return error_breakdown(self.ref, self.est_aligned)

    def values(self) -> dict[str, float | int | None]:
        """The flat values that bench tables, gates and the history read (``coverage_pct``:
        100 x the coverage's ref_time_fraction; ``rmse_ci_lo`` / ``_hi``, ``time_offset_s``,
        ``nees_position_mean`` / ``nees_orientation_mean`` / ``nees_planar_mean`` when computed)."""
        out: dict[str, float | int | None] = {
            **self.stats.to_dict(), "rmse_pct": self.rmse_pct, "path_length": self.path_length,
            "n_matched": self.sync.n_matched,
            "coverage_pct": None if self.coverage is None else self.coverage.percent,
            "n_warnings": len(self.warnings)}
        if self.rmse_ci is not None:
            out.update(rmse_ci_lo=self.rmse_ci[0], rmse_ci_hi=self.rmse_ci[1])
        if self.time_offset is not None:
            out["time_offset_s"] = self.time_offset.estimated_s
        if self.extrinsic is not None:
            out.update(self.extrinsic.values())
        if self.nees is not None:
            for part, got in self.nees.parts().items():
                out[f"nees_{part}_mean"] = got.mean
        return out

    def pooled_errors(self) -> np.ndarray:
        """The individual errors pooled over trials (per matched pose)."""
        return self.errors


def pose_errors(ref: Trajectory, est: Trajectory, relation: str) -> np.ndarray:
    """Per-pose error of matched, aligned poses under ``relation`` (one of RELATIONS: trans m,
    rot deg, full)."""
    dp = vector_norms(est.positions - ref.positions)
    if relation == "trans":
        return dp
    why = f"`relation` {relation}"
    if relation == "rot" and ref.rotation_matrices is None and est.rotation_matrices is None:
        # angle(q_ref^-1 q_est): the angle of inv(Q_i) P_i without building (N, 3, 3) matrices
        angle: np.ndarray = np.degrees(relative_angle(ref.require_orientations(why), est.require_orientations(why)))
        return angle
    re = np.swapaxes(ref.rotations(why), 1, 2) @ est.rotations(why)
    return rotation_error_matrix(re, dp, relation)


def error_breakdown(ref: Trajectory, est: Trajectory) -> dict[str, np.ndarray]:
    """Per-pose signed error components of matched ``ref`` / aligned ``est``: ``x``, ``y``,
    ``z`` (m), the position error p_est - p_ref in the reference's world frame; with
    orientations, ``roll``, ``pitch``, ``yaw`` (deg), the static x-y-z Euler angles
    (:func:`~slameval.core.rotations.euler_sxyz`) of the rotation error R_ref^T R_est (in the
    reference's body frame, each in (-180, 180])."""
    d = est.positions - ref.positions
    out = {"x": d[:, 0], "y": d[:, 1], "z": d[:, 2]}
    if ref.orientations_xyzw is not None and est.orientations_xyzw is not None:
        if ref.rotation_matrices is None and est.rotation_matrices is None:
            rpy = quat_euler_sxyz(quat_multiply(quat_conjugate(ref.orientations_xyzw), est.orientations_xyzw))
        else:  # the matrices as stored (KITTI), as the other rotation errors
            rpy = euler_sxyz(np.swapaxes(ref.rotations(), -1, -2) @ est.rotations())
        rpy = np.degrees(rpy)
        out.update(roll=rpy[:, 0], pitch=rpy[:, 1], yaw=rpy[:, 2])
    return out


@dataclass(frozen=True)
class ApeOptions:
    """What ape measures (``relation``), how the estimate is aligned first (``align``), whether
    the clock offset is estimated first (``offset``), the plane of a planar ATE, the diagnosis
    and the RMSE interval."""

    relation: str = ape_relation_option()
    align: AlignOptions = nested(AlignOptions)
    offset: OffsetOptions = nested(OffsetOptions)
    estimate_extrinsic: bool = estimate_extrinsic_option()
    extrinsic: tuple[float, ...] | None = extrinsic_option()
    project_to_plane: str | None = project_to_plane_option()
    diagnosis: bool = diagnosis_option()
    ci: float | None = ci_option()
    seed: int = seed_option()
    velocity_source: str = velocity_source_option()

    def __post_init__(self) -> None:
        check_options(self)
        check_companions(self, COMPANIONS)
        check_velocity_options(self)
        check_extrinsic_options(self)


# options that only act with another one: (field, its companion, what the field is); a field
# set to other than its default while its companion is off is an error, not silently ignored
COMPANIONS = (
    ("seed", "ci", "the random seed of the RMSE interval's bootstrap"),
)


def ape(
    ref: Trajectory,
    est: Trajectory,
    options: ApeOptions = ApeOptions(),
    *,
    sync: SyncArg = SyncOptions(),
    **changes: Any,
) -> ApeResult:
    """Absolute pose error of ``est`` against ``ref``.

    Poses are paired by ``sync`` (a :class:`SyncOptions` or a mapping of its fields), the
    estimate is aligned by ``options.align`` (fitted to the pairs of the alignment window, the
    first ``align.first`` of them, with the ``align.robust`` kernel: see
    :func:`slameval.core.alignment.align`), then each pair's error is measured, over all
    matched pairs. Options may also be given by name, a nested one as a mapping of its fields
    or its method alone: ``ape(ref, est, relation="rot", align={"method": "se3", "robust":
    "huber"}, sync={"max_dt": 0.02})``, ``ape(ref, est, align="se3")``.
    """
    o = with_fields(options, changes, "ape", {"sync": SyncOptions})
    sync = sync_options(sync)
    if o.relation not in ("trans", "velocity"):
        ref.require_orientations(f"`relation` {o.relation}")
        est.require_orientations(f"`relation` {o.relation}")
    prepared = prepare(ref, est, sync, o.offset, o.align.method, o.estimate_extrinsic, o.extrinsic)
    est, sync, offset, extrinsic = prepared.est, prepared.sync, prepared.time_offset, prepared.extrinsic
    ref_m, est_m, info = synchronize(ref, est, sync)
    alignment = align_with(o.align, ref_m, est_m, time_origin_ns=first_stamp(ref))
    est_a = alignment.apply(est_m)
    nees_found = None
    if est_a.has_covariances:
        from slameval.core.nees import nees  # only for an estimate with covariances

        nees_found = nees(ref_m, est_a, alignment.rotation, alignment.scale)
    coverage = trajectory_coverage(ref, est, info, sync)
    if o.project_to_plane is not None:
        ref_m, est_a = project_to_plane(ref_m, o.project_to_plane), project_to_plane(est_a, o.project_to_plane)
    if o.relation == "velocity":
        errors = velocity_errors(ref_m, est_a, alignment, o.velocity_source)
    else:
        errors = pose_errors(ref_m, est_a, o.relation)
    stats = error_stats(errors)
    length = ref_m.path_length()
    pct = 100.0 * stats.rmse / length if o.relation == "trans" and length > 0 else None
    ci = None if o.ci is None else rmse_interval(errors, o.ci, o.seed)
    found, skipped = None, skipped_warning(len(errors)) if o.diagnosis else None
    if o.diagnosis and skipped is None:
        from slameval.metrics.diagnosis import diagnose  # not for a run without the diagnosis

        found = diagnose(ref_m, est_a, errors, align=o.align.method, relation=o.relation,
                         time_origin_ns=first_stamp(ref),
                         tracking_gaps_s=coverage.gaps if coverage.basis == "time" else ())
    warnings = (alignment.warnings + coverage.warnings(info) + (() if skipped is None else (skipped,))
                + prepared.warnings + (() if nees_found is None else tuple(nees_found.warnings)))
    return ApeResult(o.relation, UNITS[o.relation], alignment, info, stats, errors, ref_m, est_a, length, pct,
                     warnings, coverage, ci, o.ci, found, offset, nees_found, o.project_to_plane, first_stamp(ref),
                     extrinsic)
