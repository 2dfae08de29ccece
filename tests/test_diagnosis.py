"""The ape diagnosis (drift, jumps, noise) and info's motion jumps (issue 13, points 1 and 4)."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from slameval import SyncOptions, Trajectory, ape, read_trajectory
from slameval.metrics.diagnosis import diagnose
from slameval.metrics.diagnosis_jumps import JUMP_MEDIANS
from slameval.metrics.diagnosis_options import MIN_PAIRS
from slameval.metrics.inspection import inspect_trajectory
from slameval.metrics.motion_jumps import motion_outliers
from slameval.synthetic import RUN_KINDS, make_pair, make_run

DOMINANT = {"drift": "drift", "jump": "jumps", "jumps": "jumps", "noise": "noise"}


def diagnosed(ref: Trajectory, est: Trajectory, align: str = "se3"):
    """The diagnosis ape gives (times from the reference's first stamp, the coverage's gaps)."""
    return ape(ref, est, align=align).diagnosis


def line_run(n: int = 1000, rate: float = 20.0, seed: int = 0):
    """A reference along a smooth curve and its stamps, for hand-made errors."""
    t = np.arange(n) / rate
    p = np.stack([np.cos(0.2 * t) * 5, np.sin(0.2 * t) * 5, 0.1 * t], axis=1)
    stamps = 1_000_000_000_000 + np.round(t * 1e9).astype(np.int64)
    return Trajectory(p, None, stamps, "ref"), t, np.random.default_rng(seed)


# ------------------------------------------------------------------------- acceptance on each kind


@pytest.mark.parametrize("kind", RUN_KINDS)
@pytest.mark.parametrize("seed", range(5))
def test_each_kind_is_recognised_and_its_jumps_found(kind, seed):
    ref, est, truth = make_run(kind, 2000, seed=seed)
    d = diagnosed(ref, est)
    assert d.dominant == DOMINANT[kind], d.line()
    found = np.array([j.stamp_s for j in d.jumps])
    assert len(found) == len(truth.jump_stamps_s), d.line()  # every one found, no extra
    for stamp, size in zip(truth.jump_stamps_s, truth.jump_sizes_m):
        k = int(np.argmin(np.abs(found - stamp)))
        assert abs(found[k] - stamp) <= 0.1
        # its size, up to the noise of the poses either side (3 mm per axis)
        assert d.jumps[k].size_m == pytest.approx(size, abs=0.03)
    assert sum(d.explained.to_dict().values()) == pytest.approx(1.0, abs=1e-9)


def test_white_noise_has_fewer_than_one_false_jump_per_10000_poses():
    for seed in range(2):
        ref, est, truth = make_run("noise", 50_000, seed=seed)
        d = diagnosed(ref, est)
        assert len(d.jumps) < 5, [j.to_dict() for j in d.jumps]
        assert d.dominant == "noise"
        # the error minus its 1 s moving mean keeps (1 - 1/21) of white noise's variance at 20 Hz
        assert d.noise.rms_m == pytest.approx(truth.noise_m * np.sqrt(3 * (1 - 1 / 21)), rel=0.02)


def test_make_run_is_reproducible_and_checks_its_kind():
    a, b = make_run("jumps", 300, seed=4), make_run("jumps", 300, seed=4)
    assert np.array_equal(a[1].positions, b[1].positions) and a[2].jump_stamps_s == b[2].jump_stamps_s
    assert len(a[2].jump_stamps_s) == 2 and a[2].kind == "jumps"
    with pytest.raises(ValueError, match="kind must be one of"):
        make_run("wobble")


# ------------------------------------------------------------------------- the numbers


def test_linear_drift_is_measured_exactly():
    """An error growing by 1 % of the distance: the segment drift is 1 % (each segment's end is
    the first pose past its length, so a little over), the trend is that line exactly."""
    ref, t, rng = line_run()
    dist = ref.distances()
    b = np.array([0.006, -0.008, 0.0])  # 1 % of distance
    est = ref.with_poses(ref.positions + dist[:, None] * b, None)
    d = diagnose(ref, est, align="none")
    assert d.drift.basis == "distance" and d.drift.trans_pct == pytest.approx(1.0, rel=0.01)
    assert d.drift.rot_deg_per_100m is None and d.drift.trans_m_per_s is None  # positions only
    assert d.drift.lengths == pytest.approx([f * dist[-1] for f in (0.1, 0.2, 0.3, 0.4, 0.5)])
    assert d.drift.trend.slope_m_per_m == pytest.approx(0.01, rel=1e-9)
    assert d.drift.trend.intercept_m == pytest.approx(0.0, abs=1e-12) and d.drift.trend.r2 == pytest.approx(1.0)
    assert not d.drift.trend.weak
    assert d.dominant == "drift" and d.jumps == () and d.explained.drift > 0.99
    # with orientations it is alignment-free: the estimate moved rigidly (turned by 0.3 rad about z
    # and shifted) has the same segment errors, and no rotation drift
    flat = np.tile([0.0, 0.0, 0.0, 1.0], (len(ref), 1))
    ref_q = ref.with_poses(ref.positions, flat)
    c, s_ = np.cos(0.3), np.sin(0.3)
    rot = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])
    turned = np.tile([0.0, 0.0, np.sin(0.15), np.cos(0.15)], (len(ref), 1))
    moved = ref.with_poses(est.positions @ rot.T + [5.0, -2.0, 1.0], turned)
    got = diagnose(ref_q, moved, align="none").drift
    assert got.trans_pct == pytest.approx(d.drift.trans_pct, rel=1e-9)
    assert got.rot_deg_per_100m == pytest.approx(0.0, abs=1e-6)


def test_kitti_lengths_and_the_drift_per_second():
    """Paths of 200 m or more take the KITTI lengths; a platform that barely moves (under 1 m) gets
    its drift per second, over 10-50 % of the duration."""
    n = 3000
    t = np.arange(n) / 10.0
    stamps = 10**12 + np.round(t * 1e9).astype(np.int64)
    road = Trajectory(np.stack([10.0 * t, np.zeros(n), np.zeros(n)], 1), None, stamps)  # 3 km at 10 m/s
    d = diagnose(road, road.with_poses(road.positions * 1.002, None), align="none")  # 0.2 % too long
    assert d.drift.lengths == (100.0, 200.0, 300.0, 400.0, 500.0, 600.0, 700.0, 800.0)
    assert d.drift.trans_pct == pytest.approx(0.2, rel=0.02)
    still = Trajectory(np.stack([0.001 * t, np.zeros(n), np.zeros(n)], 1), None, stamps)  # 0.3 m in 300 s
    creep = still.with_poses(still.positions + np.outer(t, [0.0, 0.002, 0.0]), None)  # 2 mm/s
    d = diagnose(still, creep, align="none")
    assert d.drift.basis == "time" and d.drift.trans_pct is None
    assert d.drift.trans_m_per_s == pytest.approx(0.002, rel=0.02)
    assert d.drift.lengths == pytest.approx([f * t[-1] for f in (0.1, 0.2, 0.3, 0.4, 0.5)])


def test_jump_kinds_and_sizes():
    ref, t, rng = line_run(1200)
    noise = rng.normal(scale=0.002, size=(len(t), 3))
    jump = np.array([0.0, 0.3, 0.4])  # 0.5 m
    step_up = ref.with_poses(ref.positions + noise + (t >= 30.0)[:, None] * jump, None)
    d = diagnose(ref, step_up, align="none")
    assert len(d.jumps) == 1
    j = d.jumps[0]
    assert j.stamp_s == pytest.approx(1000.0 + 30.0) and j.index == 600
    assert j.size_m == pytest.approx(0.5, abs=0.01) and j.kind == "tracking_failure" and j.size_deg is None
    assert j.step_ratio > JUMP_MEDIANS and d.dominant == "jumps"
    assert j.t_s == pytest.approx(30.0) and j.stamp_s == pytest.approx(1000.0 + 30.0)
    # drift building up, then corrected at once: a loop closure
    ramp = np.where(t < 40.0, 0.02 * t, 0.0)[:, None] * np.array([1.0, 0.0, 0.0])
    closed = ref.with_poses(ref.positions + noise + ramp, None)
    d = diagnose(ref, closed, align="none")
    assert [(j.kind, j.index) for j in d.jumps] == [("loop_closure", 800)]
    assert d.jumps[0].size_m == pytest.approx(0.8, abs=0.01)
    # one wrong pose and back is an outlier, not a jump; so are three
    for wrong in ([500], [500, 501, 502]):
        spike = noise.copy()
        spike[wrong] += [0.0, 0.0, 0.3]
        assert diagnose(ref, ref.with_poses(ref.positions + spike, None), align="none").jumps == ()
    # an excursion that comes back within 2 s is none either; one that stays 3 s is two jumps
    for back, found in ((2, 0), (20, 0), (60, 2)):
        bump = noise.copy()
        bump[500:500 + back] += [0.0, 0.0, 0.3]
        assert len(diagnose(ref, ref.with_poses(ref.positions + bump, None), align="none").jumps) == found


def test_a_large_smooth_error_is_drift_not_a_jump():
    ref, t, rng = line_run()
    big = 5.0 * np.sin(t / 10.0)[:, None] * np.array([1.0, 0.0, 0.0])  # metres of error, but smooth
    d = diagnose(ref, ref.with_poses(ref.positions + big + rng.normal(scale=0.001, size=big.shape), None),
                 align="none")
    assert d.jumps == () and d.dominant == "drift"


def test_sim3_scale_drift():
    ref, t, rng = line_run()
    half = t >= t[-1] / 2
    centre = ref.positions[half].mean(axis=0)
    est_p = ref.positions.copy()
    est_p[half] = centre + 1.1 * (ref.positions[half] - centre)  # the second half 10 % too large
    d = diagnose(ref, ref.with_poses(est_p, None), align="sim3")
    s = d.drift.scale_drift
    assert s is not None and s.n_windows == 19
    assert s.max == pytest.approx(1.0, abs=1e-9) and s.min == pytest.approx(1 / 1.1, abs=1e-9)
    assert s.range == pytest.approx(1 - 1 / 1.1, abs=1e-9)
    assert diagnose(ref, ref, align="se3").drift.scale_drift is None


def test_json_and_line():
    """The demo's pair (a 0.3 m jump at 2/3 of its 100 s, 0.5 % drift, 1 cm noise): the JSON's
    keys and the line's numbers, against the truth it was made with."""
    ref, est, truth = make_pair(2000, jump_m=0.3)
    d = diagnosed(ref, est)
    out = d.to_dict()
    assert set(out) == {"dominant", "drift", "jumps", "noise", "explained"}
    assert set(out["drift"]) == {"basis", "trans_pct", "slope_pct", "rot_deg_per_100m", "trans_m_per_s",
                                 "rot_deg_per_s", "lengths", "n_segments", "share", "trend", "scale_drift"}
    assert out["drift"]["slope_pct"] == out["drift"]["trans_pct"]  # the earlier key of the drift rate
    assert set(out["drift"]["trend"]) == {"intercept_m", "slope_m_per_m", "slope_pct", "r2", "weak"}
    assert set(out["jumps"][0]) == {"stamp_s", "t_s", "index", "size_m", "size_deg", "kind", "error_before_m",
                                    "error_after_m", "step_ratio"}
    assert set(out["noise"]) == {"rms_m", "share", "window_s", "window_m"}
    assert set(out["explained"]) == {"drift", "jumps", "noise"}
    json.dumps(out, allow_nan=False)
    (jump,) = d.jumps
    assert abs(jump.t_s - truth.jump_time_s) <= 0.05 and jump.size_m == pytest.approx(0.3, abs=0.03)
    assert jump.stamp_s == pytest.approx(1_700_000_000.0 + jump.t_s + truth.time_offset_s, abs=1e-6)
    # the drift is the KITTI devkit's segment error (its own float32 code, on the same segments: 10-50 %
    # of the path, every 2nd pose), the jump and the noise in it as in the devkit's
    from slameval.metrics.kitti import sequence_segments

    res = ape(ref, est, align="se3")
    seg = sequence_segments(res.ref, res.est_aligned, d.drift.lengths, step=2)
    assert abs(d.drift.n_segments - len(seg.t_err)) <= 1  # float32 distances may end one segment apart
    assert d.drift.trans_pct == pytest.approx(100 * float(np.mean(seg.t_err)), rel=1e-3)
    assert d.drift.rot_deg_per_100m == pytest.approx(float(np.degrees(np.mean(seg.r_err))) * 100, rel=1e-3)
    assert d.drift.lengths[0] == pytest.approx(0.1 * res.path_length, rel=1e-9)
    assert d.dominant == "jumps" and sum(out["explained"].values()) == pytest.approx(1.0, abs=1e-12)
    # the jump at 66.70 s (the truth: 200/3 s), the whole line as printed
    assert d.line() == ("diagnosis: 1 jump at 66.70 s (0.3 m, 0.19 deg, unknown) explains 63 % of the error variance; "
                        "drift 1.1 % of distance, 2.6 deg/100 m (segments 4.99-25 m) (35 %); noise 0.017 m RMS (2 %); "
                        "error trend +0.19 m per 100 m (R^2 0.32)")


