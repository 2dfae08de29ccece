"""slameval: trajectory accuracy for SLAM, odometry and localization.

The Python API mirrors the command line: read trajectories, then one call per metric returns
a typed result with the statistics, the alignment and the association used.

>>> from slameval import read_trajectory, ape, SyncOptions
>>> res = ape(read_trajectory("gt.txt"), read_trajectory("est.txt"), align_method="se3")
>>> res.stats.rmse, res.alignment.method
"""

from __future__ import annotations

__version__ = "0.1.0"

from .align import Alignment, align
from .ape import ApeResult, ape
from .associate import SyncInfo, SyncOptions, associate_nearest, associate_one_to_one, synchronize
from .errors import SlamevalError, SlamevalWarning
from .formats import detect_format, read_trajectory, write_trajectory
from .stats import ErrorStats, error_stats
from .trajectory import Trajectory

__all__ = [
    "Alignment", "ApeResult", "ErrorStats", "SlamevalError", "SlamevalWarning", "SyncInfo",
    "SyncOptions", "Trajectory", "align", "ape", "associate_nearest", "associate_one_to_one",
    "detect_format", "error_stats", "read_trajectory", "synchronize", "write_trajectory",
]
