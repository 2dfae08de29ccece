"""Absolute pose error (ATE): associate, align, then the error of each matched pose.

With E_i = inv(Q_i) P_i (Q reference, P aligned estimate):
- ``trans``: |t(E_i)| = |p_i - q_i| in metres;
- ``rot``: the rotation angle of E_i in degrees;
- ``full``: ||E_i - I||_F (unitless) = sqrt(||R_E - I||_F^2 + |p_i - q_i|^2), evo's ``full``.

The statistics always cover every matched pose (within the ``t_start`` / ``t_end`` crop), also
when the alignment is fitted to a window of them or with a robust kernel. Each result says how
much of the reference the matched estimate covers (:mod:`slameval.core.coverage`) and carries
the warnings that apply (``alignment_degenerate``: :mod:`slameval.core.alignment`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from slameval.core.alignment import (
    Alignment,
    align_first_option,
    align_option,
    align_skip_option,
    align_t_end_option,
    align_t_start_option,
    align_with,
    check_align_options,
    robust_option,
    robust_scale_option,
)
from slameval.core.associate import SyncInfo, SyncOptions, synchronize
from slameval.core.coverage import Coverage, trajectory_coverage
from slameval.core.errors import ResultWarning
from slameval.core.options import check_options, with_fields
from slameval.core.rotations import relative_angle
from slameval.core.stats import ErrorStats, error_stats
from slameval.core.trajectory import Trajectory
from slameval.metrics.motion import UNITS, relation_option, rotation_error_matrix


@dataclass(frozen=True)
class ApeResult:
    """Errors of matched poses with their statistics, the alignment and the association.

    ``path_length`` (m) is the reference's over the matched poses; ``rmse_pct`` the trans RMSE
    as a percentage of it (None for other relations); ``warnings`` those that apply (empty
    when none do); ``coverage`` how much of the reference the matched poses cover."""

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

    metric = "ape"

    @property
    def stamps_ns(self) -> np.ndarray | None:
        """The estimate's stamps of the matched poses (None for index-matched KITTI files)."""
        return self.est_aligned.stamps_ns

    def to_dict(self) -> dict[str, Any]:
        return {
            "metric": self.metric,
            "relation": self.relation,
            "unit": self.unit,
            "alignment": self.alignment.to_dict(),
            "sync": self.sync.to_dict(),
            "stats": self.stats.to_dict(),
            "path_length": self.path_length,
            "rmse_pct": self.rmse_pct,
            "warnings": [w.to_dict() for w in self.warnings],
            "coverage": None if self.coverage is None else self.coverage.to_dict(),
        }

    def values(self) -> dict[str, float | int | None]:
        """The flat values that bench tables, gates and the history read (``coverage_pct``:
        100 x the coverage's ref_time_fraction)."""
        return {**self.stats.to_dict(), "rmse_pct": self.rmse_pct, "path_length": self.path_length,
                "n_matched": self.sync.n_matched,
                "coverage_pct": None if self.coverage is None else self.coverage.percent,
                "n_warnings": len(self.warnings)}

    def pooled_errors(self) -> np.ndarray:
        """The individual errors pooled over trials (per matched pose)."""
        return self.errors


def pose_errors(ref: Trajectory, est: Trajectory, relation: str) -> np.ndarray:
    """Per-pose error of matched, aligned poses under ``relation`` (one of RELATIONS: trans m,
    rot deg, full)."""
    dp: np.ndarray = np.linalg.norm(est.positions - ref.positions, axis=1)
    if relation == "trans":
        return dp
    why = f"`relation` {relation}"
    if relation == "rot" and ref.rotation_matrices is None and est.rotation_matrices is None:
        # angle(q_ref^-1 q_est): the angle of inv(Q_i) P_i without building (N, 3, 3) matrices
        angle: np.ndarray = np.degrees(relative_angle(ref.require_orientations(why), est.require_orientations(why)))
        return angle
    re = np.swapaxes(ref.rotations(why), 1, 2) @ est.rotations(why)
    return rotation_error_matrix(re, dp, relation)


@dataclass(frozen=True)
class ApeOptions:
    """What ape measures (``relation``) and how the estimate is aligned first (the fields of
    :class:`slameval.core.alignment.AlignOptions`)."""

    relation: str = relation_option()
    align: str = align_option()
    align_first: int | None = align_first_option()
    robust: str = robust_option()
    robust_scale: float | None = robust_scale_option()
    align_t_start: float | None = align_t_start_option()
    align_t_end: float | None = align_t_end_option()
    align_skip: float | None = align_skip_option()

    def __post_init__(self) -> None:
        check_options(self)
        check_align_options(self)


def ape(
    ref: Trajectory,
    est: Trajectory,
    options: ApeOptions = ApeOptions(),
    *,
    sync: SyncOptions = SyncOptions(),
    **changes: Any,
) -> ApeResult:
    """Absolute pose error of ``est`` against ``ref``.

    Poses are paired by ``sync``, the estimate is aligned by ``options.align`` (fitted to the
    pairs of the alignment window, the first ``align_first`` of them, with the ``robust``
    kernel: see :func:`slameval.core.alignment.align`), then each pair's error is measured, over
    all matched pairs. Options may also be given by name: ``ape(ref, est, relation="rot",
    align="se3", robust="huber")``.
    """
    o = with_fields(options, changes, "ape")
    if o.relation != "trans":
        ref.require_orientations(f"`relation` {o.relation}")
        est.require_orientations(f"`relation` {o.relation}")
    ref_m, est_m, info = synchronize(ref, est, sync)
    alignment = align_with(o, ref_m, est_m, time_origin_ns=first_stamp(ref))
    est_a = alignment.apply(est_m)
    errors = pose_errors(ref_m, est_a, o.relation)
    stats = error_stats(errors)
    length = ref_m.path_length()
    pct = 100.0 * stats.rmse / length if o.relation == "trans" and length > 0 else None
    return ApeResult(o.relation, UNITS[o.relation], alignment, info, stats, errors, ref_m, est_a, length, pct,
                     alignment.warnings, trajectory_coverage(ref, est, ref_m, sync))


def first_stamp(traj: Trajectory) -> int | None:
    """The first stamp of ``traj`` (ns; None without stamps): the origin of the alignment
    window's seconds."""
    return None if traj.stamps_ns is None or len(traj) == 0 else int(traj.stamps_ns[0])
