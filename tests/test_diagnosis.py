"""The ape diagnosis (drift, jumps, noise) and info's motion jumps (issue 13, points 1 and 4)."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from slameval import Trajectory, ape, read_trajectory
from slameval.metrics.diagnosis import JUMP_THRESHOLD, diagnose, motion_outliers
from slameval.metrics.inspection import inspect_trajectory
from slameval.synthetic import RUN_KINDS, make_pair, make_run

DOMINANT = {"drift": "drift", "jump": "jumps", "jumps": "jumps", "noise": "noise"}


def diagnosed(ref: Trajectory, est: Trajectory, align: str = "se3"):
    res = ape(ref, est, align=align)
    return diagnose(res.ref, res.est_aligned, res.errors, align=align)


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
    ref, t, rng = line_run()
    dist = ref.distances()
    b = np.array([0.006, -0.008, 0.0])  # 1 % of distance
    est = ref.with_poses(ref.positions + dist[:, None] * b, None)
    d = diagnose(ref, est, align="none")
    assert d.drift.slope_pct == pytest.approx(1.0, rel=1e-9)
    assert d.drift.per_100m_m == pytest.approx(1.0, rel=1e-9)
    assert d.drift.r2 == pytest.approx(1.0, abs=1e-12)
    assert d.drift.slope_m_per_s == pytest.approx(0.01 * dist[-1] / t[-1], rel=1e-6)
    assert d.dominant == "drift" and d.jumps == () and d.explained.drift == pytest.approx(1.0, abs=1e-9)
    assert d.drift.share_linear == pytest.approx(1.0, abs=1e-9)
    # after an SE(3) alignment the per-100-m figure is not given (it needs the start pinned)
    assert diagnose(ref, est, align="se3").drift.per_100m_m is None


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
    assert j.sigmas > JUMP_THRESHOLD and d.dominant == "jumps"
    # drift building up, then corrected at once: a loop closure
    ramp = np.where(t < 40.0, 0.02 * t, 0.0)[:, None] * np.array([1.0, 0.0, 0.0])
    closed = ref.with_poses(ref.positions + noise + ramp, None)
    d = diagnose(ref, closed, align="none")
    assert [(j.kind, j.index) for j in d.jumps] == [("loop_closure", 800)]
    assert d.jumps[0].size_m == pytest.approx(0.8, abs=0.01)
    # one wrong pose and back: a tracking failure, as big as the wrong pose
    spike = noise.copy()
    spike[500] += [0.0, 0.0, 0.3]
    d = diagnose(ref, ref.with_poses(ref.positions + spike, None), align="none")
    assert [(j.kind, j.index) for j in d.jumps] == [("tracking_failure", 500)]
    assert d.jumps[0].size_m == pytest.approx(0.3, abs=0.01)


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
    ref, est, truth = make_pair(2000)
    d = diagnosed(ref, est)
    out = d.to_dict()
    assert set(out) == {"dominant", "drift", "jumps", "noise", "explained", "threshold"}
    assert set(out["drift"]) == {"slope_pct", "slope_m_per_s", "r2", "per_100m_m", "scale_drift", "share",
                                 "share_linear", "intercept_m", "slope_m_per_m"}
    assert set(out["jumps"][0]) == {"stamp_s", "index", "size_m", "size_deg", "kind", "error_before_m",
                                    "error_after_m", "sigmas"}
    assert set(out["noise"]) == {"rms_m", "share", "window_s", "window_m"}
    assert set(out["explained"]) == {"drift", "jumps", "noise"}
    json.dumps(out, allow_nan=False)
    line = d.line()
    assert line.startswith(f"diagnosis: drift {d.drift.slope_pct:.2g} % of distance (R^2 {d.drift.r2:.2f}) explains ")
    assert f"1 jump at {d.jumps[0].stamp_s:.2f} ({d.jumps[0].size_m:.2g} m" in line


def test_non_trans_relation_and_too_few_poses():
    ref, est, truth = make_pair(400)
    res = ape(ref, est, align="se3", relation="rot")
    d = diagnose(res.ref, res.est_aligned, res.errors, align="se3", relation="rot")
    trans = ape(ref, est, align="se3")
    assert d == diagnose(trans.ref, trans.est_aligned, trans.errors, align="se3")
    few = diagnose(ref.subset(np.arange(5)), est.subset(np.arange(5)), align="none")
    assert few.dominant is None and few.jumps == () and "too few poses" in few.line()
    with pytest.raises(ValueError, match="matched pairs"):
        diagnose(ref, est, align="none")


def test_motion_outliers_without_stamps():
    ref, t, rng = line_run(300)
    p = ref.positions + rng.normal(scale=0.001, size=ref.positions.shape)
    p[150:] += [0.2, 0.0, 0.0]
    found = motion_outliers(p, None)
    assert found.events == ((149, 149),) and found.residual.shape == (299, 3)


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

    ref, est, truth = make_pair(600, seed=1)
    path = tmp_path / "est.txt"
    write_trajectory(str(path), est, "tum")
    code = main(["info", str(path), "--strict"])
    out = capsys.readouterr().out
    assert code == 1 and "1 motion jump(s)" in out and "pose #401 at 1700000020.054000000 s: 0.1" in out


# ------------------------------------------------------------------------- real runs


@pytest.mark.filterwarnings("ignore::slameval.SlamevalWarning")
def test_real_runs(real):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        kitti = diagnosed(read_trajectory(real("KITTI_00_gt.txt"), times_path=real("KITTI_00_gt_times.txt")),
                          read_trajectory(real("KITTI_00_ORB.txt"), times_path=real("KITTI_00_gt_times.txt")))
        desk = diagnosed(read_trajectory(real("fr2_desk_groundtruth.txt")), read_trajectory(real("fr2_desk_ORB.txt")))
        xyz = read_trajectory(real("freiburg1_xyz-groundtruth.txt"))
        plain = diagnosed(xyz, read_trajectory(real("freiburg1_xyz-rgbdslam.txt")), align="none")
        drift = diagnosed(xyz, read_trajectory(real("freiburg1_xyz-rgbdslam_drift.txt")), align="none")
        v102 = diagnosed(read_trajectory(real("V102_groundtruth.csv")), read_trajectory(real("V102.txt")))
    for d in (kitti, desk, plain, drift, v102):
        assert sum(d.explained.to_dict().values()) == pytest.approx(1.0, abs=1e-9)
    # KITTI 00 after SE(3): the slow error of a 3.7 km drive, not its frame-to-frame glitches
    assert kitti.dominant == "drift" and kitti.explained.drift > 0.9
    # fr2/desk ORB loses tracking for 14 s after 1311868195.61: the error steps there
    assert any(abs(j.stamp_s - 1311868209.84) < 0.01 for j in desk.jumps)
    # the drift file is the same estimate moved: unaligned, it drifts more
    assert drift.drift.per_100m_m > 2 * plain.drift.per_100m_m and drift.dominant == "drift"
    assert v102.dominant == "drift"