def test_the_line_names_at_most_three_jumps_the_largest():
    ref, t, rng = line_run(2400)
    p = ref.positions + rng.normal(scale=0.002, size=ref.positions.shape)
    sizes = [0.2, 0.5, 0.3, 0.4, 0.6]
    for k, size in enumerate(sizes):
        p[300 + 400 * k:] += [0.0, size, 0.0]
    d = diagnose(ref, ref.with_poses(p, None), align="none")
    assert [j.index for j in d.jumps] == [300, 700, 1100, 1500, 1900]
    line = d.line()
    # the three largest (0.6, 0.5, 0.4 m) in time order, and how many more
    assert "5 jumps at 35.00 s (0.5 m, tracking failure), 75.00 s (0.4 m, tracking failure), 95.00 s (0.6 m, " in line
    assert "and 2 more" in line


def test_too_few_pairs_is_no_diagnosis_with_a_warning():
    ref, est, truth = make_pair(MIN_PAIRS - 1)
    res = ape(ref, est, align="se3")
    assert res.diagnosis is None and "diagnosis" in res.to_dict() and res.to_dict()["diagnosis"] is None
    (w,) = [w for w in res.warnings if w.code == "diagnosis_skipped"]
    assert w.numbers == {"n_pairs": MIN_PAIRS - 1, "min_pairs": MIN_PAIRS}
    enough = ape(*make_pair(MIN_PAIRS)[:2], align="se3")
    assert enough.diagnosis is not None and not [w for w in enough.warnings if w.code == "diagnosis_skipped"]
    assert "diagnosis_skipped" not in {w.code for w in ape(ref, est, align="se3", diagnosis=False).warnings}


