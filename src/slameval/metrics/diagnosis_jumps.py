"""The jumps of the diagnosis (see :mod:`slameval.metrics.diagnosis` for the method): the
outstanding steps of a series (more than :data:`JUMP_MEDIANS` median steps and
:data:`JUMP_NEIGHBOURS` times the second largest step around), the level shifts that persist
on both sides, the rotation error searched the same way as rotation vectors (degrees), and each
event's :class:`~slameval.metrics.diagnosis_results.JumpEvent` (size, kind, where)."""

from __future__ import annotations

import numpy as np

from slameval.core.rotations import relative_angle, vector_norms
from slameval.core.stats import median
from slameval.core.timestamps import ns_to_float_seconds
from slameval.metrics.diagnosis_results import JumpEvent

JUMP_MEDIANS = 10.0  # a jump's step is more than this many median steps ...
JUMP_NEIGHBOURS = 2.5  # ... and this many times the second largest step within +-NEIGHBOUR_S
NEIGHBOUR_S = 1.0
NEIGHBOUR_MIN_STEPS = 10  # +-10 steps at least (and without stamps)
LEVEL_S = 0.5  # the levels before / after: medians over 0.5 s ...
LEVEL_POSES = (5, 50)  # ... of at least 5 and at most 50 poses (5 without stamps) ...
LEVEL_FAR = 4  # ... and over 4 times as long (2 s, 20 poses without stamps; at least as many poses)
NET_SHARE = 0.5  # |D| as a share of the event's largest departure
PERSIST = 0.35  # the level shift along D as a share of |D| ...
PERSIST_FAR = 0.25  # ... and the shift of the far levels (over which the error moves on its own)
MIN_SIDE = 3  # poses on either side of a jump; candidates closer than this make one event


def outstanding_steps(size: np.ndarray, allowed: np.ndarray, neighbours: int,
                      medians: float = JUMP_MEDIANS) -> list[tuple[int, int]]:
    """Events [(first step, last step)] among step sizes ``size`` (m,): the steps larger than
    ``medians`` times the median size (and than 1e-9) where ``allowed``, those fewer than
    MIN_SIDE steps apart as one event, kept when its largest step is at least JUMP_NEIGHBOURS
    times the second largest step within ``neighbours`` steps either side (the two steps next to
    the event left out) and MIN_SIDE poses lie on either side of it."""
    m = len(size)
    if m < 2 * MIN_SIDE:
        return []
    floor = max(medians * median(size), 1e-9)
    cand = np.flatnonzero((size > floor) & allowed)
    if not cand.size:
        return []
    breaks = np.flatnonzero(np.diff(cand) >= MIN_SIDE)
    first = np.concatenate([cand[:1], cand[breaks + 1]])
    last = np.concatenate([cand[breaks], cand[-1:]])
    # MIN_SIDE poses before (poses 0 .. first) and after (poses last + 1 .. m)
    inner = (first + 1 >= MIN_SIDE) & (m - last >= MIN_SIDE)
    first, last = first[inner], last[inner]
    if not first.size:
        return []
    # the largest step of each event (last + 1 < m: MIN_SIDE poses follow it)
    peak = np.maximum.reduceat(size, np.ravel(np.column_stack([first, last + 1])))[::2]
    # the neighbours: steps first - neighbours .. first - 2 and last + 2 .. last + neighbours
    offsets = np.arange(1, neighbours)
    left = first[:, None] - 1 - offsets[None, :]
    right = last[:, None] + 1 + offsets[None, :]
    idx = np.concatenate([left, right], axis=1)
    valid = (idx >= 0) & (idx < m)
    near = np.where(valid, size[np.clip(idx, 0, m - 1)], -np.inf)
    near.sort(axis=1)
    second = near[:, -2] if near.shape[1] >= 2 else np.full(len(first), -np.inf)
    second = np.where(np.isfinite(second), second, np.where(np.isfinite(near[:, -1]), near[:, -1], 0.0))
    keep = peak >= JUMP_NEIGHBOURS * second
    return [(int(a), int(b)) for a, b in zip(first[keep], last[keep])]


