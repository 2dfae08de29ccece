"""The time offset estimate (slameval.core.time_offset, ``slameval offset``): known offsets on
synthetic runs, the demo's 4 ms lateness, the failures, and loose checks on real recordings."""

from __future__ import annotations

import dataclasses
import json
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from slameval.cli import main
from slameval.core.associate import SyncOptions
from slameval.core.errors import SlamevalError
from slameval.core.offset_options import OffsetOptions
from slameval.core.time_offset import TimeOffset, estimate_time_offset
from slameval.core.trajectory import Trajectory
from slameval.formats import detect_format, read_trajectory
from slameval.synthetic import make_pair

TOLERANCE_S = 0.002
# the error line names the option by its flag once an options class of the metrics declares it
RANGE_NAME = r"(--offset-range|`offset.range`)"


@settings(max_examples=12, deadline=None, derandomize=True)
@given(offset=st.floats(-0.5, 0.5), seed=st.integers(0, 10_000))
def test_known_offsets_are_found_within_2_ms(offset, seed):
    # make_pair stamps its estimate `offset` late: the offset to add is -offset
    ref, est, truth = make_pair(2000, time_offset_s=offset, noise_m=0.01, seed=seed)
    found = estimate_time_offset(ref, est)
    assert abs(found.estimated_s + truth.time_offset_s) < TOLERANCE_S
    assert abs(found.coarse_s + truth.time_offset_s) < 1 / 20  # within the estimate's period
    assert found.rmse_m < found.rmse_start_m or abs(offset) < 0.01


def test_the_interval_covers_the_truth_about_95_times_in_100():
    offsets = np.random.default_rng(12).uniform(-0.5, 0.5, size=20)
    covered = 0
    for seed, offset in enumerate(offsets.tolist()):
        ref, est, _ = make_pair(2000, time_offset_s=offset, seed=100 + seed)
        lo, hi = estimate_time_offset(ref, est).ci95_s
        covered += lo <= -offset <= hi
    assert covered >= 17  # P(at most 16 of 20) = 1.6 % for a true 95 % interval


@settings(max_examples=4, deadline=None, derandomize=True)
@given(offset=st.floats(-0.5, 0.5), seed=st.integers(0, 10_000))
def test_an_estimate_denser_than_the_reference(offset, seed):
    # 50 Hz estimate, 20 Hz reference: the reference is still the one interpolated
    ref, est, _ = make_pair(5000, ref_rate_hz=20.0, est_rate_hz=50.0, time_offset_s=offset, seed=seed)
    assert abs(estimate_time_offset(ref, est).estimated_s + offset) < TOLERANCE_S


def test_scaled_estimate_with_sim3():
    ref, est, _ = make_pair(2000, time_offset_s=-0.2, seed=3)
    mono = Trajectory(0.4 * est.positions, est.orientations_xyzw, est.stamps_ns)
    assert abs(estimate_time_offset(ref, mono, align="sim3").estimated_s - 0.2) < TOLERANCE_S


def test_the_search_is_centred_on_the_given_offset():
    ref, est, _ = make_pair(2000, time_offset_s=0.8, seed=1)
    found = estimate_time_offset(ref, est, offset_range=0.02, sync=SyncOptions(offset=-0.79))
    assert abs(found.estimated_s + 0.8) < TOLERANCE_S and found.start_s == -0.79 and found.range_s == 0.02
    assert found.correlation is None  # a range this narrow needs no coarse search


def test_an_offset_beyond_the_range_is_an_error_not_a_number():
    ref, est, _ = make_pair(2000, time_offset_s=0.8, seed=1)
    with pytest.raises(SlamevalError, match="at the end of the search.*`offset.range`"):
        estimate_time_offset(ref, est, offset_range=0.5)
    assert abs(estimate_time_offset(ref, est, offset_range=2.0).estimated_s + 0.8) < TOLERANCE_S


@pytest.mark.parametrize("n", [400, 2000])
def test_a_huge_range_is_clipped_to_the_offsets_where_the_runs_can_overlap(n):
    # 1e9 s would be a lag grid of 4e10 steps: clipped to the spans' overlap, it finds what a range of 2 s finds
    # (and not one of the near-repeats of make_pair's 60 s loop, which short overlaps of the runs would match)
    ref, est, _ = make_pair(n, time_offset_s=0.8, seed=1)
    huge, near = estimate_time_offset(ref, est, offset_range=1e9), estimate_time_offset(ref, est, offset_range=2.0)
    assert abs(huge.estimated_s + 0.8) < 0.01 and huge.range_s == 1e9
    assert huge.estimated_s == pytest.approx(near.estimated_s, abs=1e-4)
    far = Trajectory(est.positions, est.orientations_xyzw, est.stamps_ns + 10**18)  # 1e9 s later
    with pytest.raises(SlamevalError, match="overlap over no time.*`offset.range`"):
        estimate_time_offset(ref, far, offset_range=1e8)


