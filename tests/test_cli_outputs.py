"""The metric commands' outputs and repeated options (issue 14, points 1, 3 and 9 on the command
line): --save-results read back by ``slameval table`` and ``slameval.load_result`` with the
numbers --json prints, --save-aligned re-evaluated with --align none to the same numbers,
repeated --delta and --est-topic (one result each), --label, --duplicates and
--ignore-covariances, --no-NAME for an option on by default, and a single-valued option given
twice."""

from __future__ import annotations

import argparse
import csv
import io
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

import slameval
from slameval import ape, read_trajectory, rpe
from slameval.cli import build_parser, main
from slameval.cli.options import add_options, command_flag, field_flags, options_from, with_flags
from slameval.core.errors import SlamevalWarning
from slameval.core.options import check_options, option, option_paths
from slameval.metrics.registry import COUNT_KEYS, METRICS

DATA = Path(__file__).resolve().parent / "data"
GT, EST, DRIFT = (str(DATA / n) for n in ("tum_groundtruth.txt", "tum_estimate.txt", "tum_estimate_drift.txt"))
KGT, KEST, KTIMES = (str(DATA / n) for n in ("kitti_groundtruth.txt", "kitti_estimate.txt", "kitti_times.txt"))
BAG = str(DATA / "poses.bag")


def run_json(capsys, *argv: str) -> dict:
    assert main([*argv, "--json", "-q"]) == 0
    out: dict = json.loads(capsys.readouterr().out)
    return out


def fails(capsys, *argv: str) -> str:
    """The one error line of a command that must exit 2 without output."""
    assert main(list(argv)) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.count("\n") == 1
    return captured.err


# ------------------------------------------------------------------------------------ --save-results


