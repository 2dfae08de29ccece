"""``slameval calibrate``: the body extrinsic X and the clock offset of an estimate, fitted
together (:func:`slameval.core.extrinsic.estimate_extrinsic`), the offset started from the one
estimated alone (:func:`slameval.core.time_offset.estimate_time_offset`)."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

from slameval.core.alignment import AlignOptions
from slameval.core.associate import SyncOptions
from slameval.core.errors import SlamevalError
from slameval.core.extrinsic import Extrinsic, estimate_extrinsic
from slameval.core.offset_options import OffsetOptions
from slameval.core.options import check_options, nested
from slameval.core.time_offset import TimeOffset, estimate_time_offset
from slameval.core.trajectory import Trajectory


@dataclass(frozen=True)
class CalibrateOptions:
    """What ``slameval calibrate`` fits: the world alignment ``align.method`` (se3, or sim3 for
    a monocular estimate; the fit uses every matched pose) and, with ``offset.estimate`` (on by
    default), the clock offset, started from the offset estimated alone within
    ``offset.range`` (s)."""

    align: AlignOptions = nested(AlignOptions, method="se3")
    offset: OffsetOptions = nested(OffsetOptions, estimate=True)

    def __post_init__(self) -> None:
        check_options(self)
        if self.align.method not in ("se3", "sim3"):
            raise SlamevalError(f"`align.method` {self.align.method}: the extrinsic is fitted with an se3 or sim3 "
                                "world alignment; give se3 or sim3")
        if self.align != AlignOptions(self.align.method):
            raise SlamevalError("the extrinsic fit uses every matched pose, without a robust kernel: give only "
                                "`align.method`")


@dataclass(frozen=True)
class Calibration:
    """What :func:`calibrate` found: the ``extrinsic`` (with the jointly fitted offset) and
    the offset estimated alone that started it (``time_offset``; None without
    ``estimate_offset``, or when it was not trusted: the fit then started at ``sync.offset``)."""

    extrinsic: Extrinsic
    time_offset: TimeOffset | None

    def to_dict(self) -> dict[str, Any]:
        return {"extrinsic": self.extrinsic.to_dict(),
                "time_offset_alone": None if self.time_offset is None else self.time_offset.to_dict(),
                "warnings": [w.to_dict() for w in self.extrinsic.warnings]}


def calibrate(ref: Trajectory, est: Trajectory, options: CalibrateOptions = CalibrateOptions(), *,
              sync: SyncOptions = SyncOptions()) -> Calibration:
    """The extrinsic X (est = W ref X) and, with ``estimate_offset``, the clock offset, fitted
    jointly; the offset is started from :func:`estimate_time_offset` (when trusted)."""
    alone = None
    method = options.align.method
    if options.offset.estimate:
        alone = estimate_time_offset(ref, est, offset_range=options.offset.range, align=method, sync=sync)
        if alone.trusted:
            sync = replace(sync, offset=alone.estimated_s)
    found = estimate_extrinsic(ref, est, method=method, estimate_offset=options.offset.estimate, sync=sync)
    return Calibration(found, alone)