def _windowed_median(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The per-column median of x[lo_k:hi_k] for each k ((k, c); each window non-empty)."""
    width = int((hi - lo).max())
    idx = lo[:, None] + np.arange(width)[None, :]
    rows = np.where((idx < hi[:, None])[:, :, None], x[np.minimum(idx, len(x) - 1)], np.nan)
    out: np.ndarray = np.nanmedian(rows, axis=1)
    return out


def level_shifts(x: np.ndarray, allowed: np.ndarray, hole: np.ndarray, neighbours: int, level: int,
                 far: int) -> list[tuple[int, int]]:
    """The jumps of the error series ``x`` (n, c): :func:`outstanding_steps` of its steps that
    also change it for good (points (b), (c) and (e) of the module docstring); ``hole`` marks the
    steps over a stretch without pairs."""
    step = vector_norms(np.diff(x, axis=0))
    events = outstanding_steps(step, allowed, neighbours)
    if not events:
        return []
    first, last = np.array(events).T
    bounds = np.ravel(np.column_stack([first, last + 1]))  # last + 1 < len(step): MIN_SIDE poses follow
    if np.count_nonzero(hole) >= 3:
        # over a stretch without pairs the error moves unseen: such a step is a jump only when it is
        # among the two largest of them and JUMP_NEIGHBOURS times the third largest
        top = np.sort(step[hole])
        peak = np.maximum.reduceat(step, bounds)[::2]
        over_hole = np.logical_or.reduceat(hole, bounds)[::2]
        kept = ~over_hole | (peak >= max(top[-2], JUMP_NEIGHBOURS * top[-3]))
        first, last = first[kept], last[kept]
        if not first.size:
            return []
    n = len(x)
    prev_end = np.concatenate([[0], last[:-1] + 1])  # the first pose after the previous event
    next_start = np.concatenate([first[1:], [n - 1]])  # the last pose before the next event
    net = x[last + 1] - x[first]
    # each event's largest departure |x_j - x_first| over its poses first + 1 .. last + 1
    offsets = np.arange(int((last - first).max()) + 1)
    at = np.minimum(first[:, None] + 1 + offsets[None, :], (last + 1)[:, None])
    reach = vector_norms((x[at] - x[first][:, None, :]).reshape(-1, x.shape[1])).reshape(at.shape).max(axis=1)
    net_norm = vector_norms(net)
    unit = net / np.maximum(net_norm, 1e-300)[:, None]
    keep = net_norm >= NET_SHARE * reach
    for span, share in ((level, PERSIST), (far, PERSIST_FAR)):
        before = _windowed_median(x, np.maximum(prev_end, first - span + 1), first + 1)
        after = _windowed_median(x, last + 1, np.minimum(next_start, last + span) + 1)
        keep &= np.einsum("ij,ij->i", after - before, unit) >= share * net_norm
    # an excursion and its return (two events within the far window that undo each other) are none
    close = first[1:] - last[:-1] <= far
    undone = vector_norms(net[1:] + net[:-1]) < NET_SHARE * np.maximum(net_norm[1:], net_norm[:-1])
    back = np.flatnonzero(close & undone)
    keep[back] = keep[back + 1] = False
    return [(int(a), int(b)) for a, b in zip(first[keep], last[keep])]


def merge_events(a: list[tuple[int, int]], b: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """The events of ``a`` and ``b`` in order, those that overlap or lie within MIN_SIDE steps of
    each other as one."""
    out: list[tuple[int, int]] = []
    for first, last in sorted(a + b):
        if out and first - out[-1][1] < MIN_SIDE:
            out[-1] = (out[-1][0], max(out[-1][1], last))
        else:
            out.append((first, last))
    return out


def _mean_quat(q: np.ndarray) -> np.ndarray:
    """The normalised sum of quaternions of one hemisphere: their mean rotation when they are close."""
    m: np.ndarray = q.sum(axis=0)
    out: np.ndarray = m / np.linalg.norm(m)
    return out


def jump_event(first: int, last: int, e: np.ndarray, step: np.ndarray, step_median: float, norm: np.ndarray,
               rot_err: np.ndarray | None, stamps: np.ndarray | None, ref_stamps: np.ndarray | None,
               origin_ns: int | None, level: int) -> JumpEvent:
    """The JumpEvent of the error's steps first..last (step i goes from pose i to pose i + 1;
    ``step`` their lengths, ``step_median`` the median of them)."""
    n = len(e)
    before = slice(max(first - level + 1, 0), first + 1)
    after = slice(last + 1, min(last + 1 + level, n))
    net = e[last + 1] - e[first]
    size = float(np.sqrt(net @ net))
    before_m, after_m = float(norm[before].mean()), float(norm[after].mean())
    if before_m - after_m >= 0.5 * size:  # the error falls back by half the jump or more
        kind = "loop_closure"
    elif after_m - before_m >= 0.5 * size:  # it grows by as much
        kind = "tracking_failure"
    else:
        kind = "unknown"
    deg = None
    if rot_err is not None:
        q = rot_err[before.start:after.stop]
        q = np.where((q @ q[first - before.start])[:, None] < 0, -q, q)
        q_before = _mean_quat(q[:first + 1 - before.start])
        q_after = _mean_quat(q[last + 1 - before.start:])
        deg = float(np.degrees(relative_angle(q_before[None], q_after[None]))[0])
    index = first + int(np.argmax(step[first:last + 1])) + 1  # the pose after the event's largest step
    stamp = t = None
    if stamps is not None:
        stamp = float(ns_to_float_seconds(stamps[index:index + 1])[0])
    if ref_stamps is not None and origin_ns is not None:
        t = float(ref_stamps[index] - origin_ns) * 1e-9
    ratio = float(step[index - 1] / step_median)
    return JumpEvent(index, stamp, t, size, deg, kind, before_m, after_m, ratio)
