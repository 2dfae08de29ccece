"""Absolute pose error (ATE): associate, align, then the error of each matched pose.

With E_i = inv(Q_i) P_i (Q reference, P aligned estimate):
- ``trans``: |t(E_i)| = |p_i - q_i| in metres;
- ``rot``: the rotation angle of E_i in degrees;
- ``full``: ||E_i - I||_F (unitless) = sqrt(||R_E - I||_F^2 + |p_i - q_i|^2), evo's ``full``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from slameval.core.alignment import Alignment, align, align_first_option, align_option
from slameval.core.associate import SyncInfo, SyncOptions, synchronize
from slameval.core.options import check_options, with_fields
from slameval.core.rotations import relative_angle
from slameval.core.stats import ErrorStats, error_stats
from slameval.core.trajectory import Trajectory
from slameval.metrics.motion import UNITS, relation_option, rotation_error_matrix


@dataclass(frozen=True)
class ApeResult:
    """Errors of matched poses with their statistics, the alignment and the association.

    ``path_length`` (m) is the reference's over the matched poses; ``rmse_pct`` the trans RMSE
    as a percentage of it (None for other relations)."""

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
        }

    def values(self) -> dict[str, float | int | None]:
        """The flat values that bench tables, gates and the history read."""
        return {**self.stats.to_dict(), "rmse_pct": self.rmse_pct, "path_length": self.path_length,
                "n_matched": self.sync.n_matched}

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
    """What ape measures (``relation``) and how the estimate is aligned first."""

    relation: str = relation_option()
    align: str = align_option()
    align_first: int | None = align_first_option()

    def __post_init__(self) -> None:
        check_options(self)


def ape(
    ref: Trajectory,
    est: Trajectory,
    options: ApeOptions = ApeOptions(),
    *,
    sync: SyncOptions = SyncOptions(),
    **changes: Any,
) -> ApeResult:
    """Absolute pose error of ``est`` against ``ref``.

    Poses are paired by ``sync``, the estimate is aligned by ``options.align`` (estimated from
    the first ``align_first`` pairs, all when None), then each pair's error is measured.
    Options may also be given by name: ``ape(ref, est, relation="rot", align="se3")``.
    """
    o = with_fields(options, changes, "ape")
    if o.relation != "trans":
        ref.require_orientations(f"`relation` {o.relation}")
        est.require_orientations(f"`relation` {o.relation}")
    ref_m, est_m, info = synchronize(ref, est, sync)
    alignment = align(o.align, ref_m, est_m, o.align_first)
    est_a = alignment.apply(est_m)
    errors = pose_errors(ref_m, est_a, o.relation)
    stats = error_stats(errors)
    length = ref_m.path_length()
    pct = 100.0 * stats.rmse / length if o.relation == "trans" and length > 0 else None
    return ApeResult(o.relation, UNITS[o.relation], alignment, info, stats, errors, ref_m, est_a, length, pct)
