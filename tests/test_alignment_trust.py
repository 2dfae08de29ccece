"""Issue 12, points 1-3: the alignment's conditioning and degeneracy warnings, robust kernels
(IRLS) and the alignment window; the result checks --fail-on-warning and --min-coverage."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from slameval import SlamevalError, SyncOptions, Trajectory, ape, rpe
from slameval.cli import main
from slameval.cli.result_checks import ResultChecks, check_results
from slameval.core.alignment import AlignOptions, align
from slameval.core.associate import synchronize
from slameval.core.options import build_options
from slameval.core.rotations import axis_quat, quat_to_matrix
from slameval.formats import read_trajectory
from slameval.metrics.absolute import ApeOptions
from slameval.metrics.relative import RpeOptions
from slameval.synthetic import make_pair

seeds = st.integers(min_value=0, max_value=2**32 - 1)


def _read(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the real files' duplicate stamps
        return read_trajectory(path)


def _angle_deg(a, b):
    return float(np.degrees(np.arccos(np.clip((np.trace(a @ b.T) - 1) / 2, -1, 1))))


# ----------------------------------------------------------------------------- degeneracy

KITTI = ("KITTI_00_gt.txt", "KITTI_00_ORB.txt")
HEALTHY = [
    ("KITTI_00_gt.txt", "KITTI_00_ORB.txt"),
    ("fr2_desk_groundtruth.txt", "fr2_desk_ORB.txt"),
    ("freiburg1_xyz-groundtruth.txt", "freiburg1_xyz-rgbdslam.txt"),
    ("freiburg1_xyz-groundtruth.txt", "freiburg1_xyz-ORB_kf_mono.txt"),
    ("V102_groundtruth.csv", "V102.txt"),
]


def test_kitti_ten_frames_of_a_straight_road_warn(real):
    res = ape(_read(real(KITTI[0])), _read(real(KITTI[1])), align={"method": "se3", "first": 10})
    assert [w.code for w in res.warnings] == ["alignment_degenerate"]
    w = res.warnings[0].to_dict()
    assert w["undetermined"] == "rotation" and w["n_used"] == 10 and "on a line" in w["message"]
    assert w["sv_ratios"][0] < 1e-5 and w["axis_distance_m"] < 1e-4 < w["residual_rms_m"]
    cond = res.alignment.conditioning
    assert cond.sv_ratios[0] == pytest.approx(2.95e-6, rel=0.01)  # the issue's ~3e-6
    # the number itself is unchanged: the flipped fit's 287 m
    assert res.stats.rmse == pytest.approx(287.313, rel=1e-5)
    assert res.values()["n_warnings"] == 1


@pytest.mark.parametrize("method", ["se3", "sim3"])
@pytest.mark.parametrize("files", HEALTHY, ids=[f[1] for f in HEALTHY])
def test_healthy_real_runs_do_not_warn(real, files, method):
    res = ape(_read(real(files[0])), _read(real(files[1])), align=method)
    assert [w for w in res.warnings if w.code == "alignment_degenerate"] == []
    c = res.alignment.conditioning
    # at least 2.5x inside the limit (the smallest margin, fr1_xyz ORB keyframes under se3: 10 deg)
    assert max(c.rotation_slack_deg) < 12.0 and c.extent_to_noise > 9.0


@pytest.mark.parametrize("method", ["se3", "sim3"])
def test_the_demo_does_not_warn(method):
    ref, est, _ = make_pair(2000, seed=0)
    assert ape(ref, est, align=method).warnings == ()


def test_the_cli_shows_the_warning_and_fails_on_it(real, capsys):
    args = ["ape", real(KITTI[0]), real(KITTI[1]), "--align", "se3", "--align-first", "10"]
    assert main(args) == 0
    out = capsys.readouterr().out.splitlines()
    row = next(i for i, line in enumerate(out) if line.startswith(real(KITTI[1]) + ":"))
    assert out[row + 1].startswith("  warning: se3 alignment is degenerate")
    assert main([*args, "--json"]) == 0
    assert [w["code"] for w in json.loads(capsys.readouterr().out)["warnings"]] == ["alignment_degenerate"]
    assert main([*args, "--fail-on-warning"]) == 2
    captured = capsys.readouterr()
    assert "287.313" in captured.out  # printed first
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("slameval: error: ") and "alignment_degenerate" in err[0]
    assert err[0].endswith("(--fail-on-warning)")
    assert main(["ape", real(KITTI[0]), real(KITTI[1]), "--align", "se3", "--fail-on-warning"]) == 0


def _line(n, noise, rng, spread=0.0):
    """n positions along a random 20 m line, ``spread`` m RMS off it, and a noisy copy in a moved frame."""
    d = rng.normal(size=3)
    d /= np.linalg.norm(d)
    p = np.outer(np.linspace(-10, 10, n), d)
    if spread:
        off = np.cross(d, rng.normal(size=3))
        p += spread * np.sqrt(2) * np.outer(np.sin(np.linspace(0, 6 * np.pi, n)), off / np.linalg.norm(off))
    stamps = np.arange(n, dtype=np.int64) * 10**8
    ref = Trajectory(p, None, stamps)
    est = Trajectory(p + rng.normal(scale=noise, size=p.shape) + [3.0, -2.0, 1.0], None, stamps)
    return ref, est


@settings(max_examples=40, deadline=None)
@given(seeds, st.sampled_from(["se3", "sim3"]), st.floats(0.001, 0.1))
def test_a_line_within_the_noise_warns_and_a_wide_path_does_not(seed, method, noise):
    rng = np.random.default_rng(seed)
    ref, est = _line(200, noise, rng)
    a = align(method, ref, est)
    assert [w.numbers["undetermined"] for w in a.warnings] == ["rotation"]
    # the same path wiggling 20x the noise off its line determines every rotation
    ref, est = _line(200, noise, rng, spread=20 * noise * np.sqrt(3))
    a = align(method, ref, est)
    assert a.warnings == ()
    c = a.conditioning
    assert c.axis_distance_m[0] == pytest.approx(np.sqrt(c.singular_values_m[1] ** 2 + c.singular_values_m[2] ** 2))
    assert c.residual_rms_m == pytest.approx(np.sqrt(3) * noise, rel=0.25)


def test_an_exact_fit_is_judged_on_the_float_resolution():
    ref, est, _ = make_pair(300, seed=1)
    ref_m, est_m, _ = synchronize(ref, est)
    exact = ape(est_m, est_m, align="sim3")
    assert exact.warnings == () and exact.alignment.conditioning.residual_rms_m < 1e-9
    line = Trajectory(np.outer(np.arange(50.0), [0.6, 0.8, 0.0]) + 5e6, None, np.arange(50, dtype=np.int64))
    assert [w.numbers["undetermined"] for w in align("se3", line, line).warnings] == ["rotation"]


def test_sim3_on_a_spot_within_the_noise_leaves_the_scale_undetermined():
    rng = np.random.default_rng(3)
    p = rng.normal(scale=0.01, size=(100, 3))
    stamps = np.arange(100, dtype=np.int64)
    a = align("sim3", Trajectory(p, None, stamps), Trajectory(p + rng.normal(scale=0.02, size=p.shape), None, stamps))
    kinds = [w.numbers["undetermined"] for w in a.warnings]
    assert "scale" in kinds and "rotation" in kinds
    assert a.scale_warnings and all(w.numbers["undetermined"] == "scale" for w in a.scale_warnings)


def test_posyaw_conditioning_is_about_z_only(real):
    ref, est = _read(real("V102_groundtruth.csv")), _read(real("V102.txt"))
    a = ape(ref, est, align="posyaw").alignment
    assert len(a.conditioning.rotation_slack_deg) == 1 and a.warnings == ()


def test_rpe_keeps_only_scale_warnings(real):
    ref, est = _read(real(KITTI[0])), _read(real(KITTI[1]))
    res = rpe(ref, est, align={"method": "se3", "first": 10})
    assert res.alignment.warnings and res.warnings == ()  # a rigid alignment leaves rpe unchanged
    assert res.to_dict()["warnings"] == []


# ----------------------------------------------------------------------------- robust


def _burst_case(seed, method, n=100):
    """A loop path, its estimate in a moved (and scaled) frame with 1 cm noise and a
    contiguous burst of 5 % of the poses shifted by 1 m; and the true map est -> ref."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ref_p = np.stack([10 * np.sin(t) + 1.2 * np.sin(3.1 * t), 6 * np.sin(2 * t + 0.3), 1.5 + np.sin(0.7 * t)], 1)
    if method == "posyaw":
        r_w = quat_to_matrix(axis_quat(2, rng.uniform(-np.pi, np.pi))[None])[0]
    else:
        q = rng.normal(size=4)
        r_w = quat_to_matrix((q / np.linalg.norm(q))[None])[0]
    t_w = rng.uniform(-5, 5, 3)
    s_w = rng.uniform(0.5, 2.0) if method == "sim3" else 1.0
    est_p = s_w * (ref_p @ r_w.T + t_w + rng.normal(scale=0.01 / np.sqrt(3), size=ref_p.shape))
    k = n // 20
    start = int(rng.integers(0, n - k))
    direction = rng.normal(size=3)
    est_p[start:start + k] += s_w * direction / np.linalg.norm(direction)
    stamps = np.arange(n, dtype=np.int64) * 50_000_000
    truth = (r_w.T, -r_w.T @ t_w, 1.0 / s_w)
    return Trajectory(ref_p, None, stamps), Trajectory(est_p, None, stamps), truth, (start, start + k - 1)


