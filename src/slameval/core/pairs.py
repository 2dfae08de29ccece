"""Pose pairs (i, j) a fixed delta apart: in frames, travelled metres, elapsed seconds or
accumulated rotation — the pairs the relative metrics measure.

Consecutive pairs form a chain from pose 0: j is the first pose after i whose accumulated
delta since i reaches D, and j starts the next pair (evo's rule). With ``all_pairs`` every
start pose gets the end pose whose delta is nearest to D, kept when within ``delta_tol * D``
(for rotation: every j whose direct angle to i is within that tolerance, as evo).
Everything is sorted-array work (cumulative sums, ``searchsorted``, pointer doubling); no
Python loop runs per pose or per pair.
"""

from __future__ import annotations

import numpy as np

from slameval.core.errors import SlamevalError
from slameval.core.rotations import relative_angle, step_angles
from slameval.core.trajectory import Trajectory

DELTA_UNITS = ("frames", "m", "s", "deg", "rad")


def chain(nxt: np.ndarray, start: int = 0) -> np.ndarray:
    """The nodes start, nxt[start], nxt[nxt[start]], ... below len(nxt), for an increasing
    successor map (nxt[i] > i; values >= len(nxt) end the chain). Pointer doubling:
    O(N log L) vectorised work for a chain of L nodes."""
    n = len(nxt)
    if start >= n:
        return np.zeros(0, dtype=np.int64)
    jump = np.minimum(np.asarray(nxt, dtype=np.int64), n)
    jump = np.append(jump, n)  # n is the absorbing end
    on = np.zeros(n + 1, dtype=bool)
    on[start] = True
    while True:
        nodes = np.flatnonzero(on)
        on[jump[nodes]] = True
        if jump[start] >= n:
            break
        jump = jump[jump]
    on[n] = False
    return np.flatnonzero(on).astype(np.int64)


def accumulated(traj: Trajectory, unit: str) -> np.ndarray:
    """Accumulated delta from pose 0 to each pose: index, path (m), time (s), angle (deg/rad)."""
    if unit == "frames":
        return np.arange(len(traj), dtype=np.float64)
    if unit == "m":
        return traj.distances()
    if unit == "s":
        s = traj.stamps_ns
        if s is None:
            raise SlamevalError("`delta_unit` s needs timestamps; these poses have none (KITTI?)")
        seconds: np.ndarray = (s - s[0]) / 1e9
        return seconds
    q = traj.require_orientations(f"`delta_unit` {unit}")
    step = step_angles(q)
    if unit == "deg":
        step = np.degrees(step)
    out = np.zeros(len(traj))
    np.cumsum(step, out=out[1:])
    return out


def consecutive_pairs(acc: np.ndarray, delta: float) -> tuple[np.ndarray, np.ndarray]:
    """Chain of pairs from pose 0: each j the first pose with acc[j] - acc[i] >= delta."""
    nxt = np.searchsorted(acc, acc + delta, side="left")
    nxt = np.maximum(nxt, np.arange(1, len(acc) + 1))
    ids = chain(nxt, 0)
    return ids[:-1], ids[1:]


def nearest_pairs(
    acc: np.ndarray, delta: float, tol: float, min_offset: int = 1, strict: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """For every i, the j >= i + min_offset whose acc[j] - acc[i] is nearest delta (the first
    such j on ties), kept when |acc[j] - acc[i] - delta| <= tol (< tol when ``strict``).

    evo's all-pairs rule is min_offset=1, inclusive; rpg's sub-trajectory rule is
    min_offset=0, strict."""
    n = len(acc)
    i = np.arange(n - min_offset)
    k = np.searchsorted(acc, acc[i] + delta, side="left")
    hi = np.clip(k, i + min_offset, n - 1)
    lo = np.clip(k - 1, i + min_offset, n - 1)
    lo = np.maximum(np.searchsorted(acc, acc[lo], side="left"), i + min_offset)  # first of a plateau
    d_hi = np.abs(acc[hi] - acc[i] - delta)
    d_lo = np.abs(acc[lo] - acc[i] - delta)
    j = np.where(d_lo <= d_hi, lo, hi)
    d = np.minimum(d_lo, d_hi)
    keep = d < tol if strict else d <= tol
    return i[keep], j[keep]


def angle_pairs(q: np.ndarray, delta_rad: float, tol_rad: float, block: int = 1024) -> tuple[np.ndarray, np.ndarray]:
    """Every (i, j > i) whose direct rotation angle is within delta +- tol (evo's all-pairs
    rule for angles). Necessarily quadratic in time; memory stays linear in the pairs found."""
    n = len(q)
    out_i: list[np.ndarray] = []
    out_j: list[np.ndarray] = []
    for start in range(0, n - 1, block):
        rows = np.arange(start, min(start + block, n - 1))
        for j0 in range(start + 1, n, block):
            cols = np.arange(j0, min(j0 + block, n))
            ang = relative_angle(q[rows][:, None, :], q[cols][None, :, :])
            hit = (ang >= delta_rad - tol_rad) & (ang <= delta_rad + tol_rad) & (cols[None, :] > rows[:, None])
            ii, jj = np.nonzero(hit)
            out_i.append(rows[ii])
            out_j.append(cols[jj])
    if not out_i:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    i, j = np.concatenate(out_i), np.concatenate(out_j)
    order = np.lexsort((j, i))
    return i[order], j[order]


def pairs_by_delta(
    traj: Trajectory, delta: float, unit: str = "frames", all_pairs: bool = False, delta_tol: float = 0.1
) -> tuple[np.ndarray, np.ndarray]:
    """Index arrays (i, j) of the pose pairs ``delta`` ``unit`` apart along ``traj`` (``delta``
    > 0 and ``unit`` one of DELTA_UNITS: the caller's options have checked them)."""
    n = len(traj)
    if unit == "frames":
        if delta != int(delta):
            raise SlamevalError(f"a `delta` in frames must be a whole number, got {delta}")
        d = int(delta)
        if all_pairs:
            i = np.arange(max(n - d, 0), dtype=np.int64)
            return i, i + d
        ids = np.arange(0, n, d, dtype=np.int64)
        return ids[:-1], ids[1:]
    if unit in ("deg", "rad"):
        limit = 180.0 if unit == "deg" else np.pi
        if delta > limit:
            raise SlamevalError(f"a rotation `delta` must be at most {limit:g} {unit}, got {delta}")
        if all_pairs:
            to_rad = np.radians if unit == "deg" else float
            return angle_pairs(traj.require_orientations(f"`delta_unit` {unit}"),
                               float(to_rad(delta)), float(to_rad(delta * delta_tol)))
    acc = accumulated(traj, unit)
    if all_pairs:
        return nearest_pairs(acc, delta, delta * delta_tol)
    return consecutive_pairs(acc, delta)
