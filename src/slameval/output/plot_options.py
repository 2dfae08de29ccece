"""How trajectories are drawn: the projection (``plot_mode``, which ``slameval plot`` and the
metric commands' ``--plot`` figures take) and, for ``slameval plot --align-to``, the alignment.
Declared apart from the drawing so that a command's flags cost no drawing code."""

from __future__ import annotations

from dataclasses import dataclass

from slameval.core.alignment import AlignOptions
from slameval.core.options import check_options, nested, option

# the projections of a trajectory panel; auto: the plane the motion spans most (KITTI: xz)
PLOT_MODES = ("auto", "xy", "xz", "yz", "xyz")
TRAJECTORY_MODES = tuple(m for m in PLOT_MODES if m != "auto")  # the projections drawn
X_AXES = ("time", "distance", "index")  # the x axis of error curves


@dataclass(frozen=True)
class TrajectoryPlotOptions:
    """How ``slameval plot`` draws: the projection (``plot_mode``, which the metric commands'
    ``--plot`` figures take too), and how each trajectory is aligned to the reference when one
    is given (``--align-to``)."""

    align: AlignOptions = nested(AlignOptions, method="se3")
    plot_mode: str = option("auto", "the projection of the trajectory panel (xyz: 3D; auto: the plane the motion "
                            "spans most: KITTI xz)", choices=PLOT_MODES, group="output")

    def __post_init__(self) -> None:
        check_options(self)
