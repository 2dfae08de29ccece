"""Relative errors over sub-trajectories, as rpg_trajectory_evaluation (Zhang & Scaramuzza,
IROS 2018) defines them.

Sub-trajectory lengths default to 10, 20, 30, 40 and 50 % of the reference's whole path
length (the full input, before association), truncated to 2 decimals. Along the matched
reference poses, every start pose i takes the end pose j >= i whose travelled distance is
nearest to d_i + L, if it is off by less than 20 % of L. With G the reference and P the
estimate (its translation deltas times the alignment's scale; only sim3 has one):
E = inv(inv(G_i) G_j) inv(P_i) P_j, expressed in the world frame of P_j's orientation.
Errors: trans |t(E)| (m), trans_pct 100 |t(E)| / L, rot angle(E) (deg), rot_per_m (deg/m),
yaw |yaw(E)| and gravity sqrt(pitch^2 + roll^2) (deg) of E's z-y-x Euler angles.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from slameval.core.alignment import Alignment, AlignOptions, align_with, first_stamp
from slameval.core.associate import SyncArg, SyncInfo, SyncOptions, sync_options, synchronize
from slameval.core.errors import ResultWarning, SlamevalError
from slameval.core.options import MAX_LENGTH_M, check_options, nested, option, with_fields
from slameval.core.pairs import nearest_pairs
from slameval.core.stats import ErrorStats, error_stats
from slameval.core.trajectory import Trajectory
from slameval.metrics.motion import PATH_FRACTIONS, relative_motion_matrix

DEFAULT_FRACTIONS = PATH_FRACTIONS
MAX_LENGTH_DEVIATION = 0.2
ERROR_KINDS = ("trans", "trans_pct", "rot", "rot_per_m", "yaw", "gravity")
ERROR_UNITS = {"trans": "m", "trans_pct": "%", "rot": "deg", "rot_per_m": "deg/m", "yaw": "deg", "gravity": "deg"}


@dataclass(frozen=True)
class RelLength:
    """The errors of the sub-trajectories of one length (m): ``errors[kind]`` per start pose."""

    length: float
    n: int
    first: np.ndarray
    second: np.ndarray
    errors: dict[str, np.ndarray]
    stats: dict[str, ErrorStats]

    def to_dict(self) -> dict[str, Any]:
        return {"length": self.length, "n": self.n, **{k: self.stats[k].to_dict() for k in ERROR_KINDS}}


@dataclass(frozen=True)
class RelResult:
    """The errors per sub-trajectory length; ``warnings`` those that apply (of the alignment's,
    those about an undetermined scale: only the scale enters these errors)."""

    lengths: list[RelLength]
    alignment: Alignment
    sync: SyncInfo
    ref: Trajectory
    est_aligned: Trajectory
    ref_path_length: float
    warnings: tuple[ResultWarning, ...] = ()

    metric = "rel"

    def to_dict(self) -> dict[str, Any]:
        return {
            "metric": self.metric,
            "lengths": [x.to_dict() for x in self.lengths],
            "alignment": self.alignment.to_dict(),
            "sync": self.sync.to_dict(),
            "ref_path_length": self.ref_path_length,
            "units": ERROR_UNITS,
            "warnings": [w.to_dict() for w in self.warnings],
        }

    def values(self) -> dict[str, float | int | None]:
        """The flat values that bench tables, gates and the history read: ``<kind>.<stat>``
        pooled over all lengths, ``<L>m.<kind>.<stat>`` per length, ``n_lengths``."""
        values: dict[str, float | int | None] = {"n_lengths": len(self.lengths)}
        for k in ERROR_KINDS:
            pooled = error_stats(np.concatenate([x.errors[k] for x in self.lengths]))
            values.update({f"{k}.{st}": v for st, v in pooled.to_dict().items()})
        for x in self.lengths:
            for k in ERROR_KINDS:
                values.update({f"{x.length:g}m.{k}.{st}": v for st, v in x.stats[k].to_dict().items()})
        return values

    def pooled_errors(self) -> np.ndarray:
        """The individual errors pooled over trials: each sub-trajectory's trans_pct."""
        return np.concatenate([x.errors["trans_pct"] for x in self.lengths])


def default_lengths(path_length: float, fractions: Iterable[float] = DEFAULT_FRACTIONS) -> list[float]:
    """rpg's lengths: fraction * path length, truncated (not rounded) to 2 decimals."""
    return [float(np.floor(f * path_length * 100.0) / 100.0) for f in fractions]


