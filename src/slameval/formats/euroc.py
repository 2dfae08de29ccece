"""EuRoC MAV CSV files: ``#timestamp [ns], p_RS_R_x, p_RS_R_y, p_RS_R_z, q_RS_w, q_RS_x,
q_RS_y, q_RS_z, ...`` (ground truth has velocities and biases after; estimates may stop at q).
The ground truth's velocity ``v_RS_R_x, _y, _z`` (m/s, world frame) is kept (17 columns).

Timestamps are integer nanoseconds, whatever their size (decimal seconds are accepted too);
the quaternion is stored w first.
"""

from __future__ import annotations

import numpy as np

from slameval.core.trajectory import Trajectory
from slameval.formats.output_paths import atomic_write, format_rows
from slameval.formats.text import Layouts, read_table
from slameval.formats.validation import checked_trajectory

EUROC_COLUMNS = (8, 11, 14, 17)
# positions 1-3, the quaternion stored w first (4-7) kept as x y z w; the ground truth's 17 columns:
# its velocity v_RS_R (8-10, m/s in the world frame) too; the other columns checked only
EUROC_LAYOUTS: Layouts = {n: ((1, 2, 3), (5, 6, 7, 4)) for n in EUROC_COLUMNS}
EUROC_LAYOUTS[17] = ((1, 2, 3), (5, 6, 7, 4), (8, 9, 10))


def read_euroc(path: str, name: str = "", as_stored: bool = False, *, duplicates: str = "keep") -> Trajectory:
    table = read_table(path, EUROC_LAYOUTS, stamp_column=True, what="EuRoC CSV", ns_digits=1)
    positions, quats, *velocities = table.groups
    return checked_trajectory(positions, quats, table.stamps_ns, path, table.line_of, name,
                              as_stored=as_stored, duplicates=duplicates,
                              velocities=velocities[0] if velocities else None)


def write_euroc(path: str, traj: Trajectory) -> None:
    """Write ``#timestamp [ns],p_x,p_y,p_z,q_w,q_x,q_y,q_z`` with integer-ns stamps."""
    q = traj.require_orientations("the EuRoC format")
    stamps = traj.stamps_ns if traj.stamps_ns is not None else np.arange(len(traj), dtype=np.int64)
    header = "#timestamp [ns],p_RS_R_x [m],p_RS_R_y [m],p_RS_R_z [m],q_RS_w [],q_RS_x [],q_RS_y [],q_RS_z []\n"
    body = format_rows(np.hstack([traj.positions, q[:, [3, 0, 1, 2]]]), stamps, ns_integer=True, sep=",")
    atomic_write(path, header + body)