def test_rotation_jumps_count_for_rot_and_full_only():
    ref, t, rng = line_run(1200)
    q = np.tile([0.0, 0.0, 0.0, 1.0], (len(t), 1))
    turn = np.where(t >= 30.0, 0.05, 0.0)  # 0.1 rad about z from 30 s on, the positions right
    q_est = np.stack([np.zeros_like(t), np.zeros_like(t), np.sin(turn), np.cos(turn)], axis=1)
    q_est = q_est + rng.normal(scale=1e-4, size=q_est.shape)
    q_est /= np.linalg.norm(q_est, axis=1, keepdims=True)
    noise = rng.normal(scale=0.002, size=ref.positions.shape)
    r, e = ref.with_poses(ref.positions, q), ref.with_poses(ref.positions + noise, q_est)
    assert diagnose(r, e, align="none").jumps == ()
    for relation in ("rot", "full"):
        (j,) = diagnose(r, e, align="none", relation=relation).jumps
        assert j.index == 600 and j.size_deg == pytest.approx(np.degrees(0.1), abs=0.05)


def test_motion_outliers_without_stamps():
    ref, t, rng = line_run(300)
    p = ref.positions + rng.normal(scale=0.001, size=ref.positions.shape)
    p[150:] += [0.2, 0.0, 0.0]
    found = motion_outliers(p, None)
    assert found.steps == (149,) and found.size_m[0] == pytest.approx(0.2, abs=0.01)
    smooth = motion_outliers(ref.positions + rng.normal(scale=0.001, size=ref.positions.shape), None)
    assert smooth.steps == ()