@pytest.mark.parametrize("method", ["se3", "sim3", "posyaw"])
@pytest.mark.parametrize("kernel", ["huber", "cauchy"])
def test_robust_fit_recovers_the_transform_despite_a_burst_of_outliers(method, kernel):
    for seed in range(10):
        ref, est, (r_true, t_true, s_true), burst = _burst_case(seed, method)
        plain = align(method, ref, est)
        robust = align(method, ref, est, robust=kernel)
        assert _angle_deg(robust.rotation, r_true) < 0.05
        assert np.linalg.norm(robust.translation - t_true) < 0.005
        assert robust.scale == pytest.approx(s_true, rel=1e-3)
        # least squares is moved by the burst (~0.1-1 deg, 3-13 cm here)
        assert _angle_deg(plain.rotation, r_true) > 0.05 or np.linalg.norm(plain.translation - t_true) > 0.02
        summary = robust.robust
        assert summary.converged and summary.iterations <= 50
        assert [(r["first"], r["last"]) for r in summary.downweighted_runs()] == [burst]
        assert summary.frac_weight_below_0_5 == pytest.approx(0.05)
        assert summary.to_dict()["n_downweighted"] == burst[1] - burst[0] + 1
        np.testing.assert_array_equal(summary.used_index[summary.weights < 0.5], np.arange(burst[0], burst[1] + 1))