@pytest.mark.parametrize("argv", [
    ["ape", GT, EST, "--align", "se3"],
    ["rpe", GT, EST, "--delta", "1", "--delta-unit", "m", "--align", "sim3"],
    ["rel", GT, EST],
    ["kitti", KGT, KEST],
])
def test_save_results_round_trip_through_load_result_and_table(argv, tmp_path, capsys):
    out = str(tmp_path / "r.json")
    shown = run_json(capsys, *argv, "--save-results", out)
    saved = slameval.load_result(out)
    assert saved.kind == argv[0] and saved.raw["result"]["stats" if argv[0] in ("ape", "rpe") else "metric"] == \
        shown["stats" if argv[0] in ("ape", "rpe") else "metric"]
    assert saved.raw["result"] == json.loads(json.dumps(shown))  # what --json printed, as it printed it
    assert saved.label == ("kitti_estimate.txt" if argv[0] == "kitti" else "tum_estimate.txt")
    assert saved.inputs[0]["est"]["path"] == argv[2] and len(saved.inputs[0]["est"]["sha256"]) == 64
    if argv[0] in ("ape", "rpe"):
        assert saved.stats == shown["stats"] and len(saved.errors) == shown["stats"]["n"]
    assert main(["table", out, "--format", "csv"]) == 0
    row = next(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    assert row["metric"] == argv[0] and row["label"] == saved.label
    if argv[0] in ("ape", "rpe"):
        assert float(row["rmse"]) == shown["stats"]["rmse"] and int(row["n"]) == shown["stats"]["n"]


def test_save_results_of_several_estimates_one_file_each_with_labels(tmp_path, capsys):
    out = tmp_path / "r.json"
    shown = run_json(capsys, "ape", GT, EST, DRIFT, "--align", "se3", "--save-results", str(out),
                     "--label", "ORB", "--label", "drifting")["results"]
    files = [tmp_path / "r_1_ORB.json", tmp_path / "r_2_drifting.json"]
    assert sorted(tmp_path.iterdir()) == files
    assert [r["est"]["label"] for r in shown] == ["ORB", "drifting"]
    for f, r in zip(files, shown):
        s = slameval.load_result(str(f))
        assert s.label == r["est"]["label"] and s.stats["rmse"] == r["stats"]["rmse"]
    assert main(["table", *map(str, files), "--format", "json"]) == 0
    rows = json.loads(capsys.readouterr().out)["results"]
    assert [(r["label"], r["rmse"]) for r in rows] == [(r["est"]["label"], r["stats"]["rmse"]) for r in shown]


def test_save_results_is_checked_before_anything_is_read(tmp_path, capsys):
    err = fails(capsys, "ape", GT, EST, "--save-results", EST)
    assert "--save-results" in err and "tum_estimate.txt" in err
    err = fails(capsys, "ape", GT, EST, "--save-results", str(tmp_path / "a.json"), "--save-errors",
                str(tmp_path / "a.json"))
    assert "--save-errors and --save-results write the same file" in err
    err = fails(capsys, "ape", GT, EST, DRIFT, "--save-results", "-")
    assert "--save-results writes one file per estimate (2 estimates)" in err
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------------------------ --save-aligned


@pytest.mark.parametrize(("ref", "est", "align", "to", "extra"), [
    (GT, EST, "se3", None, []),
    (GT, str(DATA / "tum_keyframes_mono.txt"), "sim3", None, []),
    (GT, EST, "sim3", "euroc", []),
    (KGT, KEST, "se3", None, []),
    (KGT, KEST, "sim3", None, ["--ref-times", KTIMES, "--est-times", KTIMES]),
])
def test_save_aligned_then_align_none_gives_the_same_numbers(ref, est, align, to, extra, tmp_path, capsys):
    out = str(tmp_path / "aligned.txt")
    first = run_json(capsys, "ape", ref, est, "--align", align, "--save-aligned", out, *extra,
                     *(["--to", to] if to else []))
    written = read_trajectory(out)
    assert len(written) == first["stats"]["n"]
    again = run_json(capsys, "ape", ref, out, "--align", "none", *extra)  # KITTI: the same times files
    for k in ("rmse", "mean", "median", "max", "min"):
        assert again["stats"][k] == pytest.approx(first["stats"][k], rel=1e-9, abs=1e-12)
    assert again["stats"]["n"] == first["stats"]["n"]


@pytest.fixture
def shifted(tmp_path):
    """The estimate with its stamps 0.3 s late (another clock)."""
    out = tmp_path / "shifted.txt"
    rows = [line.split() for line in Path(EST).read_text().splitlines() if line.strip() and not line.startswith("#")]
    out.write_text("".join(" ".join([f"{float(r[0]) + 0.3:.6f}", *r[1:]]) + "\n" for r in rows))
    return str(out)


@pytest.mark.parametrize(("first", "again"), [
    (["--estimate-offset"], []),
    (["--offset", "-0.3"], []),
    (["--offset", "-0.3", "--project-to-plane", "xy"], ["--project-to-plane", "xy"]),
    (["--estimate-offset", "--project-to-plane", "xz"], ["--project-to-plane", "xz"]),
])
def test_save_aligned_of_an_offset_or_planar_ape_gives_the_same_numbers(shifted, first, again, tmp_path, capsys):
    """The file holds the 3-D aligned poses on the reference's clock: --align none without the
    offset (and with --project-to-plane again) gives the numbers of the first evaluation."""
    out = str(tmp_path / "aligned.txt")
    res = run_json(capsys, "ape", GT, shifted, "--align", "se3", *first, "--save-aligned", out)
    assert res["sync"]["offset"] != 0 and res["stats"]["n"] > 150
    written = read_trajectory(out)
    matched = read_trajectory(shifted).stamps_ns
    assert written.stamps_ns is not None and matched is not None
    shift = round(res["sync"]["offset"] * 1e9)
    assert np.isin(written.stamps_ns - shift, matched).all()  # the estimate's stamps + the offset, exactly
    if "--project-to-plane" in first:
        axis = {"xy": 2, "xz": 1}[again[1]]
        assert np.ptp(written.positions[:, axis]) > 0.01  # not projected
    back = run_json(capsys, "ape", GT, out, "--align", "none", *again)
    assert back["sync"]["n_matched"] == res["sync"]["n_matched"]
    for k in ("rmse", "mean", "median", "max", "min"):
        assert back["stats"][k] == pytest.approx(res["stats"][k], rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("to", ["tum", "euroc"])
def test_save_aligned_of_an_estimate_without_stamps_as_tum_or_euroc_is_exit_2(to, tmp_path, capsys):
    out = tmp_path / "a.txt"
    assert fails(capsys, "ape", KGT, KEST, "--save-aligned", str(out), "--to", to) == (
        f"slameval: error: {KEST}: --save-aligned as {to}: the estimate has no stamps (a KITTI file without times); "
        "write it as kitti (--to kitti), or give --est-times\n")
    assert not out.exists()
    assert main(["ape", KGT, KEST, "--save-aligned", str(out), "--to", to, "--ref-times", KTIMES, "--est-times",
                 KTIMES, "-q"]) == 0
    written = read_trajectory(str(out), to)
    # not aligned: the estimate's poses as given, at the stamps of the times file
    assert np.array_equal(written.stamps_ns, np.round(np.loadtxt(KTIMES) * 1e9).astype(np.int64))
    np.testing.assert_allclose(written.positions, np.loadtxt(KEST).reshape(-1, 3, 4)[:, :, 3], rtol=0, atol=1e-9)


def test_rpe_save_aligned_keeps_the_sim3_scale(tmp_path, capsys):
    mono = str(DATA / "tum_keyframes_mono.txt")
    out = str(tmp_path / "aligned.txt")
    first = run_json(capsys, "rpe", GT, mono, "--align", "sim3", "--delta", "1", "--delta-unit", "m",
                     "--save-aligned", out)
    again = run_json(capsys, "rpe", GT, out, "--delta", "1", "--delta-unit", "m")
    assert again["stats"]["rmse"] == pytest.approx(first["stats"]["rmse"], rel=1e-9)
    assert again["n_pairs"] == first["n_pairs"]


def test_save_aligned_one_file_per_estimate(tmp_path, capsys):
    out = tmp_path / "al.txt"
    res = run_json(capsys, "ape", GT, EST, DRIFT, "--align", "se3", "--save-aligned", str(out))["results"]
    files = [tmp_path / "al_1_tum_estimate.txt", tmp_path / "al_2_tum_estimate_drift.txt"]
    assert sorted(tmp_path.iterdir()) == files
    for f, r in zip(files, res):
        assert len(read_trajectory(str(f))) == r["stats"]["n"]


# ------------------------------------------------------------------------------------ repeated --delta


def test_repeated_delta_gives_one_result_per_delta(tmp_path, capsys):
    base = ["rpe", GT, EST, DRIFT, "--delta-unit", "m", "--align", "se3"]
    both = run_json(capsys, *base, "--delta", "1", "--delta", "2")["results"]
    assert [(r["est"]["label"], r["delta"]) for r in both] == [
        ("tum_estimate.txt", 1.0), ("tum_estimate.txt", 2.0), ("tum_estimate_drift.txt", 1.0),
        ("tum_estimate_drift.txt", 2.0)]
    for d in (1, 2):
        alone = run_json(capsys, *base, "--delta", str(d))["results"]
        assert [r["stats"] for r in alone] == [r["stats"] for r in both if r["delta"] == d]
    ref, est = read_trajectory(GT), read_trajectory(EST)
    assert both[1]["stats"]["rmse"] == rpe(ref, est, delta=2, delta_unit="m", align="se3").stats.rmse
    assert main([*base, "--delta", "1", "--delta", "2"]) == 0
    text = capsys.readouterr().out
    assert "for deltas 1, 2 m" in text
    rows = [line.split()[:4] for line in text.splitlines() if line.startswith("tum_estimate") and "(" not in line]
    assert rows == [["tum_estimate.txt", "delta", "1", "m"], ["tum_estimate.txt", "delta", "2", "m"],
                    ["tum_estimate_drift.txt", "delta", "1", "m"], ["tum_estimate_drift.txt", "delta", "2", "m"]]
    out = tmp_path / "r.json"
    assert main([*base[:3], "--delta-unit", "m", "--delta", "1", "--delta", "2", "--save-results", str(out), "-q"]) == 0
    capsys.readouterr()
    saved = [slameval.load_result(str(tmp_path / f"r_{i}_tum_estimate_delta_{d}_m.json")) for i, d in ((1, 1), (2, 2))]
    assert [s.label for s in saved] == ["tum_estimate.txt delta 1 m", "tum_estimate.txt delta 2 m"]
    assert [s.raw["result"]["delta"] for s in saved] == [1.0, 2.0]


def test_a_bad_repeated_delta_names_the_flag(capsys):
    assert "--delta must be positive, got -2.0" in fails(capsys, "rpe", GT, EST, "--delta", "1", "--delta", "-2")


@pytest.mark.parametrize(("argv", "line"), [
    (["rpe", GT, EST, "--delta", "1", "--delta", "2", "--delta", "1.0"], "--delta 1 is given twice"),
    (["ape", BAG, BAG, "--ref-topic", "groundtruth", "--est-topic", "estimate", "--est-topic", "estimate"],
     "--est-topic estimate is given twice"),
    (["ape", GT, EST, DRIFT, "--label", "a", "--label", "a"], "--label a is given twice"),
])
def test_a_value_repeated_is_exit_2_naming_it(argv, line, tmp_path, capsys):
    saved = tmp_path / "r.json"
    assert fails(capsys, *argv, "--save-results", str(saved)) == f"slameval: error: {line}: give each value once\n"
    assert not saved.exists()


# ------------------------------------------------------------------------------------ --est-topic, --label


def test_two_topics_of_one_bag_are_two_estimates(capsys):
    both = run_json(capsys, "ape", BAG, BAG, "--ref-topic", "groundtruth", "--est-topic", "estimate",
                    "--est-topic", "groundtruth", "--align", "se3")["results"]
    assert [r["est"]["label"] for r in both] == ["poses.bag:estimate", "poses.bag:groundtruth"]
    assert [r["est"]["topic"] for r in both] == ["estimate", "groundtruth"]
    alone = run_json(capsys, "ape", BAG, BAG, "--ref-topic", "groundtruth", "--est-topic", "estimate", "--align", "se3")
    assert alone["stats"] == both[0]["stats"] and alone["est"]["label"] == "poses.bag:estimate"
    assert both[1]["stats"]["max"] < 1e-9  # the reference against itself


def test_topics_apply_to_every_est_in_order(capsys):
    res = run_json(capsys, "ape", BAG, BAG, BAG, "--ref-topic", "groundtruth", "--est-topic", "estimate",
                   "--est-topic", "groundtruth", "--label", "a", "--label", "b", "--label", "c", "--label", "d")
    assert [(r["est"]["label"], r["est"]["topic"]) for r in res["results"]] == [
        ("a", "estimate"), ("b", "groundtruth"), ("c", "estimate"), ("d", "groundtruth")]


def test_real_bag_orb_and_sptam_side_by_side(real, tmp_path, capsys):
    bag = real("ROS_example.bag")
    base = ["ape", bag, bag, "--ref-topic", "groundtruth", "--align", "sim3"]
    both = run_json(capsys, *base, "--est-topic", "ORB-SLAM", "--est-topic", "S-PTAM",
                    "--save-results", str(tmp_path / "r.json"))["results"]
    for topic, r in zip(("ORB-SLAM", "S-PTAM"), both):
        alone = run_json(capsys, *base, "--est-topic", topic)
        assert alone["stats"] == r["stats"] and r["est"]["label"] == f"ROS_example.bag:{topic}"
    assert both[0]["stats"]["n"] != both[1]["stats"]["n"]  # two different estimators, not one twice
    files = sorted(str(p) for p in tmp_path.iterdir())
    assert [Path(f).name for f in files] == ["r_1_ROS_example_ORB-SLAM.json", "r_2_ROS_example_S-PTAM.json"]
    assert main(["table", *files, "--format", "csv"]) == 0
    rows = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    assert [(r["label"], float(r["rmse"])) for r in rows] == [(r["est"]["label"], r["stats"]["rmse"]) for r in both]


def test_label_names_the_estimate_in_text_and_json(capsys):
    assert main(["rpe", GT, EST, "--label", "mine", "-q"]) == 0
    text = capsys.readouterr().out
    assert f"mine ({EST}):" in text and any(line.startswith("mine ") for line in text.splitlines()[-3:])
    assert run_json(capsys, "rel", GT, EST, "--label", "mine")["est"]["label"] == "mine"
    k = run_json(capsys, "kitti", KGT, KEST, "--label", "orb")
    assert k["inputs"][0]["est"]["label"] == "orb"


def test_default_labels_are_paths_where_file_names_repeat(tmp_path, capsys):
    (tmp_path / "a").mkdir()
    copy = tmp_path / "a" / "tum_estimate.txt"
    copy.write_bytes(Path(EST).read_bytes())
    res = run_json(capsys, "ape", GT, EST, str(copy))["results"]
    assert [r["est"]["label"] for r in res] == [EST, str(copy)]


def test_label_count_mismatch_is_exit_2(capsys):
    assert fails(capsys, "ape", GT, EST, DRIFT, "--label", "one") == (
        "slameval: error: --label given 1 time for 2 estimates (2 EST): give one per estimate, in order, or none\n")
    assert fails(capsys, "ape", BAG, BAG, "--ref-topic", "groundtruth", "--est-topic", "estimate", "--est-topic",
                 "groundtruth", "--label", "a", "--label", "b", "--label", "c") == (
        "slameval: error: --label given 3 times for 2 estimates (1 EST x 2 --est-topic): give one per estimate, "
        "in order, or none\n")


@pytest.mark.parametrize("argv", [
    ["ape", GT, EST, "--max-dt", "0.1", "--max-dt", "0.2"],
    ["ape", GT, EST, "--align", "se3", "--align", "sim3"],
    ["rpe", GT, EST, "--ref-format", "tum", "--ref-format", "euroc"],
    ["kitti", KGT, KEST, "--est-topic", "a", "--est-topic", "b"],
    ["kitti", KGT, KEST, "--label", "a", "--label", "b"],
    ["ape", GT, EST, "--duplicates", "last", "--duplicates", "first"],
])
def test_a_single_valued_option_given_twice_is_exit_2(argv, capsys):
    flag = argv[3]
    assert fails(capsys, *argv) == f"slameval: error: {flag} was given twice; it takes one value " \
                                   f"(see: slameval {argv[0]} --help)\n"


# ------------------------------------------------------------------------------------ --duplicates


@pytest.mark.parametrize("mode", ["keep", "first", "last"])
def test_duplicates_reads_as_the_api(repeated_stamps, mode, capsys):
    ref_path, est_path = repeated_stamps
    shown = run_json(capsys, "ape", ref_path, est_path, "--duplicates", mode)
    with pytest.warns(SlamevalWarning, match="repeat the timestamp"):
        want = ape(read_trajectory(ref_path, duplicates=mode), read_trajectory(est_path, duplicates=mode))
    assert shown["stats"]["rmse"] == want.stats.rmse and shown["ref"]["n"] == {"keep": 7}.get(mode, 5)
    if mode == "first":
        assert run_json(capsys, "ape", ref_path, est_path, "--drop-duplicates")["stats"] == shown["stats"]


def test_duplicates_last_in_convert(repeated_stamps, tmp_path, capsys):
    out = tmp_path / "out.txt"
    assert main(["convert", repeated_stamps[0], str(out), "--duplicates", "last", "-q"]) == 0
    assert read_trajectory(str(out)).positions[:, 0].tolist() == [0, 2, 3, 5, 6]
    assert main(["convert", repeated_stamps[0], str(out), "--drop-duplicates", "-q"]) == 0
    assert read_trajectory(str(out)).positions[:, 0].tolist() == [0, 1, 3, 4, 6]


def test_drop_duplicates_with_duplicates_is_exit_2(repeated_stamps, capsys):
    err = fails(capsys, "ape", *repeated_stamps, "--duplicates", "last", "--drop-duplicates")
    assert "--drop-duplicates is --duplicates first: give --drop-duplicates or --duplicates once" in err
    assert "was given twice" in fails(capsys, "ape", *repeated_stamps, "--drop-duplicates", "--duplicates", "last")


@pytest.mark.parametrize(("mode", "n"), [("keep", 7), ("first", 5), ("last", 5)])
def test_info_reads_with_duplicates(repeated_stamps, mode, n, capsys):
    found = run_json(capsys, "info", repeated_stamps[0], "--duplicates", mode)["trajectories"][0]["info"]
    assert found["n_poses"] == n
    assert found["checks"]["duplicate_stamps"]["count"] == (2 if mode == "keep" else 0)
    assert "--duplicates first or last keeps one pose of each stamp" in (
        main(["info", repeated_stamps[0]]) == 0 and capsys.readouterr().out)


def test_info_reads_without_covariances_that_are_not_ones(tmp_path, capsys):
    bad = tmp_path / "cov.txt"
    cov, ok = "1e-4 0 0 -1e-4 0 1e-4", "1e-4 0 0 1e-4 0 1e-4"
    bad.write_text("".join(f"{i / 10:.1f} {i} 0 0 0 0 0 1 {cov} {ok}\n" for i in range(10)))
    err = fails(capsys, "info", str(bad))
    assert err.startswith(f"slameval: error: {bad}:1: the orientation covariance") and "(--ignore-covariances)" in err
    assert run_json(capsys, "info", str(bad), "--ignore-covariances")["trajectories"][0]["info"]["n_poses"] == 10


def test_reading_fields_are_said_as_flags():
    names = field_flags("ape")
    assert names["duplicates"] == "--duplicates" and names["ignore_covariances"] == "--ignore-covariances"
    assert with_flags("`duplicates` last and `drop_duplicates`", "convert") == "--duplicates last and --drop-duplicates"


def test_ignore_covariances(tmp_path, capsys):
    n = 50
    t = np.arange(n) * 0.1
    rng = np.random.default_rng(3)
    p = np.column_stack([np.cos(t), np.sin(t), 0.1 * t])
    ref = tmp_path / "ref.txt"
    ref.write_text("".join(f"{s:.1f} {x:.17g} {y:.17g} {z:.17g} 0 0 0 1\n" for s, (x, y, z) in zip(t, p)))
    est = tmp_path / "est.txt"
    noisy = p + rng.normal(scale=0.01, size=p.shape)
    cov = " ".join(["1e-4", "0", "0", "1e-4", "0", "1e-4"])
    est.write_text("".join(f"{s:.1f} {x:.17g} {y:.17g} {z:.17g} 0 0 0 1 {cov} {cov}\n"
                           for s, (x, y, z) in zip(t, noisy)))
    with_cov = run_json(capsys, "ape", str(ref), str(est))
    without = run_json(capsys, "ape", str(ref), str(est), "--ignore-covariances")
    assert with_cov["stats"] == without["stats"]
    assert without.get("nees") is None
    # no alignment: the position NEES is |p_est - p_ref|^2 / 1e-4 per pose; the orientations are equal
    nees_p = np.sum((noisy - p) ** 2, axis=1) / 1e-4
    lo, hi = with_cov["nees"]["bounds_95"]
    assert (lo, hi) == pytest.approx((0.2158, 9.3484), abs=1e-4)  # chi2(3)'s 2.5 and 97.5 % quantiles
    assert with_cov["nees"]["position"]["mean"] == pytest.approx(float(np.mean(nees_p)), rel=1e-9)
    assert with_cov["nees"]["position"]["frac_outside_95"] == float(np.mean((nees_p < lo) | (nees_p > hi)))
    assert with_cov["nees"]["position"]["n"] == n and with_cov["nees"]["orientation"]["mean"] == 0.0


# ------------------------------------------------------------------------------------ --no-NAME


@dataclass(frozen=True)
class Switches:
    checked: bool = option(True, "check the inputs first")
    verbose: bool = option(False, "say more")
    level: int = option(0, "how much", minimum=0)
    scales: float = option(1.0, "a scale", positive=True)

    def __post_init__(self) -> None:
        check_options(self)


def test_an_option_on_by_default_is_turned_off_by_no_name():
    p = argparse.ArgumentParser()
    add_options(p, Switches)
    assert options_from(Switches, p.parse_args([])) == Switches()
    assert options_from(Switches, p.parse_args(["--no-checked", "--verbose"])) == Switches(checked=False, verbose=True)
    with pytest.raises(SystemExit):
        p.parse_args(["--checked"])
    help_text = p.format_help()
    assert "--no-checked" in help_text and "turn off what is on by default: check the inputs first" in help_text
    assert "(default 0)" in help_text  # a zero default is still said
    assert [command_flag(o) for o in option_paths(Switches)] == ["--no-checked", "--verbose", "--level", "--scales"]
    p = argparse.ArgumentParser()
    add_options(p, Switches, repeat=("scales",))
    assert "may be repeated" in p.format_help()
    args = p.parse_args(["--scales", "2", "--scales", "3"])
    assert args.scales == [2.0, 3.0]
    assert [options_from(Switches, args, scales=s).scales for s in args.scales] == [2.0, 3.0]
    assert p.parse_args([]).scales is None


def test_ape_diagnosis_is_on_by_default_and_no_diagnosis_turns_it_off(capsys):
    parser = build_parser("ape")
    assert parser.parse_args(["ape", GT, EST]).diagnosis is True
    assert parser.parse_args(["ape", GT, EST, "--no-diagnosis"]).diagnosis is False
    assert field_flags("ape")["diagnosis"] == "--no-diagnosis"


# ------------------------------------------------------------------------------------ registry


def test_registry_knows_coverage_warnings_and_the_new_ape_values():
    a, r = METRICS["ape"], METRICS["rpe"]
    trans = {"relation": "trans"}
    assert [a.unit(k, trans) for k in ("coverage_pct", "n_warnings", "rmse_ci_lo", "rmse_ci_hi", "time_offset_s",
                                       "nees_position_mean", "nees_orientation_mean")] == \
        ["%", "", "m", "m", "s", "", ""]
    assert a.unit("rmse_ci_hi", {"relation": "rot"}) == "deg"
    assert r.knows("coverage_pct") and r.knows("n_warnings") and not r.knows("rmse_ci_lo")
    assert not a.knows("coverage") and "n_warnings" in COUNT_KEYS
    res = ape(read_trajectory(GT), read_trajectory(EST), align="se3")
    assert all(a.knows(k) for k in res.values())
    assert all(r.knows(k) for k in rpe(read_trajectory(GT), read_trajectory(EST)).values())
    align = {"method": "se3", "first": None, "robust": "huber", "robust_scale": 0.5, "t_start": 2.0, "t_end": None,
             "skip": None}
    opts = {"relation": "trans", "align": align, "offset": {"estimate": False, "range": 1.0}}
    assert a.describe(opts) == "APE trans, align se3, window 2 s .. end, robust huber (scale 0.5 m)"
    plain = {**align, "robust": "none", "robust_scale": None, "t_start": None}
    assert a.describe({**opts, "align": plain}) == "APE trans, align se3"


def test_to_without_save_aligned_is_exit_2(capsys):
    assert fails(capsys, "ape", GT, EST, "--to", "kitti") == (
        "slameval: error: --to kitti is the format of --save-aligned: give --save-aligned FILE too\n")


def test_save_aligned_of_positions_only_as_kitti_is_refused_before_any_output(tmp_path, capsys):
    est = tmp_path / "xyz.txt"
    est.write_text("".join(" ".join(line.split()[:4]) + "\n" for line in Path(EST).read_text().splitlines()
                           if not line.startswith("#")))
    errors = tmp_path / "e.csv"
    err = fails(capsys, "ape", GT, str(est), "--save-aligned", str(tmp_path / "a.txt"), "--to", "kitti",
                "--save-errors", str(errors))
    assert err.endswith("has positions only: it can be written as tum (4 columns), not kitti\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["xyz.txt"]
    assert main(["ape", GT, str(est), "--save-aligned", str(tmp_path / "a.txt"), "-q"]) == 0
    assert read_trajectory(str(tmp_path / "a.txt")).positions.shape == (190, 3)


def test_the_command_line_reproduces_the_tum_scripts_ate_on_fr2_desk(shared_data, reference, capsys):
    """fr2_desk's ground truth repeats a stamp: --one-to-one --max-dt 0.02 --duplicates last gives
    evaluate_ate.py's numbers (the reference JSON)."""
    case = reference("tum")["cases"]["shared_fr2_desk_ORB"]
    gt, est = (str(shared_data.parent / case[k]) for k in ("groundtruth_file", "estimate_file"))
    base = ["ape", gt, est, "--align", "se3", "--one-to-one", "--max-dt", "0.02"]
    got = run_json(capsys, *base, "--duplicates", "last")["stats"]
    assert got["n"] == case["ate"]["n_pairs"]
    for key, value in case["ate"]["trans_m"].items():
        assert got[key] == pytest.approx(value, rel=1e-9, abs=1e-12)


def test_a_gate_line_names_the_estimate_as_its_text_line(capsys):
    assert main(["rpe", GT, EST, "--delta", "1", "--delta", "2", "--min-coverage", "99", "--label", "mine"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"slameval: mine ({EST}) delta 1 frames covers 98.99 % of the reference")