# ------------------------------------------------------------------------- info


def test_info_finds_the_demo_jump_and_not_a_smooth_path():
    ref, est, truth = make_pair(2000)
    r = inspect_trajectory(est)
    jump_stamp = 1_700_000_000.0 + truth.jump_time_s
    assert r.n_motion_jumps == 1 and not r.ok
    j = r.motion_jumps[0]
    assert abs(j.stamp_ns / 1e9 - jump_stamp) < 0.1 and j.size_m == pytest.approx(0.15, abs=0.02)
    d = r.to_dict()["checks"]["motion_jumps"]
    assert d["count"] == 1 and d["listed"][0]["stamp_s"] == j.stamp_ns / 1e9
    clean = inspect_trajectory(ref)
    assert clean.n_motion_jumps == 0 and clean.ok


def test_info_text_lists_motion_jumps(tmp_path, capsys):
    from slameval.cli import main
    from slameval.formats import write_trajectory

    ref, est, truth = make_pair(2000, jump_m=0.3, seed=1)
    path = tmp_path / "est.txt"
    write_trajectory(str(path), est, "tum")
    code = main(["info", str(path), "--strict"])
    out = capsys.readouterr().out
    assert code == 1 and "1 motion jump(s)" in out
    assert "pose #1334 at 66.65 s from the start, stamp 1700000066.704000000 s: 0.3" in out