@pytest.mark.parametrize("files", HEALTHY[1:], ids=[f[1] for f in HEALTHY[1:]])
@pytest.mark.parametrize("kernel", ["huber", "cauchy"])
def test_robust_and_plain_agree_on_clean_runs(real, files, kernel):
    ref, est = _read(real(files[0])), _read(real(files[1]))
    for method in ("se3", "sim3"):
        plain, robust = ape(ref, est, align=method), ape(ref, est, align={"method": method, "robust": kernel})
        assert robust.stats.rmse == pytest.approx(plain.stats.rmse, rel=0.01)
        assert robust.stats.n == plain.stats.n  # statistics over all matched poses


def test_robust_scale_given_is_used_and_reported():
    ref, est, _, _ = _burst_case(0, "se3")
    a = align("se3", ref, est, robust="huber", robust_scale=0.05)
    d = a.to_dict()["robust"]
    assert d["scale_m"] == 0.05 and d["scale_from"] == "given" and d["kernel"] == "huber"
    assert d["downweighted"][0]["start_s"] == pytest.approx(d["downweighted"][0]["first"] * 0.05)


@pytest.mark.parametrize("method", ["se3", "sim3", "posyaw", "scale"])
@pytest.mark.parametrize("kernel", ["huber", "cauchy"])
@pytest.mark.parametrize("scale_m", [1e-300, 1e-6, 1e-3])
def test_a_robust_scale_below_every_residual_is_an_error_naming_it(method, kernel, scale_m):
    # the burst case's residuals are ~1 cm and more: such a scale calls every pose an outlier (at 1e-300 every
    # weight underflows to 0, which divided the weighted fit by 0)
    ref, est, _, _ = _burst_case(0, method if method != "scale" else "sim3")
    with pytest.raises(SlamevalError, match=r"`align.robust_scale` .* m is too small for residuals of .* every pose a "
                       + kernel + r" weight below 0\.5"):
        align(method, ref, est, robust=kernel, robust_scale=scale_m)