def subtrajectory_errors(
    ref: Trajectory, est: Trajectory, i: np.ndarray, j: np.ndarray, length: float, scale: float
) -> dict[str, np.ndarray]:
    """rpg's relative errors of the pairs (i, j) of matched ``ref`` / unaligned ``est``."""
    dg_r, dg_t = relative_motion_matrix(ref, i, j)
    dp_r, dp_t = relative_motion_matrix(est, i, j)
    dg_r_t = np.swapaxes(dg_r, 1, 2)
    e_r = dg_r_t @ dp_r
    e_t = np.einsum("nij,nj->ni", dg_r_t, scale * dp_t - dg_t)
    # expressed in the world axes of the estimate's end pose (rpg's T_c2_rot conjugation)
    rj = est.rotations("rel")[j]
    e_w = rj @ e_r @ np.swapaxes(rj, 1, 2)
    trans = np.linalg.norm(e_t, axis=1)
    cos = np.clip((np.trace(e_r, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    rot = np.degrees(np.arccos(cos))
    yaw = np.arctan2(e_w[:, 1, 0], e_w[:, 0, 0])
    cy = np.sqrt(e_w[:, 0, 0] ** 2 + e_w[:, 1, 0] ** 2)
    pitch = np.arctan2(-e_w[:, 2, 0], cy)
    roll = np.where(cy > 4 * np.finfo(float).eps, np.arctan2(e_w[:, 2, 1], e_w[:, 2, 2]),
                    np.arctan2(-e_w[:, 1, 2], e_w[:, 1, 1]))
    yaw = np.where(cy > 4 * np.finfo(float).eps, yaw, 0.0)
    return {
        "trans": trans,
        "trans_pct": trans / length * 100.0,
        "rot": rot,
        "rot_per_m": rot / length,
        "yaw": np.degrees(np.abs(yaw)),
        "gravity": np.degrees(np.sqrt(pitch**2 + roll**2)),
    }


@dataclass(frozen=True)
class RelOptions:
    """The sub-trajectory ``lengths`` (m; None: 10..50 % of the reference path) and the
    alignment (posyaw by default, as rpg; only a sim3 scale enters the errors)."""

    lengths: tuple[float, ...] | None = option(
        None, "sub-trajectory lengths in m (default 10, 20, 30, 40, 50 % of the reference path)", minimum=0.001,
        maximum=MAX_LENGTH_M, unit="m", metavar="M")
    align: AlignOptions = nested(AlignOptions, method="posyaw")

    def __post_init__(self) -> None:
        check_options(self)


def rel(
    ref: Trajectory,
    est: Trajectory,
    options: RelOptions = RelOptions(),
    *,
    sync: SyncArg = SyncOptions(),
    **changes: Any,
) -> RelResult:
    """Sub-trajectory relative errors of ``est`` against the whole reference ``ref``.

    ``lengths`` in metres; default 10..50 % of the reference's full path length. The
    alignment only contributes its scale (sim3) to the errors; the aligned estimate is kept
    for display."""
    o = with_fields(options, changes, "rel", {"sync": SyncOptions})
    sync = sync_options(sync)
    ref.require_orientations("rel")
    est.require_orientations("rel")
    full_length = ref.path_length()
    ref_m, est_m, info = synchronize(ref, est, sync)
    alignment = align_with(o.align, ref_m, est_m, time_origin_ns=first_stamp(ref))
    lengths = default_lengths(full_length) if o.lengths is None else list(o.lengths)
    acc = ref_m.distances()
    out = []
    for length in lengths:
        i, j = nearest_pairs(acc, length, MAX_LENGTH_DEVIATION * length, min_offset=0, strict=True)
        if len(i) == 0:
            continue
        errs = subtrajectory_errors(ref_m, est_m, i, j, length, alignment.scale)
        out.append(RelLength(float(length), len(i), i, j, errs, {k: error_stats(v) for k, v in errs.items()}))
    if not out:
        raise SlamevalError(
            f"no sub-trajectory of lengths {', '.join(f'{x:g}' for x in lengths)} m: the matched "
            f"reference path is {acc[-1]:.6g} m long; use shorter `lengths`"
        )
    return RelResult(out, alignment, info, ref_m, alignment.apply(est_m), full_length, alignment.scale_warnings)
