"""TUM RGB-D trajectory files: ``timestamp tx ty tz qx qy qz qw`` per line.

Timestamps in decimal seconds, ``#`` comments, spaces or commas. Rows of 4 numbers
(``timestamp tx ty tz``) give a position-only trajectory.

Rows of 20 numbers are OpenVINS ov_eval's files with covariances: the 8 TUM columns, then the
upper triangle (11 12 13 22 23 33) of the 3x3 orientation covariance (rad^2, of a rotation
error in the body frame: R_true = R Exp(d)) and that of the 3x3 position covariance (m^2, in
the world frame).
"""

from __future__ import annotations

import numpy as np

from slameval.core.trajectory import Trajectory
from slameval.formats.output_paths import atomic_write, format_rows
from slameval.formats.text import Layouts, read_table
from slameval.formats.validation import checked_trajectory

# stamp, then positions 1-3 and the quaternion 4-7 (x y z w); 4 columns: positions only; 20: ov_eval's,
# the upper triangles of the orientation (8-13) and the position (14-19) covariances after
TUM_LAYOUTS: Layouts = {8: ((1, 2, 3), (4, 5, 6, 7)), 4: ((1, 2, 3),),
                        20: ((1, 2, 3), (4, 5, 6, 7), tuple(range(8, 14)), tuple(range(14, 20)))}
# the entries 11 12 13 22 23 33 of an upper triangle at the places of the full 3x3
_SYMMETRIC = np.array([[0, 1, 2], [1, 3, 4], [2, 4, 5]])


def read_tum(path: str, name: str = "", as_stored: bool = False, *, duplicates: str = "keep",
             covariances: bool = True) -> Trajectory:
    """A TUM file (or ov_eval's 20 columns: its covariances unless not ``covariances``)."""
    table = read_table(path, TUM_LAYOUTS, stamp_column=True, what="TUM")
    positions, quats = table.groups[:2] if table.n_cols != 4 else (table.groups[0], None)
    orientation_cov = position_cov = None
    if table.n_cols == 20 and covariances:
        orientation_cov, position_cov = (tri[:, _SYMMETRIC] for tri in table.groups[2:])
    return checked_trajectory(positions, quats, table.stamps_ns, path, table.line_of, name,
                              as_stored=as_stored, duplicates=duplicates, position_cov=position_cov,
                              orientation_cov=orientation_cov)


def write_tum(path: str, traj: Trajectory) -> None:
    """Write ``stamp x y z qx qy qz qw`` with exact stamps and round-trip float precision."""
    stamps = traj.stamps_ns if traj.stamps_ns is not None else np.arange(len(traj), dtype=np.int64) * 10**9
    cols = [traj.positions] + ([traj.orientations_xyzw] if traj.orientations_xyzw is not None else [])
    atomic_write(path, format_rows(np.hstack(cols), stamps))