@pytest.mark.parametrize("scale_m, status", [("1e-300", 2), ("1e-6", 2), ("0.02", 0)])
def test_cli_tiny_robust_scale(synthetic, capsys, scale_m, status):
    args = ["ape", synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt"), "--align", "se3",
            "--robust", "cauchy", "--robust-scale", scale_m]
    assert main(args) == status
    out, err = capsys.readouterr()
    if status:
        assert out == "" and len(err.splitlines()) == 1
        assert err.startswith(f"slameval: error: --robust-scale {float(scale_m):.3g} m is too small for residuals")
    else:
        assert "residual scale 0.02 m (given)" in out and err == ""


@settings(max_examples=20, deadline=None, derandomize=True)
@given(seed=seeds, exponent=st.integers(-300, 308))
@example(seed=1, exponent=308)  # a sum of weights that overflows
def test_weighted_fits_do_not_depend_on_the_weights_magnitude(seed, exponent):
    # W_i = w_i / sum w: weights times 10^exponent (whose sum would underflow or overflow) give the same fit
    from slameval.core.conditioning import conditioning
    from slameval.core.fits import fit_positions

    rng = np.random.default_rng(seed)
    ref = rng.normal(size=(30, 3)) * [3.0, 2.0, 1.0]
    est = ref @ quat_to_matrix(axis_quat(2, np.array([0.3])))[0].T + rng.normal(scale=0.05, size=ref.shape)
    weights = rng.uniform(0.2, 1.0, size=30)
    tiny = weights * 10.0**exponent
    for method in ("se3", "sim3", "posyaw"):
        a, b = fit_positions(method, est, ref, weights), fit_positions(method, est, ref, tiny)
        np.testing.assert_allclose(a[0], b[0], atol=1e-12)
        assert a[1] == pytest.approx(b[1], rel=1e-12)
        np.testing.assert_allclose(a[3], b[3], atol=1e-12)
        assert conditioning(method, est, ref, a, weights).residual_rms_m == pytest.approx(
            conditioning(method, est, ref, b, tiny).residual_rms_m, rel=1e-9)


def test_plain_alignment_is_unchanged_by_the_new_keywords():
    ref, est, _ = make_pair(500, seed=4)
    ref_m, est_m, _ = synchronize(ref, est)
    for method in ("se3", "sim3", "posyaw", "scale"):
        a, b = align(method, ref_m, est_m, 100), align(method, ref_m, est_m, 100, mask=np.ones(len(ref_m), bool))
        assert np.array_equal(a.rotation, b.rotation) and a.scale == b.scale and a.n_used == b.n_used == 100


# ----------------------------------------------------------------------------- window


def _corrupted_outside(window_s, seed=0):
    """An estimate exact (in a moved frame) inside ``window_s`` (s from the reference's start)
    and far off outside it."""
    ref, est, _ = make_pair(600, seed=seed, time_offset_s=0.0, noise_m=0.0, drift_m_per_m=0.0, jump_m=0.0)
    rel = (est.stamps_ns - ref.stamps_ns[0]) / 1e9
    outside = (rel < window_s[0]) | (rel > window_s[1])
    p = est.positions.copy()
    p[outside] += np.linspace(0, 5, int(outside.sum()))[:, None] * [1.0, 0.5, -0.2]
    return ref, est.with_poses(p, est.orientations_xyzw)


