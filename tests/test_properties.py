"""Exact properties: alignments recover known transforms, ATE is invariant to rigid motions,
association never pairs stamps farther apart than max-dt, chains and pairs follow their rules."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from slameval import SlamevalError, SyncOptions, Trajectory, ape
from slameval.core.alignment import align
from slameval.core.associate import associate_nearest, associate_one_to_one, synchronize
from slameval.core.pairs import chain, pairs_by_delta
from slameval.core.rotations import (
    axis_quat,
    matrix_to_quat,
    quat_angle,
    quat_conjugate,
    quat_multiply,
    quat_rotate,
    quat_to_matrix,
    relative_angle,
)
from slameval.synthetic import make_pair

seeds = st.integers(min_value=0, max_value=2**32 - 1)


def _rand_quat(rng, n=None):
    q = rng.normal(size=(4,) if n is None else (n, 4))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _moved(traj: Trajectory, r, t, s=1.0):
    rb = np.broadcast_to(r, (len(traj), 4))
    return Trajectory(s * quat_rotate(rb, traj.positions) + t, quat_multiply(rb, traj.orientations_xyzw),
                      traj.stamps_ns, traj.name)


def _cloud(rng, n=50):
    return Trajectory(rng.uniform(-20, 20, size=(n, 3)), _rand_quat(rng, n),
                      np.arange(n, dtype=np.int64) * 10**8)


@settings(max_examples=60, deadline=None)
@given(seeds, st.sampled_from(["se3", "sim3", "posyaw"]))
def test_alignment_recovers_a_known_transform(seed, method):
    rng = np.random.default_rng(seed)
    ref = _cloud(rng)
    r = axis_quat(2, rng.uniform(-np.pi, np.pi)) if method == "posyaw" else _rand_quat(rng)
    s = rng.uniform(0.2, 5.0) if method == "sim3" else 1.0
    t = rng.uniform(-100, 100, size=3)
    # est = T^-1 ref, so aligning est onto ref must find (s, R, t)
    r_inv = r * np.array([-1, -1, -1, 1])
    est = _moved(_moved(ref, np.array([0, 0, 0, 1.0]), -t), r_inv, np.zeros(3), 1.0 / s)
    a = align(method, ref, est)
    np.testing.assert_allclose(a.rotation, quat_to_matrix(r[None])[0], atol=1e-9)
    np.testing.assert_allclose(a.translation, t, atol=1e-9 * max(1.0, np.abs(t).max()))
    assert abs(a.scale - s) <= 1e-9 * s
    assert np.abs(a.apply(est).positions - ref.positions).max() < 1e-9 * 100


@settings(max_examples=40, deadline=None)
@given(seeds, st.sampled_from(["trans", "rot", "full"]))
def test_se3_ate_is_invariant_to_a_rigid_motion_of_the_estimate(seed, relation):
    rng = np.random.default_rng(seed)
    ref, est, _ = make_pair(300, seed=seed % 1000)
    moved = _moved(est, _rand_quat(rng), rng.uniform(-1e3, 1e3, size=3))
    a = ape(ref, est, relation=relation, align="se3").stats
    b = ape(ref, moved, relation=relation, align="se3").stats
    assert a.n == b.n
    np.testing.assert_allclose([b.rmse, b.max, b.min], [a.rmse, a.max, a.min], rtol=1e-7, atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(seeds, st.integers(1, 200), st.integers(1, 200), st.integers(0, 50_000_000),
       st.integers(-20_000_000, 20_000_000))
def test_association_never_exceeds_max_dt(seed, n_ref, n_est, max_dt, offset):
    rng = np.random.default_rng(seed)
    ref = np.sort(rng.integers(0, 10**9, size=n_ref)).astype(np.int64)
    est = np.sort(rng.integers(0, 10**9, size=n_est)).astype(np.int64)
    for f in (associate_nearest, associate_one_to_one):
        ri, ei = f(ref, est, max_dt, offset)
        assert len(ri) == len(ei)
        assert np.all(np.abs(est[ei] + offset - ref[ri]) <= max_dt)
    ri, ei = associate_one_to_one(ref, est, max_dt, offset)
    assert len(set(ri.tolist())) == len(ri) and len(set(ei.tolist())) == len(ei)


def test_nearest_matches_brute_force():
    rng = np.random.default_rng(1)
    ref = np.sort(rng.integers(0, 10**10, size=500)).astype(np.int64)
    est = np.sort(rng.integers(0, 10**10, size=120)).astype(np.int64)
    ri, ei = associate_nearest(ref, est, 10**7)
    d = np.abs(ref[None, :] - est[:, None])
    best = d.argmin(axis=1)
    ok = d[np.arange(len(est)), best] <= 10**7
    assert ei.tolist() == np.flatnonzero(ok).tolist() and ri.tolist() == best[ok].tolist()


def test_one_to_one_greedy_matches_brute_force():
    rng = np.random.default_rng(2)
    ref = np.sort(rng.integers(0, 10**9, size=300)).astype(np.int64)
    est = np.sort(rng.integers(0, 10**9, size=300)).astype(np.int64)
    max_dt = 4 * 10**6
    cand = sorted((abs(int(a) - int(b)), i, j) for i, a in enumerate(ref) for j, b in enumerate(est)
                  if abs(int(a) - int(b)) < max_dt)
    used_i, used_j, pairs = set(), set(), []
    for _, i, j in cand:
        if i not in used_i and j not in used_j:
            used_i.add(i), used_j.add(j), pairs.append((i, j))
    ri, ei = associate_one_to_one(ref, est, max_dt)
    assert sorted(pairs) == list(zip(ri.tolist(), ei.tolist()))


def test_zero_matches_explains_the_likely_cause():
    a = Trajectory(np.zeros((3, 3)), None, np.array([1, 2, 3], dtype=np.int64) * 10**9)
    ns_like = Trajectory(np.zeros((3, 3)), None, np.array([1, 2, 3], dtype=np.int64) * 10**18)
    with pytest.raises(SlamevalError, match="nanoseconds"):
        synchronize(a, ns_like)
    later = Trajectory(np.zeros((3, 3)), None, np.array([100, 101, 102], dtype=np.int64) * 10**9)
    with pytest.raises(SlamevalError, match="do not overlap"):
        synchronize(a, later)


def test_kitti_index_matching_needs_equal_lengths():
    a = Trajectory(np.zeros((3, 3)))
    with pytest.raises(SlamevalError, match=r"3 \(reference\) and 2 \(estimate\)"):
        synchronize(a, Trajectory(np.zeros((2, 3))))


def test_interpolation_is_exact_on_a_linear_motion():
    stamps = np.arange(0, 10**10, 10**7, dtype=np.int64)
    ref = Trajectory(np.stack([stamps / 1e9, 2 * stamps / 1e9, np.zeros(len(stamps))], 1),
                     np.tile([0, 0, 0, 1.0], (len(stamps), 1)), stamps)
    est_stamps = np.arange(5 * 10**6, 9 * 10**9, 5 * 10**7 + 3, dtype=np.int64)
    est = Trajectory(np.stack([est_stamps / 1e9, 2 * est_stamps / 1e9, np.zeros(len(est_stamps))], 1),
                     np.tile([0, 0, 0, 1.0], (len(est_stamps), 1)), est_stamps)
    r, e, info = synchronize(ref, est, SyncOptions(method="interpolate"))
    assert info.n_matched == len(est_stamps)
    assert np.abs(r.positions - e.positions).max() < 1e-9


def test_chain_by_pointer_doubling():
    rng = np.random.default_rng(3)
    for _ in range(50):
        n = int(rng.integers(1, 300))
        nxt = np.arange(n) + rng.integers(1, 6, size=n)
        expect, k = [], 0
        while k < n:
            expect.append(k)
            k = nxt[k]
        assert chain(nxt).tolist() == expect


def test_consecutive_metre_pairs_follow_the_running_sum_rule():
    ref, est, _ = make_pair(400, seed=4)
    i, j = pairs_by_delta(est, 1.0, "m")
    steps = est.step_lengths()
    expect = [0]
    acc = 0.0
    for m in range(1, len(est)):
        acc += steps[m - 1]
        if acc >= 1.0:
            expect.append(m)
            acc = 0.0
    assert i.tolist() == expect[:-1] and j.tolist() == expect[1:]


def test_frame_pairs():
    t = Trajectory(np.zeros((10, 3)), np.tile([0, 0, 0, 1.0], (10, 1)))
    assert pairs_by_delta(t, 3, "frames")[1].tolist() == [3, 6, 9]
    assert pairs_by_delta(t, 3, "frames", all_pairs=True)[0].tolist() == list(range(7))


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000))
def test_relative_angle_is_the_composed_angle_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(500, 4))
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b = a + rng.normal(size=(500, 4)) * 10.0 ** rng.uniform(-12, 0.5, (500, 1))  # near 0 ...
    b[::7] *= -1.0  # ... and the same rotations as -q
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    composed = quat_angle(quat_multiply(quat_conjugate(a), b))
    assert np.array_equal(relative_angle(a, b).view(np.uint64), composed.view(np.uint64))
    blocks = relative_angle(a[:20, None, :], b[None, :30, :])  # broadcast, as the all-pairs rule uses it
    assert blocks.shape == (20, 30)
    assert np.array_equal(blocks, quat_angle(quat_multiply(quat_conjugate(a[:20, None, :]), b[None, :30, :])))


def test_matrix_quaternion_round_trip():
    rng = np.random.default_rng(5)
    q = _rand_quat(rng, 1000)
    q = np.where(q[:, 3:] < 0, -q, q)
    np.testing.assert_allclose(matrix_to_quat(quat_to_matrix(q)), q, atol=1e-12)


def test_interpolation_does_not_bridge_long_gaps():
    stamps = np.concatenate([np.arange(0, 10**9, 10**7), np.arange(3 * 10**9, 4 * 10**9, 10**7)]).astype(np.int64)
    ref = Trajectory(np.stack([stamps / 1e9] * 3, 1), np.tile([0, 0, 0, 1.0], (len(stamps), 1)), stamps)
    est_stamps = np.arange(5 * 10**6, 4 * 10**9, 10**8, dtype=np.int64)
    est = Trajectory(np.stack([est_stamps / 1e9] * 3, 1), np.tile([0, 0, 0, 1.0], (len(est_stamps), 1)),
                     est_stamps)
    _, e_all, _ = synchronize(ref, est, SyncOptions(method="interpolate", max_dt=5.0))
    r, e, _ = synchronize(ref, est, SyncOptions(method="interpolate", max_dt=5.0, max_gap=0.5))
    inside_gap = (est_stamps > 10**9) & (est_stamps < 3 * 10**9)
    assert len(e_all) == len(est_stamps) and len(e) == len(est_stamps) - inside_gap.sum()
    assert np.abs(r.positions - e.positions).max() < 1e-9


def test_time_window_and_offset():
    ref, est, truth = make_pair(400, seed=9)
    full = ape(ref, est, align="se3")
    t0 = ref.stamps_ns[0] / 1e9
    win = ape(ref, est, align="se3", sync=SyncOptions(t_start=t0 + 5, t_end=t0 + 10))
    assert 0 < win.sync.n_matched < full.sync.n_matched
    assert np.all(win.ref.stamps_ns >= (t0 + 5) * 1e9 - 1) and np.all(win.ref.stamps_ns <= (t0 + 10) * 1e9 + 1)
    # the synthetic estimate is stamped late by truth.time_offset_s: the offset takes it back
    fixed = ape(ref, est, sync=SyncOptions(offset=-truth.time_offset_s, max_dt=1e-6), align="se3")
    assert fixed.sync.n_matched == len(est) and fixed.sync.dt_max < 1e-6


def test_alignment_needs_enough_distinct_poses():
    t = Trajectory(np.zeros((5, 3)), np.tile([0, 0, 0, 1.0], (5, 1)), np.arange(5, dtype=np.int64))
    with pytest.raises(SlamevalError, match="all 5 estimate positions are equal"):
        align("se3", t, t)
    with pytest.raises(SlamevalError, match="at least 3"):
        align("sim3", t.subset(slice(0, 2)), t.subset(slice(0, 2)))
    line = Trajectory(np.outer(np.arange(5.0), [1, 0, 0]), None, np.arange(5, dtype=np.int64))
    degenerate = align("se3", line, line).warnings  # a result warning now, not a Python warning
    assert [w.code for w in degenerate] == ["alignment_degenerate"] and "on a line" in degenerate[0].message


@given(st.lists(st.floats(min_value=-1e6, max_value=1e6, allow_nan=False), min_size=1, max_size=60))
def test_median_equals_numpy(values):
    from slameval.core.stats import median

    assert median(np.array(values)) == float(np.median(np.array(values)))


def test_rmse_is_evos_formula_whatever_the_blas_threads():
    import os
    import subprocess
    import sys

    code = ("import numpy as np; from slameval.core.stats import error_stats\n"
            "e = np.random.default_rng(3).random(600_000)\n"
            "s = error_stats(e); assert s.rmse == float(np.sqrt(np.mean(np.power(e, 2)))), s.rmse\n"
            "print(s.rmse.hex(), s.sse.hex())")
    out = set()
    for threads in ("1", "2"):
        env = dict(os.environ, OPENBLAS_NUM_THREADS=threads)
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
        assert r.returncode == 0, r.stderr
        out.add(r.stdout)
    assert len(out) == 1


def test_all_pairs_by_angle_match_the_direct_rule():
    from slameval.core.pairs import angle_pairs
    from slameval.core.rotations import quat_angle, quat_conjugate

    rng = np.random.default_rng(7)
    q = _rand_quat(rng, 300)
    i, j = angle_pairs(q, np.radians(90.0), np.radians(9.0), block=64)  # blocks smaller than N
    ang = quat_angle(quat_multiply(quat_conjugate(q)[:, None, :], q[None, :, :]))
    ii, jj = np.nonzero((ang >= np.radians(81.0)) & (ang <= np.radians(99.0)) & np.triu(np.ones_like(ang, bool), 1))
    assert len(i) > 100 and i.tolist() == ii.tolist() and j.tolist() == jj.tolist()


@settings(max_examples=40, deadline=None)
@given(seeds)
def test_quaternion_and_matrix_paths_give_the_same_errors(seed):
    """ape rot and rpe trans/rot on quaternions equal the same errors composed on matrices
    (the path taken when a trajectory keeps stored matrices), angles near 0 and pi included."""
    from slameval.metrics.absolute import pose_errors
    from slameval.metrics.relative import pair_errors

    rng = np.random.default_rng(seed)
    n = 200
    ref = _cloud(rng, n)
    q_est = quat_multiply(ref.orientations_xyzw, _rand_quat(rng, n) * np.array([1e-3, 1e-3, 1e-3, 1.0]))
    q_est = q_est / np.linalg.norm(q_est, axis=1, keepdims=True)
    q_est[:20] = ref.orientations_xyzw[:20]  # zero error
    q_est[20:40] = quat_multiply(ref.orientations_xyzw[20:40], np.array([1.0, 0, 0, 1e-9]))  # ~pi
    est = Trajectory(ref.positions + rng.normal(scale=0.1, size=(n, 3)), q_est, ref.stamps_ns)

    def stored(t):
        return Trajectory(t.positions, t.orientations_xyzw, t.stamps_ns,
                          rotation_matrices=quat_to_matrix(t.orientations_xyzw))

    np.testing.assert_allclose(pose_errors(ref, est, "rot"), pose_errors(stored(ref), stored(est), "rot"),
                               rtol=1e-9, atol=1e-9)
    i = rng.integers(0, n, 300)
    j = rng.integers(0, n, 300)
    for relation in ("trans", "rot"):
        np.testing.assert_allclose(pair_errors(ref, est, i, j, relation),
                                   pair_errors(stored(ref), stored(est), i, j, relation), rtol=1e-9, atol=1e-9)
