"""The extrinsic options of the metrics (``estimate_extrinsic``, ``extrinsic``) and their
checks, apart from the fit (:mod:`slameval.core.extrinsic`), which a run imports only when it
estimates or applies an extrinsic."""

from __future__ import annotations

from typing import Any

import numpy as np

from slameval.core.errors import SlamevalError
from slameval.core.options import option
from slameval.core.rotations import quat_normalize

QUAT_TOL = 1e-3  # a given extrinsic's quaternion may be this far from unit norm


def estimate_extrinsic_option() -> Any:
    """The ``estimate_extrinsic`` option of a metric."""
    return option(False, "estimate the estimate's body frame in the reference's (rotation and lever arm) jointly with "
                         "the world alignment (and the clock offset, with ape's --estimate-offset), then apply it",
                  group="alignment")


def extrinsic_option() -> Any:
    """The ``extrinsic`` option: a known X, x y z qx qy qz qw."""
    return option(None, "a known extrinsic to apply: the estimate's body frame in the reference's body frame, "
                        "x y z (m) qx qy qz qw", metavar="V", group="alignment")


def given_extrinsic(values: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
    """(q_xyzw, t) of the ``extrinsic`` option's seven numbers x y z qx qy qz qw."""
    if len(values) != 7:
        raise SlamevalError(f"`extrinsic` takes 7 numbers, x y z qx qy qz qw; got {len(values)}")
    v = np.asarray(values, dtype=np.float64)
    norm = float(np.linalg.norm(v[3:]))
    if not abs(norm - 1.0) <= QUAT_TOL:
        raise SlamevalError(f"`extrinsic`'s quaternion qx qy qz qw has norm {norm:.6g}, not 1: give a unit quaternion")
    return quat_normalize(v[3:]), v[:3]


def check_extrinsic_options(o: Any) -> None:
    """The checks across the extrinsic fields of an options object: not both
    ``estimate_extrinsic`` and ``extrinsic``, and a valid given one."""
    if o.extrinsic is not None:
        if o.estimate_extrinsic:
            raise SlamevalError("`estimate_extrinsic` estimates the extrinsic that `extrinsic` gives: give one of them")
        given_extrinsic(o.extrinsic)
