"""Velocity errors: ape's ``relation`` velocity, |v_est - v_ref| in m/s per matched pose.

Both velocities are of the body's origin, in the reference's world frame, at the matched poses
(ape's association and alignment), each taken, by ``velocity_source``:

- ``auto`` (default): the velocities the files stored when both trajectories store them (the
  Trajectory's ``velocities``: EuRoC ground truth's v_RS_R, nav_msgs/Odometry's twist turned
  from the child frame into the parent frame, v = R v_child), else both from the poses (a
  stored instantaneous velocity beside a difference across a gap would differ where the two
  agree: both are taken alike);
- ``poses``: always from the poses.

From the poses: central differences of the matched positions on the reference's clock,
v_i = (p_{i+1} - p_{i-1}) / (t_{i+1} - t_{i-1}) with t the matched reference stamps (the
estimate's stamps plus ``offset`` are within ``max_dt`` of them), one-sided at the ends
(p_1 - p_0) / (t_1 - t_0) and likewise at the last pose. The estimate's positions are the
aligned ones (so already in the reference frame); both trajectories are differenced over the
same intervals, so the estimate's own stamp jitter adds nothing. Across a gap of the matched
poses the difference is the mean velocity over the gap, for both alike.

A stored velocity of the estimate is in its own world frame: the alignment p -> s R p + t moves
it as v -> s R v. The reference's stays as stored.

evo and rpg_trajectory_evaluation have no velocity error; trajectopy reports speeds.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from slameval.core.alignment import Alignment
from slameval.core.errors import SlamevalError
from slameval.core.options import option
from slameval.core.rotations import vector_norms
from slameval.core.trajectory import Trajectory
from slameval.metrics.motion import RELATIONS

APE_RELATIONS = (*RELATIONS, "velocity")
VELOCITY_SOURCES = ("auto", "poses")


def ape_relation_option() -> Any:
    """ape's ``relation`` option: rpe's relations and velocity."""
    return option("trans", "trans (m), rot (deg), full (unitless) or velocity (m/s: |v_est - v_ref|)",
                  choices=APE_RELATIONS)


def velocity_source_option() -> Any:
    """ape's ``velocity_source`` option."""
    return option("auto", "with `relation` velocity: auto takes a velocity the file stores (EuRoC ground truth, "
                          "Odometry's twist), else central differences of the poses on the reference's clock; poses: "
                          "always the differences", choices=VELOCITY_SOURCES)


def check_velocity_options(o: Any) -> None:
    """``velocity_source`` other than auto only with ``relation`` velocity; no projection."""
    if o.velocity_source != "auto" and o.relation != "velocity":
        raise SlamevalError(f"`velocity_source` {o.velocity_source} is for `relation` velocity: give `relation` "
                            "velocity too, or leave `velocity_source` out")
    if o.relation == "velocity" and o.project_to_plane is not None:
        raise SlamevalError("`relation` velocity is measured in 3-D: leave `project_to_plane` out")


def central_velocities(positions: np.ndarray, stamps_ns: np.ndarray) -> np.ndarray:
    """Velocities (N, 3), m/s, of ``positions`` (N, 3) at ``stamps_ns`` (N,) int64 ns: central
    differences, one-sided at the ends (see the module docstring)."""
    n = len(positions)
    if n < 2:
        raise SlamevalError(f"`relation` velocity needs at least 2 matched poses, got {n}")
    after = np.minimum(np.arange(n) + 1, n - 1)
    before = np.maximum(np.arange(n) - 1, 0)
    dt_ns = stamps_ns[after] - stamps_ns[before]  # exact int64 differences
    if (dt_ns <= 0).any():
        raise SlamevalError("`relation` velocity: matched poses repeat a reference stamp (a reference pose paired "
                            "twice), so no difference of positions is defined there; use `one_to_one` association")
    out: np.ndarray = (positions[after] - positions[before]) / (dt_ns / 1e9)[:, None]
    return out


def velocity_errors(ref: Trajectory, est_aligned: Trajectory, alignment: Alignment, source: str = "auto"
                    ) -> np.ndarray:
    """|v_est - v_ref| (m/s) per matched pose of ``ref`` and the aligned estimate (ape's
    ``ref`` and ``est_aligned``), the estimate aligned by ``alignment``; see the module
    docstring for ``source`` and the frames: both velocities stored, or both from the poses."""
    if source == "auto" and ref.velocities is not None and est_aligned.velocities is not None:
        v_ref = ref.velocities
        v_est = alignment.scale * (est_aligned.velocities @ np.asarray(alignment.rotation).T)  # s R v
    else:
        clock = _clock(ref)
        v_ref, v_est = central_velocities(ref.positions, clock), central_velocities(est_aligned.positions, clock)
    return vector_norms(v_est - v_ref)


def _clock(ref: Trajectory) -> np.ndarray:
    if ref.stamps_ns is None:
        raise SlamevalError("`relation` velocity needs timestamps; these poses are matched by index (give the "
                            "KITTI times files)")
    return ref.stamps_ns
