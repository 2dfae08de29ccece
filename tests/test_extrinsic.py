"""The body extrinsic X (est = W ref X, issue 21 point 1): recovered jointly with the world
alignment and the clock offset on cases made from real ground truth seen through a known X."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from slameval.cli import main
from slameval.core.calibration import CalibrateOptions, calibrate
from slameval.core.errors import SlamevalError
from slameval.core.extrinsic import estimate_extrinsic
from slameval.core.rotations import (
    axis_quat,
    quat_conjugate,
    quat_euler_sxyz,
    quat_multiply,
    quat_normalize,
    quat_premultiply,
    quat_rotate,
    relative_angle,
)
from slameval.core.trajectory import Trajectory
from slameval.formats import read_trajectory, write_trajectory
from slameval.metrics.absolute import ape
from slameval.metrics.relative import rpe

# the acceptance of the issue
ROTATION_TOL_DEG = 0.2
LEVER_TOL_M = 0.01
OFFSET_TOL_S = 0.002
ROTATION_ATE_TOL_DEG = 0.5

GROUND_TRUTH = {
    "euroc": ("V102_groundtruth.csv", None),
    "rpg_mh04": ("rpg_MH_04/stamped_groundtruth.txt", None),
    "tum_fr1_xyz": ("freiburg1_xyz-groundtruth.txt", None),
    "tum_fr2_desk": ("fr2_desk_groundtruth.txt", None),
    "kitti_00": ("KITTI_00_gt.txt", "KITTI_00_gt_times.txt"),
}


def _random_quat(rng: np.random.Generator, angle_deg: float) -> np.ndarray:
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    half = np.radians(angle_deg) / 2
    return np.concatenate([np.sin(half) * axis, [np.cos(half)]])


def _load(real, name: str) -> Trajectory:
    path, times = GROUND_TRUTH[name]
    if times is None:
        return read_trajectory(real(path), duplicates="first")
    return read_trajectory(real(path), "kitti", times=real(times))


def _planar(traj: Trajectory) -> Trajectory:
    """The same drive made exactly planar: z = 0 and only the yaw of each orientation."""
    p = traj.positions.copy()
    p[:, 2] = 0.0
    yaw = quat_euler_sxyz(traj.require_orientations("test"))[:, 2]
    return Trajectory(p, axis_quat(2, yaw), traj.stamps_ns)


def seen_through(ref: Trajectory, seed: int, rate_hz: float = 20.0, scale: float = 1.0
                 ) -> tuple[Trajectory, dict[str, np.ndarray | float]]:
    """An estimate of ``ref``'s ground truth at ~``rate_hz`` (its poses, subsampled) seen
    through a random X of 10-30 deg and 5-20 cm, a random world frame W (times ``scale``),
    a clock offset d within +-80 ms (the estimate stamped t - d) and 2 mm / 0.1 deg noise per
    axis: est = W ref X."""
    rng = np.random.default_rng(seed)
    assert ref.stamps_ns is not None
    step = max(1, int(round(1e9 / rate_hz / float(np.median(np.diff(ref.stamps_ns))))))
    g = ref.subset(np.arange(0, len(ref), step))
    q_g = g.require_orientations("test")
    n = len(g)
    q_x = _random_quat(rng, rng.uniform(10, 30))
    t_x = rng.normal(size=3)
    t_x *= rng.uniform(0.05, 0.2) / np.linalg.norm(t_x)
    q_w = _random_quat(rng, rng.uniform(0, 180))
    t_w = rng.uniform(-100, 100, 3)
    d = float(rng.uniform(-0.08, 0.08))
    q_e = quat_premultiply(q_w, quat_multiply(q_g, np.broadcast_to(q_x, (n, 4))))
    body = g.positions + quat_rotate(q_g, np.broadcast_to(t_x, (n, 3)))
    p_e = scale * quat_rotate(np.broadcast_to(q_w, (n, 4)), body)
    p_e += t_w + scale * rng.normal(0, 0.002, (n, 3))
    noise = rng.normal(0, np.radians(0.1), (n, 3))
    q_e = quat_multiply(q_e, quat_normalize(np.concatenate([noise / 2, np.ones((n, 1))], axis=1)))
    est = Trajectory(p_e, q_e, g.stamps_ns - np.int64(round(d * 1e9)))
    return est, {"q_x": q_x, "t_x": t_x, "d": d}


def _rotation_error_deg(truth: np.ndarray, found: np.ndarray) -> float:
    return float(np.degrees(relative_angle(truth[None], found[None])[0]))


@pytest.mark.parametrize("name", list(GROUND_TRUTH))
def test_x_and_the_offset_are_recovered_on_real_ground_truth(real, name):
    ref = _load(real, name)
    est, truth = seen_through(ref, seed=len(name))
    options = {"align": "se3", "relation": "rot", "offset": {"estimate": True}, "diagnosis": False}
    res = ape(ref, est, estimate_extrinsic=True, **options)
    x = res.extrinsic
    assert x is not None and x.estimated and x.applied and not x.unobservable
    assert _rotation_error_deg(truth["q_x"], x.rotation_xyzw) < ROTATION_TOL_DEG
    assert np.linalg.norm(x.translation_m - truth["t_x"]) < LEVER_TOL_M
    assert x.offset_s is not None and abs(x.offset_s - truth["d"]) < OFFSET_TOL_S
    assert res.sync.offset == x.offset_s  # the joint offset is the one applied, not the one alone
    assert res.time_offset is not None and res.time_offset.applied is False
    assert res.values()["extrinsic_offset_s"] == x.offset_s
    assert res.stats.rmse < ROTATION_ATE_TOL_DEG
    # without X the rotation error is the constant rotation of X, 10 deg or more
    assert ape(ref, est, **options).stats.rmse > 9.0


def test_exactly_planar_driving_warns_and_still_estimates_the_rest(real):
    ref = _planar(_load(real, "kitti_00"))
    est, truth = seen_through(ref, seed=1)
    res = ape(ref, est, align="se3", relation="rot", offset={"estimate": True}, estimate_extrinsic=True,
              diagnosis=False)
    x = res.extrinsic
    assert x is not None
    found = [w for w in res.warnings if w.code == "extrinsic_degenerate"]
    assert len(found) == 1 and found[0].numbers["unobservable"] == list(x.unobservable)
    assert len(x.unobservable) == 1 and x.unobservable[0].startswith("the lever arm along the reference body's z axis")
    assert "the axis the reference turns about most" in x.unobservable[0]
    assert x.translation_m[2] == pytest.approx(0.0, abs=1e-9)  # held at 0
    assert np.linalg.norm(x.translation_m[:2] - truth["t_x"][:2]) < LEVER_TOL_M  # the observable part
    assert _rotation_error_deg(truth["q_x"], x.rotation_xyzw) < ROTATION_TOL_DEG
    assert x.offset_s is not None and abs(x.offset_s - truth["d"]) < OFFSET_TOL_S
    assert x.translation_ci95_m is not None and x.translation_ci95_m[2] is None  # held, not known
    assert None not in x.translation_ci95_m[:2] and None not in (x.rotation_ci95_deg or (None,))
    assert "held" in x.line() and "lever arm" in x.line()
    assert res.stats.rmse < ROTATION_ATE_TOL_DEG


def test_a_scaled_estimate_with_sim3(real):
    ref = _load(real, "euroc")
    est, truth = seen_through(ref, seed=5, scale=3.0)
    x = estimate_extrinsic(ref, est, method="sim3", estimate_offset=True,
                           sync=_sync(truth["d"] + 0.01))  # started 10 ms off
    assert x.scale == pytest.approx(1 / 3.0, rel=1e-3)
    assert _rotation_error_deg(truth["q_x"], x.rotation_xyzw) < ROTATION_TOL_DEG
    assert np.linalg.norm(x.translation_m - truth["t_x"]) < LEVER_TOL_M  # in metres, not the estimate's units
    assert x.offset_s is not None and abs(x.offset_s - truth["d"]) < OFFSET_TOL_S
    # the true X given: its lever arm (m) applied in the estimate's units, the ATE that of the noise (2 mm per axis)
    given = ape(ref, est, align="sim3", extrinsic=(*truth["t_x"], *truth["q_x"]), sync=_sync(truth["d"]),
                diagnosis=False)
    assert given.extrinsic is not None and given.extrinsic.scale == pytest.approx(1 / 3.0, rel=1e-3)
    assert given.stats.rmse < 0.005


def _sync(offset: float):
    from slameval.core.associate import SyncOptions

    return SyncOptions(offset=float(offset))


def test_the_intervals_cover_the_truth(real):
    """The 95 % half-widths per axis cover the truth about 95 % of the time (white noise)."""
    ref = _load(real, "tum_fr1_xyz")
    inside, total = 0, 0
    for seed in range(30):
        est, truth = seen_through(ref, seed=100 + seed, rate_hz=10.0)
        x = estimate_extrinsic(ref, est, estimate_offset=True, sync=_sync(truth["d"]))
        assert x.rotation_ci95_deg is not None and x.translation_ci95_m is not None and x.offset_ci95_s is not None
        delta = quat_multiply(quat_conjugate(truth["q_x"]), x.rotation_xyzw)
        delta = np.where(delta[3] < 0, -delta, delta)
        rot_err = np.degrees(2 * delta[:3])  # the rotation vector, small angles
        inside += int(np.sum(np.abs(rot_err) <= np.array(x.rotation_ci95_deg, dtype=float)))
        inside += int(np.sum(np.abs(x.translation_m - truth["t_x"]) <= np.array(x.translation_ci95_m, dtype=float)))
        inside += int(x.offset_ci95_s[0] <= truth["d"] <= x.offset_ci95_s[1])
        total += 7
    assert 0.88 <= inside / total <= 0.995, inside / total


def test_a_given_x_is_applied_and_the_identity_changes_nothing(real):
    ref = _load(real, "tum_fr1_xyz")
    est, truth = seen_through(ref, seed=7)
    given = (*truth["t_x"], *truth["q_x"])
    options = {"align": "se3", "relation": "rot", "offset": truth["d"], "diagnosis": False}
    res = ape(ref, est, extrinsic=given, **{k: v for k, v in options.items() if k != "offset"},
              sync=_sync(truth["d"]))
    assert res.extrinsic is not None and not res.extrinsic.estimated and res.extrinsic.rotation_ci95_deg is None
    assert res.stats.rmse < ROTATION_ATE_TOL_DEG
    plain = ape(ref, est, align="se3", diagnosis=False, sync=_sync(truth["d"]))
    same = ape(ref, est, align="se3", diagnosis=False, sync=_sync(truth["d"]), extrinsic=(0, 0, 0, 0, 0, 0, 1))
    assert np.array_equal(plain.errors, same.errors)
    assert "extrinsic" not in plain.to_dict() and "extrinsic" in same.to_dict()


def test_rpe_with_the_extrinsic(real):
    ref = _load(real, "euroc")
    est, truth = seen_through(ref, seed=3)
    sync = _sync(truth["d"])
    without = rpe(ref, est, delta=20, relation="rot", sync=sync)
    found = rpe(ref, est, delta=20, relation="rot", sync=sync, estimate_extrinsic=True)
    assert found.extrinsic is not None and _rotation_error_deg(truth["q_x"], found.extrinsic.rotation_xyzw) < 0.2
    assert found.stats.rmse < 0.5 < without.stats.rmse
    assert "extrinsic" in found.to_dict() and "extrinsic_rotation_deg" in found.values()


def test_bad_options_are_refused():
    with pytest.raises(SlamevalError, match="`estimate_extrinsic` estimates the extrinsic that `extrinsic` gives"):
        ape(Trajectory(np.zeros((3, 3))), Trajectory(np.zeros((3, 3))), estimate_extrinsic=True,
            extrinsic=(0, 0, 0, 0, 0, 0, 1))
    with pytest.raises(SlamevalError, match="`extrinsic` takes 7 numbers"):
        ape(Trajectory(np.zeros((3, 3))), Trajectory(np.zeros((3, 3))), extrinsic=(0, 0, 0, 1))
    with pytest.raises(SlamevalError, match="needs at least 20 matched poses"):
        estimate_extrinsic(Trajectory(np.zeros((5, 3)), np.tile([0, 0, 0, 1.0], (5, 1))),
                           Trajectory(np.zeros((5, 3)), np.tile([0, 0, 0, 1.0], (5, 1))))
    with pytest.raises(SlamevalError, match="orientations"):
        estimate_extrinsic(Trajectory(np.zeros((30, 3))), Trajectory(np.zeros((30, 3))))


@pytest.fixture()
def case_files(real, tmp_path):
    ref_path = real(GROUND_TRUTH["tum_fr1_xyz"][0])
    est, truth = seen_through(read_trajectory(ref_path), seed=11)
    est_path = str(tmp_path / "est.txt")
    write_trajectory(est_path, est, "tum")
    return ref_path, est_path, truth


def test_the_command_line(case_files, capsys, tmp_path):
    ref, est, truth = case_files
    args = ["ape", ref, est, "--align", "se3", "--relation", "rot", "--estimate-offset", "--estimate-extrinsic",
            "--no-diagnosis"]
    assert main([*args, "--json", "--save-results", str(tmp_path / "r.json")]) == 0
    out = json.loads(capsys.readouterr().out)["extrinsic"]
    for key in ("rotation_xyzw", "rotation_deg", "translation_m", "rotation_ci95_deg", "translation_ci95_m"):
        assert key in out
    assert out["applied"] is True
    assert np.linalg.norm(np.array(out["translation_m"]) - truth["t_x"]) < LEVER_TOL_M
    from slameval import load_result

    saved = load_result(str(tmp_path / "r.json"))
    assert saved.raw["result"]["extrinsic"] == out and saved.values["extrinsic_rotation_deg"] == out["rotation_deg"]
    assert main(args) == 0
    text = capsys.readouterr().out
    line = next(x for x in text.splitlines() if "extrinsic (estimated, applied)" in x)
    given = re.search(r'--extrinsic "([^"]+)"', line)
    assert given is not None
    # the printed X applied as given (quoted, one argument, or as seven) gives the same rotation errors
    fixed = ["ape", ref, est, "--align", "se3", "--relation", "rot", "--offset", str(out["offset_s"]), "--json",
             "--no-diagnosis"]
    assert main([*fixed, "--extrinsic", given.group(1)]) == 0
    quoted = json.loads(capsys.readouterr().out)
    assert main([*fixed, "--extrinsic", *given.group(1).split()]) == 0
    assert json.loads(capsys.readouterr().out)["stats"] == quoted["stats"]
    assert quoted["stats"]["rmse"] < ROTATION_ATE_TOL_DEG


def test_calibrate(case_files, capsys):
    ref, est, truth = case_files
    assert main(["calibrate", ref, est, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert abs(out["extrinsic"]["offset_s"] - truth["d"]) < OFFSET_TOL_S
    assert out["time_offset_alone"]["estimated_s"] == pytest.approx(truth["d"], abs=0.01)
    assert main(["calibrate", ref, est]) == 0
    text = capsys.readouterr().out.splitlines()
    assert text[0].startswith("offset: ") and "95 %" in text[0]
    assert text[1].startswith("extrinsic rotation: ") and text[2].startswith("extrinsic lever arm: ")
    found = calibrate(read_trajectory(ref), read_trajectory(est), CalibrateOptions(offset={"estimate": False}),
                      sync=_sync(truth["d"]))
    assert found.time_offset is None and found.extrinsic.offset_s is None
    assert np.linalg.norm(found.extrinsic.translation_m - truth["t_x"]) < LEVER_TOL_M


def test_a_bad_extrinsic_on_the_command_line_is_one_line(case_files, capsys):
    ref, est, _ = case_files
    assert main(["ape", ref, est, "--extrinsic", "0 0 0 0 0 0 2"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "--extrinsic's quaternion" in err
    assert main(["ape", ref, est, "--extrinsic", "0 0 x"]) == 2
    assert "not a list of numbers" in capsys.readouterr().err


def test_a_result_file_written_before_the_extrinsic_options_still_loads(case_files, capsys, tmp_path):
    ref, est, _ = case_files
    path = tmp_path / "old.json"
    assert main(["ape", ref, est, "--align", "se3", "--no-diagnosis", "-q", "--save-results", str(path)]) == 0
    capsys.readouterr()
    data = json.loads(path.read_text())
    for name in ("estimate_extrinsic", "extrinsic"):
        del data["options"][name]  # as a file written before these options existed
    path.write_text(json.dumps(data))
    from slameval import load_result

    saved = load_result(str(path))
    assert saved.options["estimate_extrinsic"] is False and saved.options["extrinsic"] is None
    del data["options"]["relation"]  # any other option lacking is still refused
    path.write_text(json.dumps(data))
    with pytest.raises(SlamevalError, match="options lacks relation"):
        load_result(str(path))


def test_the_orientation_covariances_follow_the_extrinsic():
    """An estimate drawn from its covariances, its body turned by X (covariances R_x^T C R_x):
    with X given, the NEES is that of a consistent estimator again."""
    from test_nees import assert_consistent, synthetic

    ref, p, q, pos_cov, rot_cov, stamps, _ = synthetic(4000, seed=1)
    q_x = _random_quat(np.random.default_rng(0), 25.0)
    from slameval.core.rotations import quat_to_matrix

    r_x = quat_to_matrix(q_x[None])[0]
    turned = Trajectory(p, quat_multiply(q, np.broadcast_to(q_x, q.shape)), stamps, position_cov=pos_cov,
                        orientation_cov=r_x.T @ rot_cov @ r_x)
    res = ape(ref, turned, align="se3", extrinsic=(0, 0, 0, *q_x))
    assert_consistent(res.nees)


def test_the_bench_takes_the_extrinsic_options(case_files, tmp_path):
    from slameval.runs import load_config, run_bench

    ref, est, truth = case_files
    given = ", ".join(repr(float(v)) for v in (*truth["t_x"], *truth["q_x"]))
    cfg = tmp_path / "b.yaml"
    cfg.write_text(f"sequences: {{fr1: {ref}}}\nalgorithms:\n  x: {{estimate: {est}}}\nmetrics:\n"
                   "  fitted: {type: ape, relation: rot, align: se3, estimate_offset: true, estimate_extrinsic: true}\n"
                   f"  given: {{type: ape, relation: rot, align: se3, extrinsic: [{given}]}}\n"
                   f"sync: {{offset: {truth['d']!r}}}\n")
    res = run_bench(load_config(str(cfg)), jobs=1, progress=False)
    got = {o.metric: o for o in res.outcomes}
    direct = ape(read_trajectory(ref), read_trajectory(est), relation="rot", align="se3", offset={"estimate": True},
                 estimate_extrinsic=True, sync=_sync(truth["d"]))
    assert got["fitted"].values["rmse"] == direct.stats.rmse
    assert got["fitted"].values["extrinsic_rotation_deg"] == direct.values()["extrinsic_rotation_deg"]
    assert got["given"].values["rmse"] < ROTATION_ATE_TOL_DEG


@pytest.mark.parametrize("plane", [[], ["--project-to-plane", "xy"]])
def test_save_aligned_holds_the_estimate_on_the_reference_body(case_files, capsys, tmp_path, plane):
    """The --save-aligned file, evaluated with --align none and no offset, gives the same
    rotation errors: it holds the estimate with X applied (also re-made for a planar ape)."""
    ref, est, _ = case_files
    saved = str(tmp_path / "aligned.txt")
    args = ["--relation", "rot", "--no-diagnosis", "--json"]
    assert main(["ape", ref, est, "--align", "se3", "--estimate-offset", "--estimate-extrinsic", *args, *plane,
                 "--save-aligned", saved]) == 0
    first = json.loads(capsys.readouterr().out)["stats"]
    assert main(["ape", ref, saved, *args, *plane]) == 0
    again = json.loads(capsys.readouterr().out)["stats"]
    assert again["rmse"] == pytest.approx(first["rmse"], rel=1e-6) and first["rmse"] < ROTATION_ATE_TOL_DEG


def test_rpe_estimates_the_clock_offset_as_ape_does(real):
    """rpe has ape's offset options (offset.estimate, offset.range): the same estimate, and
    with the extrinsic the offset fitted jointly."""
    from slameval import rpe

    ref = read_trajectory(real("freiburg1_xyz-groundtruth.txt"))
    est = Trajectory(ref.positions, ref.orientations_xyzw, ref.stamps_ns + np.int64(30_000_000))  # 30 ms late
    est = est.subset(np.arange(0, len(est), 5))
    by_ape = ape(ref, est, align="se3", offset={"estimate": True}, diagnosis=False).time_offset
    got = rpe(ref, est, align="se3", offset={"estimate": True}, delta=1.0, delta_unit="m")
    assert got.time_offset is not None and got.time_offset.applied
    assert got.time_offset.estimated_s == by_ape.estimated_s and abs(got.time_offset.estimated_s + 0.030) < 1e-3
    assert got.sync.offset == got.time_offset.estimated_s and got.values()["time_offset_s"] == got.sync.offset
    assert "time_offset" in got.to_dict() and "time_offset" not in rpe(ref, est, align="se3").to_dict()
