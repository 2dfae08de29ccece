"""The public synthetic generator behaves as documented."""

from __future__ import annotations

import numpy as np

from slameval import SyncOptions, ape
from slameval.core.rotations import quat_to_matrix
from slameval.synthetic import make_pair


def test_rates_offset_and_world_frame_are_as_documented():
    ref, est, truth = make_pair(2000, seed=3)
    assert len(est) == 2000 and len(ref) == 10001
    assert set(np.diff(ref.stamps_ns).tolist()) == {10_000_000}
    assert set(np.diff(est.stamps_ns).tolist()) == {50_000_000}
    res = ape(ref, est, align="se3", sync=SyncOptions(offset=-truth.time_offset_s, max_dt=1e-6))
    assert res.sync.n_matched == 2000
    # the alignment undoes the random world transform (up to drift and noise)
    r_world = quat_to_matrix(truth.world_rotation_xyzw[None])[0]
    angle = np.degrees(np.arccos(np.clip((np.trace(res.alignment.rotation @ r_world) - 1) / 2, -1, 1)))
    assert angle < 1.0
    # the loop-closure jump shows as a step of the residual vector, of the jump's size
    t = (res.stamps_ns - res.stamps_ns[0]) / 1e9
    resid = res.est_aligned.positions - res.ref.positions
    before = resid[(t > truth.jump_time_s - 2) & (t < truth.jump_time_s)].mean(axis=0)
    after = resid[(t > truth.jump_time_s) & (t < truth.jump_time_s + 2)].mean(axis=0)
    assert abs(np.linalg.norm(after - before) - np.linalg.norm(truth.jump)) < 0.015
    assert 0.01 < res.stats.rmse < 0.5


def test_seeded_and_reproducible():
    a = make_pair(100, seed=1)[1]
    b = make_pair(100, seed=1)[1]
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.stamps_ns, b.stamps_ns)