# ------------------------------------------------------------------------- real runs

REAL_RUNS = {  # name: (reference, estimate, alignment); the reference read with the KITTI times where named
    "KITTI_00": ("KITTI_00_gt.txt", "KITTI_00_ORB.txt", "se3"),
    "KITTI_00_times": ("KITTI_00_gt.txt", "KITTI_00_ORB.txt", "se3"),
    "V102": ("V102_groundtruth.csv", "V102.txt", "se3"),
    "fr2_desk": ("fr2_desk_groundtruth.txt", "fr2_desk_ORB.txt", "se3"),
    "fr2_desk_kf": ("fr2_desk_groundtruth.txt", "fr2_desk_ORB_kf_mono.txt", "sim3"),
    "fr1_xyz": ("freiburg1_xyz-groundtruth.txt", "freiburg1_xyz-rgbdslam.txt", "se3"),
    "MH_04": ("rpg_MH_04/stamped_groundtruth.txt", "rpg_MH_04/stamped_traj_estimate0.txt", "se3"),
    "ROS_ORB": ("ROS_example.bag:groundtruth", "ROS_example.bag:ORB-SLAM", "se3"),
    "ROS_SPTAM": ("ROS_example.bag:groundtruth", "ROS_example.bag:S-PTAM", "se3"),
}


def _read_real(real, spec: str, times: bool) -> Trajectory:
    path, _, topic = spec.partition(":")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read_trajectory(real(path), topic=topic or None,
                               times=real("KITTI_00_gt_times.txt") if times else None)


@pytest.fixture(scope="module")
def real_runs(real):
    return {name: (_read_real(real, r, name.endswith("_times")), _read_real(real, e, name.endswith("_times")), a)
            for name, (r, e, a) in REAL_RUNS.items()}


def _error_steps(res) -> np.ndarray:
    return np.linalg.norm(np.diff(res.est_aligned.positions - res.ref.positions, axis=0), axis=1)


