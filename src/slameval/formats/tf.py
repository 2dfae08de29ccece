"""TF trees without ROS: the pose of one frame in another, composed from /tf and /tf_static.

The transforms of a recording are gathered into :class:`TfTree`: each (parent, child) edge is
either static (one transform valid at all times, the last one published, as a TF buffer keeps
it) or dynamic (a time series). ``tree.trajectory(parent, child)`` walks the tree from
``parent`` up to the common ancestor and down to ``child`` and composes the edges at a common
set of times, vectorised over all poses:

- the times are the stamps of the dynamic edge of the chain with the most transforms (ties:
  the one nearest ``child``), so a chain with one moving edge reproduces its stamps exactly,
  without interpolation;
- every other dynamic edge is interpolated at those times as a TF buffer does (linear in
  translation, slerp in rotation between its two neighbouring stamps); times outside any
  dynamic edge's span are dropped, never extrapolated;
- a chain of static edges only gives one pose, stamped with the latest static stamp.

A pose maps child coordinates into parent coordinates: ``p_parent = R(q) p_child + t``.
Frame names are compared without a leading ``/`` (ROS 1 names such as ``/map`` are ``map``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slameval.core.errors import SlamevalError, warn
from slameval.core.rotations import interpolate_poses, quat_conjugate, quat_multiply, quat_normalize, quat_rotate


def frame_name(name: str) -> str:
    """A frame id as TF compares it: without a leading slash."""
    return name[1:] if name.startswith("/") else name


@dataclass(frozen=True)
class Edge:
    """One parent -> child transform: ``stamps_ns`` (M,) sorted unique, ``translations`` (M, 3),
    ``rotations_xyzw`` (M, 4) unit; ``messages`` (M,) the 1-based message number of each in its
    TF topic (for error locations); ``static`` edges have M = 1 and hold at every time."""

    parent: str
    child: str
    stamps_ns: np.ndarray
    translations: np.ndarray
    rotations_xyzw: np.ndarray
    messages: np.ndarray
    static: bool

    def __len__(self) -> int:
        return self.stamps_ns.shape[0]

    def at(self, t_ns: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(translations (K, 3), rotations (K, 4), valid (K,) mask) at the sorted times ``t_ns``:
        the exact transform on a stamp, interpolated between stamps, invalid outside."""
        k = t_ns.shape[0]
        if self.static:
            return (np.broadcast_to(self.translations[0], (k, 3)),
                    np.broadcast_to(self.rotations_xyzw[0], (k, 4)), np.ones(k, dtype=bool))
        s = self.stamps_ns
        hi = np.searchsorted(s, t_ns, side="left")
        exact = (hi < s.size) & (s[np.minimum(hi, s.size - 1)] == t_ns)
        valid = exact | ((hi > 0) & (hi < s.size))
        i1 = np.clip(hi, 0, s.size - 1)
        i0 = np.where(exact, i1, np.clip(hi - 1, 0, s.size - 1))
        span = (s[i1] - s[i0]).astype(np.float64)
        alpha = np.where(span > 0, (t_ns - s[i0]).astype(np.float64) / np.where(span > 0, span, 1.0), 0.0)
        trans, rot = interpolate_poses(self.translations, self.rotations_xyzw, i0, i1, alpha)
        assert rot is not None  # rotations given: rotations interpolated
        return trans, rot, valid


