"""slameval: trajectory accuracy for SLAM, odometry and localization.

The Python API mirrors the command line: read trajectories, then one call per metric returns
a typed result with the statistics, the alignment and the association used.

>>> from slameval import read_trajectory, ape, SyncOptions
>>> res = ape(read_trajectory("gt.txt"), read_trajectory("est.txt"), align="se3")
>>> res.stats.rmse, res.alignment.method

A result saved with ``--save-results FILE.json`` (or :func:`save_result`) reads back with
``load_result("FILE.json")``: a :class:`SavedResult` (kind, label, stats, values, per-pose
errors and stamps, the inputs' sha256, the command line).
"""

from __future__ import annotations

import sys as _sys

# The console script (its __main__ is .../bin/slameval): SIGINT, SIGTERM and SIGHUP end it with
# their one line from this first statement of slameval on, before anything else is imported or
# compiled (slameval.cli.startup, imported next, puts its full handlers in their place); the
# Python library, whose __main__ is another program, is left alone.
if (getattr(_sys.modules.get("__main__"), "__file__", None) or "").replace("\\", "/").rsplit("/", 1)[-1] in (
        "slameval", "slameval-script.py"):
    import os as _os
    import signal as _signal

    def _early_exit(signum: int, _frame: object) -> None:
        names: dict[int, str] = {_signal.SIGINT: "interrupted", _signal.SIGTERM: "terminated by SIGTERM"}
        name = names.get(signum, "terminated by SIGHUP")
        _os.write(2, f"slameval: error: {name}\n".encode())
        _os._exit(128 + signum)

    for _signum in (_signal.SIGINT, _signal.SIGTERM, getattr(_signal, "SIGHUP", None)):
        if _signum is not None and _signal.getsignal(_signum) in (_signal.SIG_DFL, _signal.default_int_handler):
            _signal.signal(_signum, _early_exit)

from typing import TYPE_CHECKING  # noqa: E402

from slameval.version import __version__ as __version__  # noqa: E402  (re-exported)

# The public API by the module that defines it, imported on first use: ``import slameval``
# does not import numpy, so the command line can settle its process first (cli.entry).
_EXPORTS = {
    "Alignment": "core.alignment", "AlignOptions": "core.alignment", "align": "core.alignment",
    "OffsetOptions": "core.offset_options",
    "ApeOptions": "metrics.absolute", "ApeResult": "metrics.absolute", "ape": "metrics.absolute",
    "RpeOptions": "metrics.relative", "RpeResult": "metrics.relative", "rpe": "metrics.relative",
    "KittiOptions": "metrics.kitti", "KittiResult": "metrics.kitti", "kitti_odometry": "metrics.kitti",
    "kitti_odometry_pooled": "metrics.kitti",
    "RelOptions": "metrics.subtrajectory", "RelResult": "metrics.subtrajectory", "rel": "metrics.subtrajectory",
    "SyncInfo": "core.associate", "SyncOptions": "core.associate", "associate_nearest": "core.associate",
    "associate_one_to_one": "core.associate", "synchronize": "core.associate",
    "ReadOptions": "formats", "detect_format": "formats", "read_trajectory": "formats", "write_trajectory": "formats",
    "ErrorStats": "core.stats", "error_stats": "core.stats",
    "Trajectory": "core.trajectory",
    "SavedResult": "runs.saved_results", "load_result": "runs.result_files", "save_result": "runs.saved_results",
    "SlamevalError": "core.errors", "SlamevalWarning": "core.errors",
}
__all__ = [
    "AlignOptions", "Alignment", "ApeOptions", "ApeResult", "ErrorStats", "KittiOptions", "KittiResult",
    "OffsetOptions", "ReadOptions", "RelOptions", "RelResult", "RpeOptions", "RpeResult", "SavedResult",
    "SlamevalError", "SlamevalWarning", "SyncInfo", "SyncOptions", "Trajectory", "align", "ape", "associate_nearest",
    "associate_one_to_one", "detect_format", "error_stats", "kitti_odometry", "kitti_odometry_pooled",
    "load_result", "read_trajectory", "rel", "rpe", "save_result", "synchronize", "write_trajectory",
]

if TYPE_CHECKING:
    from slameval.core.alignment import Alignment, AlignOptions, align
    from slameval.core.associate import SyncInfo, SyncOptions, associate_nearest, associate_one_to_one, synchronize
    from slameval.core.errors import SlamevalError, SlamevalWarning
    from slameval.core.offset_options import OffsetOptions
    from slameval.core.stats import ErrorStats, error_stats
    from slameval.core.trajectory import Trajectory
    from slameval.formats import ReadOptions, detect_format, read_trajectory, write_trajectory
    from slameval.metrics.absolute import ApeOptions, ApeResult, ape
    from slameval.metrics.kitti import KittiOptions, KittiResult, kitti_odometry, kitti_odometry_pooled
    from slameval.metrics.relative import RpeOptions, RpeResult, rpe
    from slameval.metrics.subtrajectory import RelOptions, RelResult, rel
    from slameval.runs.result_files import load_result
    from slameval.runs.saved_results import SavedResult, save_result


def __getattr__(name: str):
    """A public name, imported from its module on first use; or a submodule (``slameval.formats``),
    imported on first use as well."""
    import importlib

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