@pytest.mark.parametrize("name", list(REAL_RUNS))
def test_real_runs_invent_no_jumps_and_find_injected_ones(real_runs, name):
    """As it is, a run has no more jumps than its steps whose error changes by over 20 times the
    median step change (2 allowed where fewer); with two tracking failures injected (every later
    estimate pose shifted by 3 times the largest real step change) both are found within 0.1 s (1
    pose when index-matched). Four fixed draws a run, on paired estimate poses at least 2 s apart
    (two changes within 2 s that undo each other are an excursion, not two jumps)."""
    ref, est, align = real_runs[name]
    base = ape(ref, est, align=align)
    steps = _error_steps(base)
    allowed = max(2, int(np.sum(steps > 20 * np.median(steps))))
    assert len(base.diagnosis.jumps) <= allowed, [j.to_dict() for j in base.diagnosis.jumps]
    size = 3.0 * steps.max() / base.alignment.scale
    rng = np.random.default_rng(sum(map(ord, name)))
    matched = base.stamps_ns
    done = 0
    while done < 4:
        if matched is None:
            at = np.sort(rng.choice(np.arange(len(est) // 10, 9 * len(est) // 10), 2, replace=False))
            if at[1] - at[0] < 20:
                continue
        else:
            k = np.sort(rng.choice(np.arange(len(matched) // 10, 9 * len(matched) // 10), 2, replace=False))
            if matched[k[1]] - matched[k[0]] < 2e9:
                continue
            at = np.searchsorted(est.stamps_ns, matched[k])
        p = est.positions.copy()
        for i in at:
            v = rng.normal(size=3)
            p[i:] += size * v / np.linalg.norm(v)
        got = ape(ref, est.with_poses(p, est.orientations_xyzw, est.rotation_matrices), align=align).diagnosis
        for i in at:
            if matched is None:
                assert any(abs(j.index - i) <= 1 for j in got.jumps), (i, [j.index for j in got.jumps])
            else:
                t = est.stamps_ns[i] / 1e9
                assert any(abs(j.stamp_s - t) <= 0.1 for j in got.jumps), (t, [j.stamp_s for j in got.jumps])
        done += 1


def test_real_runs_drift_shares_and_kitti_devkit(real_runs, reference):
    devkit = reference("kitti_devkit")["cases"]["KITTI_00_gt__KITTI_00_ORB"]
    for name, (ref, est, align) in real_runs.items():
        d = ape(ref, est, align=align).diagnosis
        shares = d.explained.to_dict()
        assert all(0.0 <= v <= 1.0 for v in shares.values()) and sum(shares.values()) == pytest.approx(1.0, abs=1e-12)
        assert d.drift.basis == "distance" and d.drift.n_segments > 0 and d.drift.trans_pct > 0
        if name.startswith("KITTI"):
            # the devkit's own t_err / r_err on this run, within 25 % (measured: 0.703 % and 0.26 deg/100 m
            # against 0.700 % and 0.253)
            assert d.drift.trans_pct == pytest.approx(devkit["t_err_percent"], rel=0.25)
            assert d.drift.rot_deg_per_100m == pytest.approx(devkit["r_err_deg_per_100m"], rel=0.25)
            assert d.drift.lengths == (100.0, 200.0, 300.0, 400.0, 500.0, 600.0, 700.0, 800.0)
            assert d.dominant == "drift"
    # V102: the error stays at 0.05-0.1 m: the line through it is weak, and said so
    v102 = ape(*real_runs["V102"][:2], align="se3").diagnosis
    assert v102.drift.trend.weak and "weak" in v102.line()


def test_real_runs_coverage_and_interpolation(real_runs):
    ref, est, _ = real_runs["ROS_SPTAM"]
    res = ape(ref, est, align="se3")
    c = res.coverage
    assert len(c.gaps) <= 6 and c.unmatched_est >= 0.1 * len(est)
    (w,) = [w for w in res.warnings if w.code == "association_misses"]
    # of the 3772 unpaired poses, 415 lie in gaps of the reference, 3357 within 3 of its periods:
    # interpolation pairs those, 1667 + 3357 = 5024
    assert (w.numbers["unmatched_est"], w.numbers["in_reference_gaps"]) == (c.unmatched_est, 415) == (3772, 415)
    assert "3357 have no reference pose within max-dt 0.01 s: to pair them, give a larger --max-dt, or --sync " \
           "interpolate" in w.message
    inter = ape(ref, est, align="se3", sync=SyncOptions(method="interpolate"))
    assert inter.sync.n_matched == 1667 + 3357 >= 0.85 * 5439 and len(est) == 5439
    assert "association_misses" not in {w.code for w in inter.warnings}
    # the fr2/desk motion capture loses the camera for 12 s: missed pairs, not lost tracking, and all
    # in the reference's gaps: no setting pairs them, and the warning says so
    ref, est, _ = real_runs["fr2_desk"]
    res = ape(ref, est, align="se3")
    c = res.coverage
    assert c.gaps == () and c.ref_time_fraction > 0.99 and c.unmatched_est == 719
    (w,) = [w for w in res.warnings if w.code == "association_misses"]
    assert w.message.endswith("all lie in gaps of the reference (its poses more than 3 median periods apart), "
                              "which no association pairs")


@pytest.mark.parametrize("name, found", [("V102_groundtruth.csv", []), ("fr2_desk_groundtruth.txt", []),
                                         ("KITTI_00_gt.txt", []), ("freiburg1_xyz-groundtruth.txt", []),
                                         ("georeferenced.tum", []),
                                         # the file itself steps 0.14 m in 5 ms at its line 9003 (pose
                                         # 9002), where the steps around it are 14 mm: that one only
                                         ("rpg_MH_04/stamped_groundtruth.txt", [9001])])
def test_info_finds_no_motion_jumps_in_ground_truth_but_the_step_in_the_file(real, name, found):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = inspect_trajectory(read_trajectory(real(name), as_stored=True))
    assert [j.index for j in r.motion_jumps] == found
