"""Issue 12, point 5: how much of the reference the matched estimate covers."""

from __future__ import annotations

import json
import re
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from slameval import SyncOptions, Trajectory, ape, rpe
from slameval.cli import main
from slameval.core.associate import synchronize
from slameval.core.coverage import measure_coverage, trajectory_coverage
from slameval.core.errors import SlamevalError
from slameval.formats import read_trajectory
from slameval.synthetic import make_pair


def _straight(n, rate_hz, start_s=100.0, speed=1.0):
    """n poses at ``rate_hz`` moving at ``speed`` m/s along x."""
    t = start_s + np.arange(n) / rate_hz
    return Trajectory(np.outer(speed * (t - start_s), [1.0, 0.0, 0.0]), np.tile([0, 0, 0, 1.0], (n, 1)),
                      np.round(t * 1e9).astype(np.int64))


def _without(traj, lo_s, hi_s):
    rel = (traj.stamps_ns - traj.stamps_ns[0]) / 1e9
    return traj.subset(~((rel > lo_s) & (rel < hi_s)))


def test_a_dropout_is_a_gap_and_the_fractions_are_exact():
    ref = _straight(6001, 100.0)  # 60 s, 60 m
    est = _without(_straight(1201, 20.0), 20.0, 30.0)  # tracking lost from 20 to 30 s
    c = ape(ref, est, align="se3").coverage
    assert c.n_ref == 6001 and c.n_est == len(est) == c.n_matched
    assert c.gaps == ((20.0, 30.0),)
    assert c.ref_time_fraction == pytest.approx(50.0 / 60.0, abs=1e-9)
    assert c.ref_path_fraction == pytest.approx(50.0 / 60.0, abs=1e-9)
    assert c.break_limit == 1.0  # max(10 x 0.05 s, 1 s)
    assert c.to_dict()["gaps"] == [{"start_s": 20.0, "end_s": 30.0}]


def test_a_late_start_and_an_early_end_are_gaps():
    ref = _straight(6001, 100.0)
    est = _straight(1201, 20.0).subset(slice(100, 1101))  # 5 .. 55 s
    c = ape(ref, est, align="se3").coverage
    assert c.gaps == ((0.0, 5.0), (55.0, 60.0))
    assert c.ref_time_fraction == pytest.approx(50 / 60)


def test_path_fraction_follows_the_distance_not_the_time():
    t = 100.0 + np.arange(6001) / 100.0
    x = np.where(t - 100 < 30, 0.1 * (t - 100), 3.0 + 1.9 * (t - 130))  # slow first half, fast second half
    ref = Trajectory(np.outer(x, [1.0, 0, 0]), np.tile([0, 0, 0, 1.0], (6001, 1)), np.round(t * 1e9).astype(np.int64))
    est = ref.subset(np.arange(0, 3001, 5))  # only the slow first half
    c = ape(ref, est, align="se3").coverage
    assert c.ref_time_fraction == pytest.approx(0.5, abs=1e-9)
    assert c.ref_path_fraction == pytest.approx(3.0 / 60.0, abs=1e-9)


def test_sparse_keyframes_are_not_gaps():
    ref = _straight(6001, 100.0)
    kf = _straight(61, 1.0)  # a keyframe a second: the break limit is 10 s
    c = ape(ref, kf, align="se3").coverage
    assert c.gaps == () and c.ref_time_fraction == pytest.approx(1.0) and c.break_limit == pytest.approx(10.0)


def test_lone_matched_poses_cover_no_time():
    ref = _straight(6001, 100.0)
    est = _straight(1201, 20.0)
    keep = np.ones(len(est), bool)
    keep[200:1000] = False  # from 9.95 s to 50 s
    keep[600] = True  # but one pose at 30 s: it covers no time, and no gap holds it
    c = ape(ref, est.subset(keep), align="se3").coverage
    assert c.gaps == ((9.95, 30.0), (30.0, 50.0)) and c.ref_time_fraction == pytest.approx((9.95 + 10.0) / 60)


def test_the_crop_is_the_reference_span():
    ref = _straight(6001, 100.0)
    est = _straight(1201, 20.0)
    c = ape(ref, est, align="se3", sync=SyncOptions(t_start=110.0, t_end=130.0)).coverage
    assert c.n_ref == 2001 and c.ref_time_fraction == pytest.approx(1.0) and c.gaps == ()


