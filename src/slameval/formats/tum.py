"""TUM RGB-D trajectory files: ``timestamp tx ty tz qx qy qz qw`` per line.

Timestamps in decimal seconds, ``#`` comments, spaces or commas. Rows of 4 numbers
(``timestamp tx ty tz``) give a position-only trajectory.
"""

from __future__ import annotations

import numpy as np

from slameval.core.trajectory import Trajectory
from slameval.formats.checks import checked_trajectory
from slameval.formats.text import Layouts, read_table
from slameval.formats.write import atomic_write, format_rows

# stamp, then positions 1-3 and the quaternion 4-7 (x y z w); 4 columns: positions only
TUM_LAYOUTS: Layouts = {8: ((1, 2, 3), (4, 5, 6, 7)), 4: ((1, 2, 3),)}


def read_tum(path: str, name: str = "", drop_duplicates: bool = False, as_stored: bool = False) -> Trajectory:
    table = read_table(path, TUM_LAYOUTS, stamp_column=True, what="TUM")
    positions, quats = table.groups if table.n_cols == 8 else (table.groups[0], None)
    return checked_trajectory(positions, quats, table.stamps_ns, path, table.line_of, name, drop_duplicates,
                              as_stored=as_stored)


def write_tum(path: str, traj: Trajectory) -> None:
    """Write ``stamp x y z qx qy qz qw`` with exact stamps and round-trip float precision."""
    stamps = traj.stamps_ns if traj.stamps_ns is not None else np.arange(len(traj), dtype=np.int64) * 10**9
    cols = [traj.positions] + ([traj.orientations_xyzw] if traj.orientations_xyzw is not None else [])
    atomic_write(path, format_rows(np.hstack(cols), stamps))
