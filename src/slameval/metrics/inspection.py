"""What a trajectory is and what is wrong with it: the core of ``slameval info``.

:func:`inspect_trajectory` takes a :class:`Trajectory` as it was read (file order, quaternions
as stored, so that the checks see what the readers would fix up) and returns a
:class:`TrajectoryInfo` with:

- statistics, on the poses sorted by time (stable): count, start, end, duration, rate (from
  the median interval), the largest gap, path length, bounding box;
- checks: stamps earlier than the one before (in file order), stamps that repeat the one
  before, jumps, quaternions whose norm is off 1 by more than 1e-3 (what the readers
  normalise with a warning).

A jump is a step far beyond the trajectory's usual speed. The usual speed is the 90th
percentile of the speeds |p_{i+1} - p_i| / dt_i of the steps that move, and a step jumps when
it is longer than ``jump_factor`` (default 10) times what that speed covers in
max(dt_i, median dt): the floor at the median interval keeps the jitter of stamps that come
close together from looking like speed. The same rule applies to the rotation angle between
consecutive orientations. Without stamps, steps are compared with the usual step.

A motion jump is the same trajectory's motion departing from itself
(:func:`slameval.metrics.motion_jumps.motion_outliers`): a step whose residual against the velocity
of the steps within +-0.5 s stands out (over 5 times the median residual and 2.5 times the second
largest within +-1 s, one step dominating its event), is at least twice the median step length,
what the median speed covers in 0.1 s, and ten times the data's resolution (its smallest
coordinate change), so that the ordinary accelerations of a smooth, finely sampled path, and its
quantisation, are not taken for jumps. Steps over and next to a gap are left out.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from slameval.core.rotations import QUAT_NORM_TOL, quat_norm, quat_normalize, step_angles, vector_norms
from slameval.core.stats import median, quantile
from slameval.core.trajectory import Trajectory
from slameval.metrics.motion_jumps import motion_outliers

JUMP_FACTOR = 10.0
USUAL_PERCENTILE = 90.0
MAX_LISTED = 20


@dataclass(frozen=True)
class Finding:
    """A check's result: how many poses fail it and the first of them (index in file order,
    0-based, and its stamp)."""

    count: int
    first_index: int | None = None
    first_stamp_ns: int | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"count": self.count, "first_index": self.first_index, "first_stamp_ns": self.first_stamp_ns,
                "first_stamp_s": None if self.first_stamp_ns is None else self.first_stamp_ns / 1e9}


@dataclass(frozen=True)
class Jump:
    """A step to pose ``index`` (file order) far beyond the usual speed: ``kind`` 'translation'
    (``size`` in m) or 'rotation' (``size`` in degrees); ``ratio``: how many times what the usual
    speed covers in that interval."""

    kind: str
    index: int
    stamp_ns: int | None
    size: float
    dt_s: float | None
    ratio: float

    @property
    def unit(self) -> str:
        return "m" if self.kind == "translation" else "deg"

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "index": self.index, "stamp_ns": self.stamp_ns,
                "stamp_s": None if self.stamp_ns is None else self.stamp_ns / 1e9,
                "size": self.size, "unit": self.unit, "dt_s": self.dt_s, "ratio": self.ratio}


@dataclass(frozen=True)
class MotionJump:
    """A departure of the trajectory from its own motion at pose ``index`` (file order; the pose
    after the step): ``size_m`` the step's residual against its neighbours' velocity (m),
    ``ratio`` that residual in median residuals."""

    index: int
    stamp_ns: int | None
    size_m: float
    ratio: float

    def to_dict(self) -> dict[str, Any]:
        return {"index": self.index, "stamp_ns": self.stamp_ns,
                "stamp_s": None if self.stamp_ns is None else self.stamp_ns / 1e9,
                "size_m": self.size_m, "ratio": self.ratio}


@dataclass(frozen=True)
class TrajectoryInfo:
    """Statistics and checks of one trajectory (see the module docstring). Times in seconds
    unless ``_ns``; ``usual_speed`` in m/s (m per pose without stamps) and
    ``usual_angular_speed`` in deg/s (deg per pose); ``jumps`` lists the first MAX_LISTED of
    ``n_jumps``."""

    name: str
    n_poses: int
    has_orientations: bool
    has_stamps: bool
    start_ns: int | None
    end_ns: int | None
    duration_s: float | None
    rate_hz: float | None
    median_dt_s: float | None
    max_gap_s: float | None
    max_gap_after_ns: int | None
    path_length_m: float
    bbox_min: tuple[float, float, float]
    bbox_max: tuple[float, float, float]
    not_increasing: Finding
    duplicates: Finding
    non_unit_quaternions: Finding
    max_quat_norm_error: float | None
    usual_speed: float | None
    usual_angular_speed: float | None
    jump_factor: float
    n_jumps: int
    jumps: tuple[Jump, ...]
    n_motion_jumps: int = 0
    motion_jumps: tuple[MotionJump, ...] = ()

    @property
    def ok(self) -> bool:
        """No check found anything."""
        return not (self.not_increasing.count or self.duplicates.count or self.non_unit_quaternions.count
                    or self.n_jumps or self.n_motion_jumps)

    @property
    def extent(self) -> tuple[float, float, float]:
        lo, hi = self.bbox_min, self.bbox_max
        return (float(hi[0] - lo[0]), float(hi[1] - lo[1]), float(hi[2] - lo[2]))

    def to_dict(self) -> dict[str, Any]:
        s = None if self.start_ns is None else self.start_ns / 1e9
        e = None if self.end_ns is None else self.end_ns / 1e9
        return {
            "name": self.name,
            "n_poses": self.n_poses,
            "has_orientations": self.has_orientations,
            "has_stamps": self.has_stamps,
            "start_ns": self.start_ns, "end_ns": self.end_ns, "start_s": s, "end_s": e,
            "duration_s": self.duration_s,
            "rate_hz": self.rate_hz,
            "median_dt_s": self.median_dt_s,
            "max_gap_s": self.max_gap_s,
            "max_gap_after_ns": self.max_gap_after_ns,
            "path_length_m": self.path_length_m,
            "bbox_min": list(self.bbox_min), "bbox_max": list(self.bbox_max), "extent": list(self.extent),
            "ok": self.ok,
            "checks": {
                "stamps_not_increasing": self.not_increasing.to_dict(),
                "duplicate_stamps": self.duplicates.to_dict(),
                "non_unit_quaternions": dict(self.non_unit_quaternions.to_dict(),
                                             max_norm_error=self.max_quat_norm_error),
                "jumps": {"count": self.n_jumps, "factor": self.jump_factor, "usual_speed": self.usual_speed,
                          "usual_angular_speed": self.usual_angular_speed,
                          "listed": [j.to_dict() for j in self.jumps]},
                "motion_jumps": {"count": self.n_motion_jumps, "listed": [j.to_dict() for j in self.motion_jumps]},
            },
        }


def inspect_trajectory(traj: Trajectory, jump_factor: float = JUMP_FACTOR) -> TrajectoryInfo:
    """Statistics and checks of ``traj`` as read (see the module docstring)."""
    if jump_factor <= 0:
        raise ValueError(f"jump_factor must be > 0, got {jump_factor}")
    n = len(traj)
    stamps = traj.stamps_ns
    q = traj.orientations_xyzw
    # checks in file order
    not_increasing = duplicates = Finding(0)
    order = np.arange(n)
    if stamps is not None and n > 1:
        back = np.flatnonzero(np.diff(stamps) < 0) + 1
        if back.size:
            not_increasing = Finding(int(back.size), int(back[0]), int(stamps[back[0]]))
            order = np.argsort(stamps, kind="stable")
    non_unit, max_norm_err = Finding(0), None
    if q is not None and n:
        norm = quat_norm(q)  # huge components: their true norm, not inf (the readers refuse one beyond float64)
        err = np.abs(norm - 1.0)
        max_norm_err = float(err.max())
        off = np.flatnonzero(err > QUAT_NORM_TOL)
        if off.size:
            non_unit = Finding(int(off.size), int(off[0]), None if stamps is None else int(stamps[off[0]]))
    # statistics on the time-sorted poses
    pos = traj.positions[order]
    st = None if stamps is None else stamps[order]
    start = end = duration = rate = median_dt = max_gap = gap_after = None
    dt = None
    if st is not None and n:
        start, end = int(st[0]), int(st[-1])
        duration = (end - start) / 1e9
    if st is not None and n > 1:
        dt_ns = np.diff(st)
        dup = np.flatnonzero(dt_ns == 0) + 1
        if dup.size:
            duplicates = Finding(int(dup.size), int(order[dup[0]]), int(st[dup[0]]))
        dt = dt_ns / 1e9
        positive = dt[dt > 0]
        if positive.size:
            median_dt = median(positive)
            rate = 1.0 / median_dt
        g = int(np.argmax(dt_ns))
        max_gap, gap_after = float(dt[g]), int(st[g])
    steps = vector_norms(np.diff(pos, axis=0))
    jumps: list[Jump] = []
    usual, jt = _jumps(steps, dt, median_dt, jump_factor)
    for i, ratio in jt:
        jumps.append(Jump("translation", int(order[i + 1]), None if st is None else int(st[i + 1]),
                          float(steps[i]), None if dt is None else float(dt[i]), ratio))
    usual_ang = None
    if q is not None and n > 1:
        qs = quat_normalize(np.where(norm[order, None] > 0, q[order], [0.0, 0.0, 0.0, 1.0]))
        angles = np.degrees(step_angles(qs))
        usual_ang, jr = _jumps(angles, dt, median_dt, jump_factor)
        for i, ratio in jr:
            jumps.append(Jump("rotation", int(order[i + 1]), None if st is None else int(st[i + 1]),
                              float(angles[i]), None if dt is None else float(dt[i]), ratio))
    jumps.sort(key=lambda j: (j.stamp_ns if j.stamp_ns is not None else j.index, j.kind))
    motion = _motion_jumps(pos, st, order)
    return TrajectoryInfo(
        name=traj.name, n_poses=n, has_orientations=q is not None, has_stamps=stamps is not None,
        start_ns=start, end_ns=end, duration_s=duration, rate_hz=rate, median_dt_s=median_dt,
        max_gap_s=max_gap, max_gap_after_ns=gap_after, path_length_m=float(steps.sum()),
        bbox_min=_triple(pos.min(axis=0) if n else np.zeros(3)),
        bbox_max=_triple(pos.max(axis=0) if n else np.zeros(3)),
        not_increasing=not_increasing, duplicates=duplicates, non_unit_quaternions=non_unit,
        max_quat_norm_error=max_norm_err, usual_speed=usual, usual_angular_speed=usual_ang,
        jump_factor=float(jump_factor), n_jumps=len(jumps), jumps=tuple(jumps[:MAX_LISTED]),
        n_motion_jumps=len(motion), motion_jumps=tuple(motion[:MAX_LISTED]),
    )


def _motion_jumps(pos: np.ndarray, stamps: np.ndarray | None, order: np.ndarray) -> list[MotionJump]:
    """The motion jumps of the time-sorted positions ``pos`` (see the module docstring)."""
    found = motion_outliers(pos, stamps)
    return [MotionJump(int(order[k + 1]), None if stamps is None else int(stamps[k + 1]), size, ratio)
            for k, size, ratio in zip(found.steps, found.size_m, found.ratio)]


def _jumps(size: np.ndarray, dt: np.ndarray | None, median_dt: float | None,
           factor: float) -> tuple[float | None, list[tuple[int, float]]]:
    """(usual speed, [(step index, ratio), ...]) for step sizes ``size`` over intervals ``dt``
    (None: per step). Steps with dt <= 0 are repeated or unsorted stamps, reported elsewhere."""
    if size.size == 0:
        return None, []
    if dt is None or median_dt is None:
        span = np.ones_like(size)
        use = np.ones(size.shape, dtype=bool)
    else:
        use = dt > 0
        span = np.maximum(dt, median_dt)
    moving = use & (size > 0)
    if not moving.any():
        return 0.0, []
    rate = size[moving] / (np.ones(int(moving.sum())) if dt is None or median_dt is None else dt[moving])
    usual = quantile(rate, USUAL_PERCENTILE / 100)
    if usual <= 0:
        return usual, []
    ratio = np.where(use, size / (usual * span), 0.0)
    hits = np.flatnonzero(ratio > factor)
    return usual, [(int(i), float(ratio[i])) for i in hits]


def _triple(v: np.ndarray) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))
