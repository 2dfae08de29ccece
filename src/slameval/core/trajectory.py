"""The trajectory type: many poses in one vectorised value.

A :class:`Trajectory` holds N poses as plain arrays: positions (N, 3) in metres, optional
orientations as unit quaternions (N, 4) in (x, y, z, w) order, and optional timestamps as
int64 nanoseconds. A pose maps body coordinates to world coordinates:
``p_world = R(q) p_body + position``.

Optional per-pose covariances (N, 3, 3), as the estimator reported them:
``position_cov`` (m^2) of the position in the world frame of the positions, and
``orientation_cov`` (rad^2) of the rotation in the body frame, R_true = R Exp(d) with
d ~ N(0, orientation_cov) (ov_eval's convention; the readers turn ROS's fixed-axes,
parent-frame covariance into it). They stay as read when poses are moved (``with_poses``,
an alignment): :func:`slameval.core.nees.nees` rotates them by the alignment.

Optional ``velocities`` (N, 3), m/s, of the body's origin in the world frame of the positions,
as a file stored them (EuRoC ground truth's v_RS_R, nav_msgs/Odometry's twist turned into the
parent frame); as the covariances, they stay as read when poses are moved
(:mod:`slameval.metrics.velocity` applies the alignment).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slameval.core.errors import SlamevalError
from slameval.core.rotations import quat_to_matrix, vector_norms


@dataclass(frozen=True, eq=False)
class Trajectory:
    """N poses: ``positions`` (N, 3) m, ``orientations_xyzw`` (N, 4) or None, ``stamps_ns``
    (N,) int64 or None (index-only, as KITTI files without times).

    ``rotation_matrices`` (N, 3, 3) keeps the rotation matrices exactly as a file stored them
    (KITTI prints 7 digits, so they are a little off orthonormal); ``orientations_xyzw`` is then
    their nearest rotation. Error metrics compose the stored matrices, as evo and the KITTI
    devkit do, so that their numbers are reproduced.

    ``position_cov`` and ``orientation_cov`` (N, 3, 3) and ``velocities`` (N, 3) or None: see
    the module docstring; every selection of poses (``subset``) takes their rows,
    ``with_poses`` keeps them."""

    positions: np.ndarray
    orientations_xyzw: np.ndarray | None = None
    stamps_ns: np.ndarray | None = None
    name: str = ""
    rotation_matrices: np.ndarray | None = None
    position_cov: np.ndarray | None = None
    orientation_cov: np.ndarray | None = None
    velocities: np.ndarray | None = None

    def __post_init__(self) -> None:
        p = np.ascontiguousarray(self.positions, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 3:
            raise ValueError(f"positions must have shape (N, 3), got {p.shape}")
        object.__setattr__(self, "positions", p)
        n = p.shape[0]
        if self.orientations_xyzw is not None:
            q = np.ascontiguousarray(self.orientations_xyzw, dtype=np.float64)
            if q.shape != (n, 4):
                raise ValueError(f"orientations_xyzw must have shape ({n}, 4), got {q.shape}")
            object.__setattr__(self, "orientations_xyzw", q)
        if self.stamps_ns is not None:
            s = np.asarray(self.stamps_ns)
            if s.shape != (n,) or s.dtype != np.int64:
                raise ValueError(f"stamps_ns must be int64 of shape ({n},), got {s.dtype} {s.shape}")
            object.__setattr__(self, "stamps_ns", s)
        if self.rotation_matrices is not None:
            if self.orientations_xyzw is None or np.shape(self.rotation_matrices) != (n, 3, 3):
                raise ValueError("rotation_matrices must have shape (N, 3, 3) beside orientations")
        for attr in ("position_cov", "orientation_cov"):
            cov = getattr(self, attr)
            if cov is not None:
                c = np.ascontiguousarray(cov, dtype=np.float64)
                if c.shape != (n, 3, 3):
                    raise ValueError(f"{attr} must have shape ({n}, 3, 3), got {c.shape}")
                object.__setattr__(self, attr, c)
        if self.orientation_cov is not None and self.orientations_xyzw is None:
            raise ValueError("orientation_cov needs orientations")
        if self.velocities is not None:
            v = np.ascontiguousarray(self.velocities, dtype=np.float64)
            if v.shape != (n, 3):
                raise ValueError(f"velocities must have shape ({n}, 3), got {v.shape}")
            object.__setattr__(self, "velocities", v)

    def __len__(self) -> int:
        return len(self.positions)

    @property
    def has_orientations(self) -> bool:
        return self.orientations_xyzw is not None

    @property
    def has_stamps(self) -> bool:
        return self.stamps_ns is not None

    @property
    def has_covariances(self) -> bool:
        """Whether a position or an orientation covariance is known for each pose."""
        return self.position_cov is not None or self.orientation_cov is not None

    def step_lengths(self) -> np.ndarray:
        """|p_{i+1} - p_i| (m), N - 1 values."""
        return vector_norms(np.diff(self.positions, axis=0))

    def distances(self) -> np.ndarray:
        """Travelled distance from the first pose to each pose (m), N values starting at 0."""
        d = np.zeros(len(self))
        np.cumsum(self.step_lengths(), out=d[1:])
        return d

    def path_length(self) -> float:
        """Total travelled distance sum |p_{i+1} - p_i| (m)."""
        return float(self.step_lengths().sum())

    def subset(self, index: np.ndarray | slice) -> Trajectory:
        """The poses at ``index`` (an index array, a boolean mask or a slice); the trajectory
        itself when an index array takes every pose in order (its arrays are never written)."""
        if _is_every_index(index, len(self)):
            return self
        numbers = index if isinstance(index, np.ndarray) and index.dtype.kind in "iu" else None

        def rows(a: np.ndarray) -> np.ndarray:
            return a[index] if numbers is None else a.take(numbers, axis=0)  # take: twice as fast for rows

        def rows_of(a: np.ndarray | None) -> np.ndarray | None:
            return None if a is None else rows(a)

        return Trajectory(rows(self.positions), rows_of(self.orientations_xyzw), rows_of(self.stamps_ns), self.name,
                          rows_of(self.rotation_matrices), rows_of(self.position_cov), rows_of(self.orientation_cov),
                          rows_of(self.velocities))

    def with_poses(
        self,
        positions: np.ndarray,
        orientations_xyzw: np.ndarray | None,
        rotation_matrices: np.ndarray | None = None,
    ) -> Trajectory:
        """The same stamps, name, covariances and velocities (as they are: see the module
        docstring) with other poses."""
        return Trajectory(positions, orientations_xyzw, self.stamps_ns, self.name, rotation_matrices,
                          self.position_cov, self.orientation_cov if orientations_xyzw is not None else None,
                          self.velocities)

    def rotations(self, why: str = "this metric") -> np.ndarray:
        """Rotation matrices (N, 3, 3): as stored in the file when it stored matrices."""
        if self.rotation_matrices is not None:
            return self.rotation_matrices
        return quat_to_matrix(self.require_orientations(why))

    def require_orientations(self, why: str) -> np.ndarray:
        """The orientations, or an error saying this trajectory has positions only."""
        if self.orientations_xyzw is None:
            raise SlamevalError(
                f"{why} needs orientations, but {self.name or 'this trajectory'} has positions "
                "only (of the metrics, only ape with `relation` trans works on positions alone)"
            )
        return self.orientations_xyzw


def _is_every_index(index: np.ndarray | slice, n: int) -> bool:
    """``index`` is the int array 0, 1, ..., n - 1."""
    return (
        isinstance(index, np.ndarray)
        and index.dtype.kind in "iu"
        and index.shape == (n,)
        and (n == 0 or (index[0] == 0 and index[-1] == n - 1 and bool((np.diff(index) == 1).all())))
    )