def test_the_window_chooses_the_poses_the_fit_uses():
    ref, est = _corrupted_outside((5.0, 15.0))
    res = ape(ref, est, align={"method": "se3", "t_start": 5.0, "t_end": 15.0}, sync=SyncOptions(max_dt=1e-6))
    w = res.alignment.window
    stamps_s = (res.ref.stamps_ns - ref.stamps_ns[0]) / 1e9
    inside = (stamps_s >= 5.0) & (stamps_s <= 15.0)
    assert w.n_used == res.alignment.n_used == inside.sum() and w.n_matched == res.sync.n_matched == res.stats.n
    assert w.start_s == pytest.approx(stamps_s[inside][0]) and w.end_s == pytest.approx(stamps_s[inside][-1])
    assert np.abs(res.errors[inside]).max() < 1e-9 < np.abs(res.errors[~inside]).max()  # exact where fitted
    first = ape(ref, est, align={"method": "se3", "t_start": 5.0, "t_end": 15.0, "first": 20}).alignment
    assert first.n_used == 20 and first.window.start_s == pytest.approx(w.start_s)
    assert ape(ref, est, align="se3").alignment.window.is_all


def test_align_skip_leaves_the_bootstrap_out():
    ref, est = _corrupted_outside((3.0, 1e9))
    res = ape(ref, est, align={"method": "sim3", "skip": 3.0}, sync=SyncOptions(max_dt=1e-6))
    t0 = res.ref.stamps_ns[0]
    assert res.alignment.window.start_s * 1e9 >= (t0 - ref.stamps_ns[0]) + 3e9 - 1
    assert res.stats.min < 1e-9 and res.stats.n == res.sync.n_matched


def test_the_window_counts_from_the_reference_as_read_not_the_crop():
    ref, est = _corrupted_outside((5.0, 15.0))
    t0 = ref.stamps_ns[0] / 1e9
    res = ape(ref, est, align={"method": "se3", "t_start": 5.0, "t_end": 15.0},
              sync=SyncOptions(max_dt=1e-6, t_start=t0 + 4.0, t_end=t0 + 20.0))
    assert res.alignment.window.start_s == pytest.approx(5.0, abs=0.06)
    assert res.stats.n == res.sync.n_matched and res.stats.min < 1e-9


@pytest.mark.parametrize("changes, match", [
    ({"t_start": -1.0}, "`align.t_start` must be at least 0"),
    ({"skip": -0.5}, "`align.skip` must be at least 0"),
    ({"t_start": 5.0, "t_end": 5.0}, "`align.t_end` .* must be after `align.t_start`"),
    ({"robust": "tukey"}, "`align.robust` must be one of none, huber, cauchy"),
    ({"robust_scale": 0.0, "robust": "huber"}, "`align.robust_scale` must be positive"),
    ({"robust_scale": 0.1}, "`align.robust_scale` is the scale of a robust kernel"),
    ({"method": "origin", "robust": "huber"},
     "`align.robust` shapes the alignment fit, but `align.method` origin fits nothing"),
])
def test_bad_alignment_options_name_the_field(changes, match):
    base = {"method": "se3", **changes}
    with pytest.raises(SlamevalError, match=match):
        build_options(AlignOptions, base, "align.")
    for cls in (ApeOptions, RpeOptions):  # held as the metric's align, named by the same path
        with pytest.raises(SlamevalError, match=match):
            cls(align=base)


def test_a_window_with_too_few_poses_is_an_error_naming_it():
    ref, est, _ = make_pair(200, seed=0)
    with pytest.raises(SlamevalError, match=r"`align.t_start` 1000 s\) leaves 0 of the 200 .* needs at least 3"):
        ape(ref, est, align={"method": "se3", "t_start": 1000.0})
    with pytest.raises(SlamevalError, match=r"`align.t_start` 2 s, `align.t_end` 2.03 s.* leaves 1 .* at least 2"):
        ape(ref, est, align={"method": "posyaw", "t_start": 2.0, "t_end": 2.03})
    assert ape(ref, est, align={"method": "posyaw", "t_start": 2.0, "t_end": 2.08}).alignment.n_used == 2