@pytest.mark.parametrize("command, extra", [("offset", []), ("ape", ["--align", "se3", "--estimate-offset"])])
def test_cli_huge_range(synthetic, capsys, command, extra):
    args = [command, synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt"), *extra, "--json"]
    found = []
    for width in ("1e9", "1"):
        assert main([*args, "--offset-range", width]) == 0
        out = json.loads(capsys.readouterr().out)
        found.append(out if command == "offset" else out["time_offset"])
    assert found[0]["range_s"] == 1e9 and found[1]["range_s"] == 1.0
    assert found[0]["estimated_s"] == pytest.approx(found[1]["estimated_s"], abs=1e-5)
    assert main([*args[:-1], "--offset-range", "1e8", "--offset", "3e8"]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and re.search("overlap over no time.*--offset-range", err), err


def test_failures_name_the_option():
    ref, est, _ = make_pair(400, time_offset_s=0.0)
    far = Trajectory(est.positions, est.orientations_xyzw, est.stamps_ns + 1000 * 10**9)
    with pytest.raises(SlamevalError, match="overlap over no time.*`offset.range`"):
        estimate_time_offset(ref, far)
    still = Trajectory(np.zeros((len(est), 3)), None, est.stamps_ns)
    with pytest.raises(SlamevalError, match="no motion"):
        estimate_time_offset(ref, still)
    with pytest.raises(SlamevalError, match="at least 20 poses"):
        estimate_time_offset(ref, est.subset(np.arange(10)))
    with pytest.raises(SlamevalError, match="timestamps"):
        estimate_time_offset(ref, Trajectory(est.positions))
    with pytest.raises(SlamevalError, match="`offset.range` must be positive"):
        estimate_time_offset(ref, est, offset_range=0.0)
    with pytest.raises(SlamevalError, match="`align.method` origin"):
        estimate_time_offset(ref, est, align="origin")


def test_result_dict_and_applied():
    ref, est, _ = make_pair(600, seed=2)
    found = estimate_time_offset(ref, est)
    d = found.to_dict()
    assert {"estimated_s", "ci95_s", "applied"} <= set(d) and d["applied"] is False
    assert d["ci95_s"] == list(found.ci95_s) and d["ci95_s"][0] < d["estimated_s"] < d["ci95_s"][1]
    assert dataclasses.replace(found, applied=True).to_dict()["applied"] is True
    assert json.loads(json.dumps(d)) == d
    assert OffsetOptions().range == 1.0 and OffsetOptions().estimate is False


def test_the_demo_estimate_is_4_ms_late(tmp_path, capsys):
    assert main(["demo", str(tmp_path / "d"), "-q"]) == 0
    capsys.readouterr()
    gt, est = str(tmp_path / "d" / "groundtruth.txt"), str(tmp_path / "d" / "estimate.txt")
    assert main(["offset", gt, est, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert abs(out["estimated_s"] + 0.004) < TOLERANCE_S
    assert out["ci95_s"][0] <= -0.004 <= out["ci95_s"][1] and out["applied"] is False
    assert out["ref"]["n"] == 10001 and out["est"]["format"] == "tum"
    assert main(["offset", gt, est]) == 0
    text = capsys.readouterr().out
    line = re.match(r"offset: ([-+]\d\.\d{5}) s \(95 % ([-+]\d\.\d{5}) \.\. ([-+]\d\.\d{5})\), add it to the "
                    r"estimate's stamps \(--offset (-?\d\.\d{5})\); RMSE (\d\.\d{4}) m at it, (\d\.\d{4}) m at 0\n",
                    text)
    assert line, text
    assert float(line.group(1)) == pytest.approx(out["estimated_s"], abs=1e-5) == float(line.group(4))
    assert float(line.group(5)) == pytest.approx(out["rmse_m"], abs=1e-4)


@pytest.mark.parametrize("flags, message", [
    (["--offset-range", "0"], RANGE_NAME + " must be positive, got 0.0"),
    (["--offset", "1000"], r"overlap over no time at best .* give a larger " + RANGE_NAME),
])
def test_cli_bad_range_is_one_line_exit_2(synthetic, capsys, flags, message):
    status = main(["offset", synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt"), *flags])
    out, err = capsys.readouterr()
    assert status == 2 and out == ""
    assert len(err.splitlines()) == 1 and re.match(r"slameval: error: .*" + message, err), err


def test_cli_fixture_with_a_reference_dropout(synthetic, capsys):
    # the committed TUM pair: 20 Hz reference with a 1 s dropout, 10 Hz estimate 4 ms late +- 2 ms jitter
    assert main(["offset", synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["ci95_s"][0] <= -0.004 <= out["ci95_s"][1] and abs(out["estimated_s"] + 0.004) < 0.005


@pytest.mark.parametrize("ref_name, est_name", [
    ("freiburg1_xyz-groundtruth.txt", "freiburg1_xyz-rgbdslam.txt"),
    ("fr2_desk_groundtruth.txt", "fr2_desk_ORB.txt"),
    ("V102_groundtruth.csv", "V102.txt"),
])
def test_real_recordings_have_small_offsets(real, ref_name, est_name):
    ref = read_trajectory(real(ref_name), detect_format(real(ref_name)))
    est = read_trajectory(real(est_name), detect_format(real(est_name)))
    found = {a: estimate_time_offset(ref, est, align=a) for a in ("se3", "sim3")}
    for o in found.values():
        assert isinstance(o, TimeOffset)
        assert abs(o.estimated_s) < 0.05 and o.ci95_s[1] - o.ci95_s[0] < 0.05
    # the two fits agree within their intervals
    assert found["se3"].ci95_s[0] <= found["sim3"].estimated_s <= found["se3"].ci95_s[1]


def test_equal_stamps_are_an_error():
    # a reference whose stamps are all equal spans no time: the overlap check says so
    ref, est, _ = make_pair(400, time_offset_s=0.0)
    frozen = Trajectory(est.positions, est.orientations_xyzw, np.full(len(est), est.stamps_ns[0]))
    with pytest.raises(SlamevalError, match="overlap over no time"):
        estimate_time_offset(frozen, est)
