"""The options of a metric's clock-offset estimate (``offset``: :class:`OffsetOptions`), apart
from the estimate itself (:mod:`slameval.core.time_offset`), which a run imports only when it
estimates the offset."""

from __future__ import annotations

from dataclasses import dataclass

from slameval.core.options import MAX_SECONDS, check_companions, check_options, option

DEFAULT_RANGE_S = 1.0


@dataclass(frozen=True)
class OffsetOptions:
    """Whether a metric first estimates the clock offset (``estimate``), searching
    ``sync.offset`` +- ``range`` seconds; the motion is fitted by the metric's alignment method
    when that is se3, sim3 or posyaw, else by se3. A metric's options hold one as ``offset``."""

    estimate: bool = option(False, "estimate the constant offset to add to the estimate's stamps, then use it",
                            flag="--estimate-offset", group="association")
    range: float = option(DEFAULT_RANGE_S, "with the offset estimate: search the given offset +- S", positive=True,
                          maximum=MAX_SECONDS, unit="s", metavar="S", group="association")

    def __post_init__(self) -> None:
        check_options(self)
        check_companions(self, (("range", "estimate", "the half-width of the offset estimate's search"),), "offset.")