def test_the_window_needs_stamps(synthetic):
    ref, est = read_trajectory(synthetic("kitti_groundtruth.txt")), read_trajectory(synthetic("kitti_estimate.txt"))
    with pytest.raises(SlamevalError, match="`align.skip` need timestamps"):
        ape(ref, est, align={"method": "se3", "skip": 1.0})


def test_cli_window_errors_say_the_flags(synthetic, capsys):
    gt, est = synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt")
    assert main(["ape", gt, est, "--align", "se3", "--align-t-start", "3", "--align-t-end", "2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["slameval: error: --align-t-end (2 s) must be after --align-t-start (3 s)"]
    assert main(["ape", gt, est, "--align", "se3", "--align-t-start", "-1"]) == 2
    assert "--align-t-start must be at least 0" in capsys.readouterr().err
    assert main(["rpe", gt, est, "--robust", "huber"]) == 2
    assert "--robust shapes the alignment fit, but --align none fits nothing" in capsys.readouterr().err


def test_cli_states_the_window_and_the_kernel(synthetic, capsys):
    gt, est = synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt")
    assert main(["ape", gt, est, "--align", "se3", "--align-skip", "2", "--robust", "cauchy", "-q"]) == 0
    out = capsys.readouterr().out
    assert "alignment fit: first 2 s skipped: 170 of the 190 matched poses" in out and "the errors cover all 190" in out
    assert "robust fit: cauchy kernel" in out and "the statistics cover all matched poses" in out
    assert main(["ape", gt, est, "--align", "se3", "--align-skip", "2", "--robust", "cauchy", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)["alignment"]
    assert d["robust"]["kernel"] == "cauchy" and d["window"]["skip"] == 2.0 and d["n_used"] < 190
    assert set(d["conditioning"]) >= {"singular_values_m", "sv_ratios", "extent_m", "residual_rms_m", "extent_to_noise"}


# ----------------------------------------------------------------------------- result checks


def test_min_coverage_is_a_gate(synthetic, capsys):
    gt, est = synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt")
    assert main(["ape", gt, est, "--align", "se3", "--json"]) == 0
    pct = json.loads(capsys.readouterr().out)["coverage"]["ref_time_fraction"] * 100
    assert main(["ape", gt, est, "--align", "se3", "--min-coverage", f"{pct - 0.1:.3f}"]) == 0
    capsys.readouterr()
    assert main(["ape", gt, est, "--align", "se3", "--min-coverage", f"{pct + 0.1:.3f}"]) == 1
    captured = capsys.readouterr()
    assert "rmse" in captured.out
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"slameval: {est} covers {pct:.4g} % of the reference's time, below "
                                               "--min-coverage")
    assert main(["rpe", gt, est, "--min-coverage", "101"]) == 2
    assert "--min-coverage must be at most 100" in capsys.readouterr().err


def test_check_results_orders_warnings_before_the_gate(real):
    ref, est = _read(real(KITTI[0])), _read(real(KITTI[1]))
    bad = ape(ref, est, align={"method": "se3", "first": 10})
    assert check_results([("x", bad)], ResultChecks()) is None
    with pytest.raises(SlamevalError, match="^x: warning alignment_degenerate"):  # exit 2, before the gate
        check_results([("x", bad)], ResultChecks(fail_on_warning=True, min_coverage=100.0))
    assert check_results([("x", bad)], ResultChecks(min_coverage=100.0)) is None  # index-matched: 100 %
    assert ResultChecks(min_coverage=90.0).coverage_gate("ape").fails(89.9)  # the bench's gate: ape.coverage_pct < 90
    assert check_results([("x", bad)], ResultChecks(min_coverage=100.0 - 1e-9)) is None
