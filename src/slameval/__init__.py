"""slameval: trajectory accuracy for SLAM, odometry and localization.

The Python API mirrors the command line: read trajectories, then one call per metric returns
a typed result with the statistics, the alignment and the association used.

>>> from slameval import read_trajectory, ape, SyncOptions
>>> res = ape(read_trajectory("gt.txt"), read_trajectory("est.txt"), align_method="se3")
>>> res.stats.rmse, res.alignment.method
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import TYPE_CHECKING

from .errors import SlamevalError, SlamevalWarning

__version__ = "0.1.0"

# The public API by the module that defines it, imported on first use: ``import slameval``
# does not import numpy, so the command line can settle its process first (cli.entry).
_EXPORTS = {
    "Alignment": "align", "align": "align",
    "ApeResult": "ape", "ape": "ape",
    "SyncInfo": "associate", "SyncOptions": "associate", "associate_nearest": "associate",
    "associate_one_to_one": "associate", "synchronize": "associate",
    "detect_format": "formats", "read_trajectory": "formats", "write_trajectory": "formats",
    "ErrorStats": "stats", "error_stats": "stats",
    "Trajectory": "trajectory",
}
__all__ = [
    "Alignment", "ApeResult", "ErrorStats", "SlamevalError", "SlamevalWarning", "SyncInfo",
    "SyncOptions", "Trajectory", "align", "ape", "associate_nearest", "associate_one_to_one",
    "detect_format", "error_stats", "read_trajectory", "synchronize", "write_trajectory",
]

if TYPE_CHECKING:
    from .align import Alignment, align
    from .ape import ApeResult, ape
    from .associate import SyncInfo, SyncOptions, associate_nearest, associate_one_to_one, synchronize
    from .formats import detect_format, read_trajectory, write_trajectory
    from .stats import ErrorStats, error_stats
    from .trajectory import Trajectory


def __getattr__(name: str):
    """A public name, imported from its module on first use; or a submodule (``slameval.rpe``),
    imported on first use as well."""
    module = _EXPORTS.get(name)
    if module is not None:
        value = getattr(importlib.import_module(f".{module}", __name__), name)
        globals()[name] = value
        return value
    if not name.startswith("__"):
        try:
            return importlib.import_module(f".{name}", __name__)
        except ModuleNotFoundError as e:
            if e.name != f"{__name__}.{name}":
                raise
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))


class _Package(types.ModuleType):
    """``slameval.ape`` and ``slameval.align`` stay the functions when their modules (of the
    same names) are imported: the import system's binding of the submodule is not kept."""

    def __setattr__(self, name: str, value) -> None:
        if isinstance(value, types.ModuleType) and _EXPORTS.get(name) == name:
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package
