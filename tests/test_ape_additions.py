"""What ape adds to evo's result: planar ATE (evo's numbers), the breakdown, the RMSE's
interval, the diagnosis, the estimated time offset and the NEES, through the API and the CLI."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

import slameval
from slameval.cli import main
from slameval.core.associate import SyncOptions
from slameval.core.trajectory import Trajectory
from slameval.metrics.absolute import ApeOptions
from slameval.synthetic import make_pair

# evo_ape tum fr2_desk_groundtruth.txt fr2_desk_ORB.txt -a -r RELATION --project_to_plane PLANE (evo 1.38.1)
EVO_PLANAR = {
    ("xy", "trans"): 0.007249, ("xy", "rot"): 0.486929, ("xy", "full"): 0.014036,
    ("xz", "trans"): 0.005660, ("xz", "rot"): 0.347269, ("xz", "full"): 0.010271,
    ("yz", "trans"): 0.006874, ("yz", "rot"): 0.801987, ("yz", "full"): 0.020955,
}


@pytest.mark.parametrize(("plane", "relation"), sorted(EVO_PLANAR))
def test_planar_ate_equals_evo(real, plane: str, relation: str) -> None:
    ref = slameval.read_trajectory(real("fr2_desk_groundtruth.txt"))
    est = slameval.read_trajectory(real("fr2_desk_ORB.txt"))
    res = slameval.ape(ref, est, align="se3", relation=relation, project_to_plane=plane, diagnosis=False)
    assert res.stats.rmse == pytest.approx(EVO_PLANAR[(plane, relation)], abs=5e-7)
    assert res.to_dict()["projected_to"] == plane


def test_planar_sim3_rot_equals_evo(real) -> None:
    # evo_ape tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-rgbdslam.txt -as --project_to_plane xz -r angle_deg
    ref = slameval.read_trajectory(real("freiburg1_xyz-groundtruth.txt"))
    est = slameval.read_trajectory(real("freiburg1_xyz-rgbdslam.txt"))
    res = slameval.ape(ref, est, align="sim3", relation="rot", project_to_plane="xz")
    assert res.stats.rmse == pytest.approx(1.137637, abs=5e-7)


def test_breakdown_components_recompose_the_errors() -> None:
    ref, est, _ = make_pair(500, seed=3)
    res = slameval.ape(ref, est, align="se3")
    parts = res.breakdown()
    np.testing.assert_allclose(np.sqrt(parts["x"] ** 2 + parts["y"] ** 2 + parts["z"] ** 2), res.errors, rtol=1e-12)
    rot = slameval.ape(ref, est, align="se3", relation="rot")
    # a small rotation error: its angle is the norm of its roll, pitch, yaw to first order
    rpy = np.c_[parts["roll"], parts["pitch"], parts["yaw"]]
    np.testing.assert_allclose(np.linalg.norm(rpy, axis=1), rot.errors, rtol=2e-2, atol=1e-4)
    d = res.to_dict()["breakdown"]
    assert set(d) == {"x", "y", "z", "roll", "pitch", "yaw"}
    assert d["z"]["rmse"] == pytest.approx(float(np.sqrt(np.mean(parts["z"] ** 2))))


def test_interval_and_diagnosis_in_the_result() -> None:
    ref, est, truth = make_pair(2000, seed=0, jump_m=0.3)  # the demo's pair
    res = slameval.ape(ref, est, align="se3", ci=95)
    lo, hi = res.rmse_ci
    assert lo < res.stats.rmse < hi
    d = res.to_dict()
    assert d["stats"]["rmse_ci"] == [lo, hi] and d["stats"]["ci_level"] == 95
    assert res.values()["rmse_ci_lo"] == lo
    assert d["diagnosis"]["dominant"] == "jumps" and d["diagnosis"]["explained"]["jumps"] > 0.5
    (jump,) = d["diagnosis"]["jumps"]  # make_pair's jump, and no other
    assert abs(jump["t_s"] - truth.jump_time_s) < 0.1 and jump["size_m"] == pytest.approx(0.3, abs=0.03)
    assert jump["stamp_s"] == pytest.approx(ref.stamps_ns[0] / 1e9 + jump["t_s"] + truth.time_offset_s, abs=1e-6)
    again = slameval.ape(ref, est, align="se3", ci=95)
    assert again.rmse_ci == res.rmse_ci  # the fixed default seed
    assert slameval.ape(ref, est, align="se3", diagnosis=False).to_dict().get("diagnosis") is None


def test_estimated_offset_is_applied() -> None:
    ref, est, _ = make_pair(2000, seed=0)  # the estimate is 4 ms late: the offset to add is -0.004 s
    res = slameval.ape(ref, est, align={"method": "se3"}, offset={"estimate": True})
    assert res.time_offset is not None and res.time_offset.applied
    assert res.time_offset.estimated_s == pytest.approx(-0.004, abs=0.002)
    assert res.sync.offset == res.time_offset.estimated_s
    plain = slameval.ape(ref, est, align="se3", sync=SyncOptions(offset=res.time_offset.estimated_s))
    assert plain.stats.rmse == res.stats.rmse
    assert res.to_dict()["time_offset"]["applied"] is True


def test_nees_of_an_estimate_drawn_from_its_covariances() -> None:
    rng = np.random.default_rng(5)
    n = 3000
    ref = Trajectory(np.cumsum(rng.normal(size=(n, 3)), axis=0), np.tile([0.0, 0, 0, 1], (n, 1)),
                     np.arange(n, dtype=np.int64) * 10_000_000)
    a = rng.normal(size=(n, 3, 3)) * 0.05
    cov = a @ np.swapaxes(a, 1, 2) + 1e-4 * np.eye(3)
    noise = np.einsum("nij,nj->ni", np.linalg.cholesky(cov), rng.normal(size=(n, 3)))
    est = Trajectory(ref.positions + noise, ref.orientations_xyzw, ref.stamps_ns, position_cov=cov)
    res = slameval.ape(ref, est, align="none")
    got = res.to_dict()["nees"]["position"]
    assert got["mean"] == pytest.approx(3.0, rel=0.1)
    assert got["frac_outside_95"] == pytest.approx(0.05, abs=0.015)
    assert res.values()["nees_position_mean"] == got["mean"]


def test_cli_prints_the_additions(synthetic, capsys) -> None:
    args = ["ape", synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt"), "--align", "se3"]
    assert main(args + ["--ci", "95", "--estimate-offset", "--project-to-plane", "xy"]) == 0
    out = capsys.readouterr().out
    assert "projected to the xy plane" in out and "95 % interval" in out and "time offset: estimated" in out
    assert "diagnosis:" in out
    assert main(args + ["--json", "--ci", "95"]) == 0
    obj = json.loads(capsys.readouterr().out)
    api = slameval.ape(slameval.read_trajectory(args[1]), slameval.read_trajectory(args[2]), align="se3", ci=95)
    assert obj["stats"]["rmse_ci"] == list(api.rmse_ci) and obj["diagnosis"] == api.diagnosis.to_dict()
    assert obj["breakdown"]["z"]["rmse"] == pytest.approx(float(np.sqrt(np.mean(api.breakdown()["z"] ** 2))))
    assert main(args + ["--ci", "100"]) == 2
    assert "--ci" in capsys.readouterr().err


@pytest.mark.parametrize(("name", "value", "companion", "message"), [
    ("offset", {"range": 0.5}, {"offset": {"estimate": True, "range": 0.5}},
     "`offset.range` is the half-width of the offset estimate's search, which is off: give `offset.estimate` too"),
    ("seed", 5, {"ci": 95.0},
     "`seed` is the random seed of the RMSE interval's bootstrap, which is off: give `ci` too"),
])
def test_an_option_without_its_companion_is_an_error(name, value, companion, message) -> None:
    with pytest.raises(slameval.SlamevalError, match=message):
        ApeOptions(**{name: value})
    given = ApeOptions(**{name: value, **companion})
    assert (given.offset.range == 0.5) if name == "offset" else (given.seed == value)
    # the default given explicitly cannot be told from no value, and changes nothing: accepted
    assert ApeOptions(offset={"range": 1.0}) == ApeOptions() and ApeOptions(seed=ApeOptions().seed) == ApeOptions()


@pytest.mark.parametrize(("flags", "message"), [
    (["--offset-range", "0.5"], "--offset-range is the half-width .* give --estimate-offset too, or leave "
                                "--offset-range out"),
    (["--seed", "5"], "--seed is the random seed .* give --ci too, or leave --seed out"),
])
def test_cli_an_option_without_its_companion_is_exit_2(synthetic, capsys, flags, message) -> None:
    assert main(["ape", synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt"), *flags]) == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.splitlines()) == 1 and re.match("slameval: error: " + message, err), err


def test_the_bench_title_names_every_option_that_shapes_the_result() -> None:
    from slameval.core.options import options_dict
    from slameval.metrics.registry import METRICS

    describe = METRICS["ape"].describe
    assert describe(options_dict(ApeOptions())) == "APE trans, align none"
    full = ApeOptions(align={"method": "se3", "t_start": 2.0, "skip": 1.5, "first": 40, "robust": "cauchy",
                             "robust_scale": 0.1}, project_to_plane="xy", offset={"estimate": True, "range": 0.5})
    assert describe(options_dict(full)) == ("APE trans, align se3, window 2 s .. end, first 1.5 s skipped, "
                                            "first 40 poses, robust cauchy (scale 0.1 m), planar xy, offset estimated")


def test_the_cli_fit_line_says_the_window_as_the_bench_title(synthetic, capsys) -> None:
    args = ["ape", synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt"), "--align", "se3",
            "--align-t-start", "3", "--align-t-end", "10", "--align-first", "30", "-q"]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert ("  alignment fit: window 3 s .. 10 s, first 30 poses (from the reference's first stamp): 30 of the 190 "
            "matched poses, spanning 3 .. ") in out
