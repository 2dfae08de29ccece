"""What a metric does to the estimate before it pairs the poses: the clock offset estimated
(``offset.estimate``: :func:`slameval.core.time_offset.estimate_time_offset`, fitted with the
metric's alignment method when that is se3, sim3 or posyaw, else se3) and the body extrinsic
estimated or given (``estimate_extrinsic``, ``extrinsic``: :mod:`slameval.core.extrinsic`,
fitted jointly with the offset when both are asked for). ape and rpe share it."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

from slameval.core.associate import SyncOptions
from slameval.core.errors import ResultWarning
from slameval.core.offset_options import OffsetOptions
from slameval.core.trajectory import Trajectory

if TYPE_CHECKING:
    from slameval.core.extrinsic import Extrinsic
    from slameval.core.time_offset import TimeOffset

OFFSET_FITS = ("se3", "sim3", "posyaw")


@dataclass(frozen=True)
class Prepared:
    """The estimate as the metric pairs it (``est``: moved onto the reference's body when an
    extrinsic applies), the association options with the offset applied (``sync``), the
    offset estimated alone (``time_offset``; ``applied`` False when the joint fit replaced it or
    it was not trusted), the ``extrinsic``, and the warnings about them."""

    est: Trajectory
    sync: SyncOptions
    time_offset: TimeOffset | None
    extrinsic: Extrinsic | None
    warnings: tuple[ResultWarning, ...]


def prepare(ref: Trajectory, est: Trajectory, sync: SyncOptions, offset: OffsetOptions, method: str,
            estimate_extrinsic: bool, extrinsic: tuple[float, ...] | None) -> Prepared:
    """The estimate, the sync options and the offset and extrinsic a metric applies (see the
    module docstring); ``method`` is the metric's alignment method."""
    found, warnings = None, []
    if offset.estimate:
        from slameval.core.time_offset import estimate_time_offset  # only for a run that estimates it

        fit = method if method in OFFSET_FITS else "se3"
        found = estimate_time_offset(ref, est, offset_range=offset.range, align=fit, sync=sync)
        if found.trusted:
            found = replace(found, applied=True)
            sync = replace(sync, offset=found.estimated_s)
        else:  # evaluated at the offset given, and said why
            warnings.append(ResultWarning("offset_untrusted", found.distrust() + "; it is not applied",
                                          estimated_s=found.estimated_s, rmse_m=found.rmse_m,
                                          rmse_start_m=found.rmse_start_m))
    x = None
    if estimate_extrinsic or extrinsic is not None:  # est moved onto the reference's body: est X^-1
        from slameval.core.extrinsic import extrinsic_for  # the fit, only for a run that uses it

        x = extrinsic_for(ref, est, extrinsic, method=method, estimate_offset=offset.estimate, sync=sync)
        est = x.apply(est)
        if x.offset_s is not None:  # the offset fitted jointly replaces the one fitted alone
            sync = replace(sync, offset=x.offset_s)
            found = None if found is None else replace(found, applied=False)
        warnings += x.warnings
    return Prepared(est, sync, found, x, tuple(warnings))