@dataclass(frozen=True)
class TfTree:
    """All edges of a recording, keyed by child frame (a TF tree gives each frame one parent);
    ``conflicts`` holds frames published with more than one parent."""

    edges: dict[str, Edge]
    conflicts: dict[str, tuple[str, ...]]
    path: str = ""
    names: tuple[str, ...] = ()

    @property
    def frames(self) -> list[str]:
        """Every frame named by a transform, sorted."""
        return sorted(set(self.names) | set(self.edges) | {e.parent for e in self.edges.values()})

    def chain(self, parent: str, child: str) -> list[tuple[Edge, bool]]:
        """The edges from ``parent`` to ``child``: (edge, inverted) pairs, applied left to right,
        so that T_parent_child = E_1^(+-1) E_2^(+-1) ... ."""
        parent, child = frame_name(parent), frame_name(child)
        known = set(self.frames)
        for f in (parent, child):
            if f not in known:
                raise SlamevalError(f"TF frame {f!r} is not in the tree; frames: {_listing(self.frames)}", self.path)
        up_p, up_c = self._ancestors(parent), self._ancestors(child)
        common = next((f for f in up_p if f in set(up_c)), None)
        if common is None:
            raise SlamevalError(
                f"TF frames {parent!r} and {child!r} are in different trees (roots {up_p[-1]!r} and "
                f"{up_c[-1]!r}): no transform connects them", self.path)
        ups = [(self.edges[f], True) for f in up_p[: up_p.index(common)]]
        downs = [(self.edges[f], False) for f in reversed(up_c[: up_c.index(common)])]
        return ups + downs

    def _ancestors(self, frame: str) -> list[str]:
        """``frame``, its parent, ... up to the root."""
        out = [frame]
        while out[-1] in self.edges:
            f = out[-1]
            if f in self.conflicts:
                raise SlamevalError(
                    f"TF frame {f!r} has more than one parent ({', '.join(self.conflicts[f])}): "
                    "the transforms do not form a tree", self.path)
            out.append(self.edges[f].parent)
            if out[-1] in out[:-1]:
                raise SlamevalError(f"TF frames form a loop: {' -> '.join(out)}", self.path)
        return out

    def trajectory(self, parent: str, child: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(stamps_ns (N,), positions (N, 3), quats_xyzw (N, 4), messages (N,)) of ``child``
        in ``parent``, composed along the tree; ``messages`` are the message numbers of the
        sampling edge."""
        chain = self.chain(parent, child)
        if not chain:
            raise SlamevalError(f"TF parent and child are the same frame {frame_name(parent)!r}", self.path)
        dynamic = [e for e, _ in chain if not e.static]
        if not dynamic:
            newest = max((e for e, _ in chain), key=lambda e: int(e.stamps_ns[0]))
            times, messages = newest.stamps_ns[:1].copy(), newest.messages[:1].copy()
        else:
            # densest dynamic edge; ties go to the one nearest the child (the last in the chain)
            sampler = max(reversed(dynamic), key=len)
            lo = max(int(e.stamps_ns[0]) for e in dynamic)
            hi = min(int(e.stamps_ns[-1]) for e in dynamic)
            if lo > hi:
                spans = "; ".join(f"{e.parent}->{e.child} {e.stamps_ns[0] / 1e9:.3f}..{e.stamps_ns[-1] / 1e9:.3f} s"
                                  for e in dynamic)
                raise SlamevalError(f"the TF transforms from {parent!r} to {child!r} never overlap in time ({spans})",
                                    self.path)
            keep = (sampler.stamps_ns >= lo) & (sampler.stamps_ns <= hi)
            times, messages = sampler.stamps_ns[keep], sampler.messages[keep]
        n = times.shape[0]
        pos = np.zeros((n, 3))
        rot = np.zeros((n, 4))
        rot[:, 3] = 1.0
        valid = np.ones(n, dtype=bool)
        for edge, inverted in chain:
            t, q, ok = edge.at(times)
            valid &= ok
            if inverted:  # (q, t)^-1 = (q*, -R(q*) t)
                q = quat_conjugate(np.asarray(q))
                t = -quat_rotate(q, np.asarray(t))
            pos = pos + quat_rotate(rot, np.asarray(t))
            rot = quat_multiply(rot, q)
        rot = quat_normalize(rot)
        return times[valid], pos[valid], rot[valid], messages[valid]


def build_tree(
    parents: list[str],
    children: list[str],
    stamps_ns: np.ndarray,
    values: np.ndarray,
    static: np.ndarray,
    messages: np.ndarray,
    path: str = "",
) -> TfTree:
    """A TfTree from flat columns, one row per transform: frame names, stamps (int64 ns),
    values (K, 7) = x y z qx qy qz qw, ``static`` (K,) bool (from /tf_static), ``messages``
    (K,) 1-based message numbers.

    Per edge: static transforms keep the last one published; dynamic ones are sorted by stamp
    and a repeated stamp keeps its first transform (as a TF buffer ignores repeated data; a warning
    when the repeated transform differs). An
    edge published on both topics is dynamic (its static transforms are ignored, with a
    warning)."""
    k = len(parents)
    edges: dict[str, Edge] = {}
    conflicts: dict[str, tuple[str, ...]] = {}
    if k == 0:
        return TfTree(edges, conflicts, path)
    par = np.array([frame_name(p) for p in parents], dtype=object)
    chi = np.array([frame_name(c) for c in children], dtype=object)
    names, inverse = np.unique(np.concatenate([par, chi]).astype(str), return_inverse=True)
    pid, cid = inverse[:k], inverse[k:]
    q = values[:, 3:7]
    norm = np.linalg.norm(q, axis=1)
    if (norm < 1e-6).any():
        row = int(np.argmax(norm < 1e-6))
        raise SlamevalError(f"TF transform {par[row]}->{chi[row]} has a zero quaternion: not a rotation",
                            path, int(messages[row]))
    off = np.abs(norm - 1.0) > 1e-3
    if off.any():
        row = int(np.argmax(off))
        warn(f"{int(off.sum())} TF quaternion(s) not of unit norm (first: {norm[row]:.6g}); normalised",
             path, int(messages[row]))
    values = np.concatenate([values[:, :3], q / norm[:, None]], axis=1)
    key = pid.astype(np.int64) * len(names) + cid
    static = np.asarray(static, dtype=bool)
    # a dynamic message for an edge makes the edge dynamic: drop its static rows
    dyn_keys = np.unique(key[~static])
    shadowed = static & np.isin(key, dyn_keys)
    if shadowed.any():
        row = int(np.argmax(shadowed))
        warn(f"TF edge {par[row]}->{chi[row]} is on both the static and the dynamic topic; "
             "its static transforms are ignored", path, int(messages[row]))
    use = ~shadowed
    order = np.lexsort((np.arange(k), stamps_ns, key))  # by edge, then stamp, then file order
    order = order[use[order]]
    key_s = key[order]
    bounds = np.flatnonzero(np.diff(key_s)) + 1
    repeated = 0
    for rows in np.split(order, bounds):
        i = int(rows[0])
        p, c = str(names[pid[i]]), str(names[cid[i]])
        if static[i]:
            last = rows[np.argmax(messages[rows])]  # the last one published
            rows = np.array([last])
        else:
            st = stamps_ns[rows]
            first = np.concatenate([[True], np.diff(st) != 0])
            if not first.all():  # a repeated stamp with another transform is worth a warning
                kept = rows[np.maximum.accumulate(np.where(first, np.arange(rows.size), 0))]
                repeated += int((values[rows[~first]] != values[kept[~first]]).any(axis=1).sum())
            rows = rows[first]
        edge = Edge(p, c, stamps_ns[rows].copy(), values[rows, :3].copy(), values[rows, 3:].copy(),
                    messages[rows].copy(), bool(static[i]))
        if c in edges:
            conflicts[c] = tuple(sorted(set(conflicts.get(c, (edges[c].parent,))) | {p}))
            if len(edge) <= len(edges[c]):
                continue
        edges[c] = edge
    if repeated:
        warn(f"{repeated} TF transform(s) repeat the stamp of the one before on the same edge with another "
             "value; the first of each stamp is kept", path)
    return TfTree(edges, conflicts, path, tuple(str(x) for x in names))


def _listing(names: list[str], limit: int = 40) -> str:
    shown = ", ".join(names[:limit])
    return shown + (f", ... ({len(names)} in all)" if len(names) > limit else "") if names else "(none)"