def test_index_matched_files_are_covered_by_index(synthetic):
    ref, est = read_trajectory(synthetic("kitti_groundtruth.txt")), read_trajectory(synthetic("kitti_estimate.txt"))
    d = ape(ref, est, align="se3").coverage.to_dict()
    assert d["basis"] == "index" and d["ref_time_fraction"] == 1.0 and d["ref_path_fraction"] == 1.0
    assert d["n_ref"] == d["n_est"] == d["n_matched"] == 260 and d["gaps"] == []


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 400), st.floats(0.05, 20.0))
def test_coverage_is_a_fraction_and_gaps_hold_no_estimate_pose(seed, n, limit_s):
    rng = np.random.default_rng(seed)
    ref_s = np.cumsum(rng.uniform(0.001, 0.2, size=500))
    dist = np.concatenate([[0.0], np.cumsum(rng.uniform(0, 1, size=499))])
    est_s = np.sort(rng.uniform(ref_s[0] - 5, ref_s[-1] + 5, size=n))
    c = measure_coverage(ref_s, dist, est_s, 0, float(ref_s[0]), min_break=limit_s)
    assert 0.0 <= c.ref_time_fraction <= 1.0 + 1e-12 and 0.0 <= c.ref_path_fraction <= 1.0
    for a, b in c.gaps:
        assert b - a > c.break_limit
        inside = (est_s - ref_s[0] > a) & (est_s - ref_s[0] < b)
        assert not inside.any()
    covered = c.ref_time_fraction * (ref_s[-1] - ref_s[0])
    uncovered = sum(b - a for a, b in c.gaps)
    assert covered + uncovered <= (ref_s[-1] - ref_s[0]) * (1 + 1e-9)


def test_missed_pairs_are_counted_apart_from_tracking_loss():
    """A 6 Hz estimate against a 16.7 Hz reference with jittered stamps (as ROS_example's S-PTAM):
    within 10 ms most poses find no pair, but the estimate never stops: no gap, 100 % tracked,
    the unpaired poses counted and warned about; interpolation pairs them all."""
    rng = np.random.default_rng(0)
    ref = _straight(1001, 1 / 0.06)  # 60 s
    t = 100.0 + (np.arange(360) + 0.5) / 6.0 + rng.uniform(-0.03, 0.03, size=360)
    est = Trajectory(np.outer(t - 100.0, [1.0, 0.0, 0.0]), np.tile([0, 0, 0, 1.0], (360, 1)),
                     np.round(t * 1e9).astype(np.int64))
    res = ape(ref, est)  # not aligned: a straight line leaves a rotation undetermined
    c = res.coverage
    paired = res.sync.n_est_paired
    assert c.gaps == () and c.ref_time_fraction > 0.99 and c.unmatched_est == 360 - paired and paired < 0.5 * 360
    (w,) = [w for w in res.warnings if w.code == "association_misses"]
    assert w.numbers == {"unmatched_est": 360 - paired, "n_est": 360, "in_reference_gaps": 0, "method": "nearest",
                         "max_dt": 0.01}
    assert w.message == (f"{360 - paired} of the 360 estimate poses ({100 * (360 - paired) / 360:.0f} %) inside the "
                         "reference's span are in no pair, which is not tracking loss: they have no reference pose "
                         "within max-dt 0.01 s: to pair them, give a larger --max-dt, or --sync interpolate")
    inter = ape(ref, est, sync=SyncOptions(method="interpolate"))
    assert inter.sync.n_matched == 360 and inter.coverage.unmatched_est == 0 and inter.warnings == ()
    # at 10 % of the estimate the warning comes, below it not
    few = ape(ref, est, sync=SyncOptions(max_dt=0.029))
    assert (few.coverage.unmatched_est >= 36) == ("association_misses" in {w.code for w in few.warnings})


def test_a_denser_estimate_has_no_unmatched_count_and_offsets_and_crops_count_right():
    ref = _straight(601, 10.0)  # 60 s at 10 Hz
    est = _straight(6001, 100.0)
    c = ape(ref, est, align="se3").coverage
    assert c.unmatched_est is None  # the denser estimate's poses are left unpaired by design
    sparse = _straight(121, 2.0)
    shifted = Trajectory(sparse.positions, sparse.orientations_xyzw, sparse.stamps_ns + 20 * 10**9)  # 20 s late
    res = ape(ref, shifted, align="se3", sync=SyncOptions(offset=-20.0))
    assert res.sync.n_matched == 121 and res.coverage.unmatched_est == 0
    cut = ape(ref, sparse, align="se3", sync=SyncOptions(t_start=110.0, t_end=130.0))
    assert cut.sync.n_est_inside == 41 and cut.coverage.unmatched_est == 0 and cut.coverage.n_est == 41


def test_interpolation_pairs_within_three_reference_periods_whatever_max_dt():
    ref = _straight(601, 10.0)  # a 10 Hz reference, 60 s
    keep = np.ones(601, dtype=bool)
    keep[200:203] = False  # 0.4 s between 19.9 and 20.3 s: 4 periods
    keep[400:402] = False  # 0.3 s between 39.9 and 40.2 s: 3 periods
    ref = ref.subset(keep)
    t = 100.0 + 0.025 + 0.2 * np.arange(299)  # a 5 Hz estimate, 25 ms off every reference pose
    est = Trajectory(np.outer(t - 100.0, [1.0, 0.0, 0.0]), np.tile([0, 0, 0, 1.0], (len(t), 1)),
                     np.round(t * 1e9).astype(np.int64))
    with pytest.raises(SlamevalError, match="no pose pairs within `max_dt` 0.01 s"):
        synchronize(ref, est, SyncOptions(max_dt=0.01))  # nearest within 10 ms pairs nothing
    r, e, info = synchronize(ref, est, SyncOptions(method="interpolate", max_dt=0.01))
    rel = e.stamps_ns / 1e9 - 100.0
    assert info.n_matched == len(t) - 2 and not ((rel > 19.9) & (rel < 20.3)).any()  # 20.025, 20.225 s: 4 periods
    assert ((rel > 39.9) & (rel < 40.2)).sum() == 1  # 40.025 s, 3 periods between its poses: paired
    np.testing.assert_allclose(r.positions[:, 0], (e.stamps_ns / 1e9) - 100.0, atol=1e-9)  # linear in x
    # --max-gap S: exactly the poses whose two reference poses are at most S apart
    _, e2, _ = synchronize(ref, est, SyncOptions(method="interpolate", max_gap=0.2))
    rel2 = (e2.stamps_ns / 1e9) - 100.0
    assert not (((rel2 > 19.9) & (rel2 < 20.3)) | ((rel2 > 39.9) & (rel2 < 40.2))).any()


def test_interpolation_of_a_single_pose_is_an_error_not_a_crash():
    ref, est = _straight(1, 10.0), _straight(10, 10.0)
    with pytest.raises(SlamevalError, match="cannot interpolate .*: it has 1 pose"):
        synchronize(ref, est, SyncOptions(method="interpolate", max_dt=1.0))


def test_real_runs_coverage(real):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gt, kf = read_trajectory(real("freiburg1_xyz-groundtruth.txt")), read_trajectory(
            real("freiburg1_xyz-ORB_kf_mono.txt"))
        slam = read_trajectory(real("freiburg1_xyz-rgbdslam.txt"))
    c_kf, c_slam = ape(gt, kf, align="sim3").coverage, ape(gt, slam, align="se3").coverage
    assert c_kf.n_matched == 32 and c_slam.n_matched == 785
    # the keyframes start 11 s in: half the run; the RGBD-SLAM estimate misses its first 3.5 s
    assert c_kf.ref_time_fraction == pytest.approx(0.517, abs=0.002) and c_kf.gaps[0][0] == 0.0
    assert c_slam.ref_time_fraction == pytest.approx(0.883, abs=0.002) and len(c_slam.gaps) == 1


def test_results_carry_coverage_and_warnings_in_json_and_values(synthetic, capsys):
    gt, est = synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt")
    for command in (["ape", "--align", "se3"], ["rpe"]):
        assert main([command[0], gt, est, *command[1:], "--json", "-q"]) == 0
        out = json.loads(capsys.readouterr().out)
        assert out["warnings"] == []
        assert set(out["coverage"]) >= {"n_ref", "n_est", "n_matched", "ref_time_fraction", "ref_path_fraction", "gaps"}
        assert out["coverage"]["n_matched"] == out["sync"]["n_matched"]
    ref, e = read_trajectory(gt), read_trajectory(est)
    for res in (ape(ref, e, align="se3"), rpe(ref, e)):
        v = res.values()
        assert v["coverage_pct"] == pytest.approx(100 * res.coverage.ref_time_fraction) and v["n_warnings"] == 0
    assert main(["ape", gt, est, "--align", "se3", "-q"]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith(est + ":"))
    assert re.search(r"; coverage \d+\.\d % of the reference's time, \d+ gaps?$", line)


def test_rpe_without_alignment_is_untouched(synthetic):
    ref, est = read_trajectory(synthetic("tum_groundtruth.txt")), read_trajectory(synthetic("tum_estimate.txt"))
    res = rpe(ref, est)
    _, _, info = synchronize(ref, est)
    assert res.alignment.method == "none" and res.alignment.window is None and res.warnings == ()
    assert res.coverage == trajectory_coverage(ref, est, info)


def test_demo_coverage():
    ref, est, _ = make_pair(2000, seed=0)
    c = ape(ref, est, align="se3").coverage
    assert c.gaps == () and c.ref_time_fraction > 0.99


@settings(max_examples=30, deadline=None, derandomize=True)
@given(steps=st.lists(st.sampled_from([0.0, 0.05, 0.1, 0.1, 0.2, 3.0]), min_size=0, max_size=40))
def test_the_median_period_is_the_median_of_the_positive_steps(steps):
    from slameval.core.timestamps import median_period

    stamps = 100.0 + np.concatenate([[0.0], np.cumsum(steps)])
    positive = np.diff(stamps)[np.diff(stamps) > 0]
    assert median_period(stamps) == (float(np.median(positive)) if positive.size else 0.0)
