"""Saved result files (slameval.save_result / load_result) and ``slameval table``: the round trip
of every metric kind keeps the numbers bit for bit, a file of another format, version or kind
is exit 2 with one line, and the table shows the files' own statistics."""

from __future__ import annotations

import csv
import hashlib
import io
import json
from pathlib import Path

import numpy as np
import pytest

import slameval
from slameval import ape, kitti_odometry, read_trajectory, rel, rpe
from slameval.cli import main
from slameval.core.stats import error_stats

DATA = Path(__file__).resolve().parent / "data"
GT = str(DATA / "tum_groundtruth.txt")
EST = str(DATA / "tum_estimate.txt")
DRIFT = str(DATA / "tum_estimate_drift.txt")


def info(path: str, traj) -> dict:
    return {"path": path, "format": "tum", "n": len(traj)}


def save(tmp_path, name: str, res, ref_path: str, est_path: str, ref, est, **kw) -> str:
    out = str(tmp_path / name)
    slameval.save_result(out, res, ref_info=info(ref_path, ref), est_info=info(est_path, est),
                         argv=["cmd", ref_path, est_path], **kw)
    return out


def sha256(path: str) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def tum():
    return read_trajectory(GT), read_trajectory(EST), read_trajectory(DRIFT)


def test_ape_round_trip_keeps_every_number(tmp_path, tum):
    ref, est, _ = tum
    res = ape(ref, est, align="se3")
    path = save(tmp_path, "ape.json", res, GT, EST, ref, est)
    s = slameval.load_result(path)
    assert isinstance(s, slameval.SavedResult)
    assert (s.kind, s.label, s.argv) == ("ape", "tum_estimate.txt", ["cmd", GT, EST])
    assert s.stats == res.stats.to_dict()
    assert np.array_equal(s.errors, res.errors) and s.errors.dtype == np.float64
    assert res.stamps_ns is not None and np.array_equal(s.stamps_ns, res.stamps_ns)
    assert s.stamps_s is not None and np.allclose(s.stamps_s, res.stamps_ns / 1e9, rtol=0, atol=1e-6)
    assert s.values == json.loads(json.dumps(res.values()))
    assert s.inputs[0]["ref"]["sha256"] == sha256(GT) and s.inputs[0]["est"]["sha256"] == sha256(EST)
    raw = json.loads(Path(path).read_text())
    assert (raw["format"], raw["version"], raw["kind"]) == ("slameval-result", 1, "ape")
    # what --json prints for the same result
    assert raw["result"] == json.loads(json.dumps(dict(res.to_dict(), ref=info(GT, ref), est=info(EST, est))))


def test_rpe_and_rel_round_trip(tmp_path, tum):
    ref, est, _ = tum
    r = rpe(ref, est, delta=1, delta_unit="m")
    s = slameval.load_result(save(tmp_path, "rpe.json", r, GT, EST, ref, est, label="mine"))
    assert s.label == "mine" and s.stats == r.stats.to_dict() and np.array_equal(s.errors, r.errors)
    assert np.array_equal(s.stamps_ns, r.est_aligned.stamps_ns[r.first])
    assert s.raw["errors"]["columns"]["end_stamps_ns"] == r.est_aligned.stamps_ns[r.second].tolist()
    x = rel(ref, est)
    s = slameval.load_result(save(tmp_path, "rel.json", x, GT, EST, ref, est))
    assert np.array_equal(s.errors, x.pooled_errors()) and s.unit == "%"
    assert s.stats == error_stats(x.pooled_errors()).to_dict()
    assert s.values["trans_pct.mean"] == x.values()["trans_pct.mean"]
    assert len(s.stamps_ns) == len(s.errors) == sum(length.n for length in x.lengths)


def test_kitti_round_trip_with_and_without_stamps(tmp_path):
    gt, est = str(DATA / "kitti_groundtruth.txt"), str(DATA / "kitti_estimate.txt")
    times = str(DATA / "kitti_times.txt")
    ref, e = read_trajectory(gt), read_trajectory(est)
    res = kitti_odometry(ref, e)
    s = slameval.load_result(save(tmp_path, "k.json", res, gt, est, ref, e))
    assert s.stamps_ns is None and s.values["t_err_pct"] == res.t_err_pct
    assert np.array_equal(s.errors, 100.0 * res.segments.t_err.astype(np.float64))
    cols = s.raw["errors"]["columns"]
    assert cols["first_frame"] == res.segments.first_frame.tolist()
    ref_t, e_t = read_trajectory(gt, times=times), read_trajectory(est, times=times)
    res_t = kitti_odometry(ref_t, e_t)
    s_t = slameval.load_result(save(tmp_path, "kt.json", res_t, gt, est, ref_t, e_t))
    assert np.array_equal(s_t.stamps_ns, e_t.stamps_ns[res_t.segments.first_frame])


@pytest.fixture()
def saved_pair(tmp_path, tum):
    ref, est, drift = tum
    a = save(tmp_path, "a.json", ape(ref, est, align="se3"), GT, EST, ref, est)
    b = save(tmp_path, "b.json", ape(ref, drift, align="se3"), GT, DRIFT, ref, drift)
    return a, b


def test_table_markdown_and_csv_show_the_files_statistics(saved_pair, capsys):
    a, b = saved_pair
    assert main(["table", a, b, "--format", "csv"]) == 0
    rows = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    assert [r["label"] for r in rows] == ["tum_estimate.txt", "tum_estimate_drift.txt"]
    for row, path in zip(rows, (a, b)):
        s = slameval.load_result(path)
        assert float(row["rmse"]) == s.stats["rmse"] and int(row["n"]) == s.stats["n"]
        assert row["metric"] == "ape" and row["unit"] == "m"
    assert main(["table", a, b, "--label", "ORB", "--label", "drifting", "--digits", "3"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("| label") and "rmse" in out[0]
    assert out[2].startswith("| ORB ") and f"{slameval.load_result(a).stats['rmse']:.3g}" in out[2]
    assert out[3].startswith("| drifting ")


def test_table_json_and_latex(saved_pair, capsys):
    a, b = saved_pair
    assert main(["table", a, b, "--format", "json"]) == 0
    rows = json.loads(capsys.readouterr().out)["results"]
    assert rows[1]["rmse"] == slameval.load_result(b).stats["rmse"] and rows[1]["n_warnings"] == 0
    assert main(["table", a, "--format", "latex", "--label", "a_b"]) == 0
    tex = capsys.readouterr().out
    assert r"\toprule" in tex and r"a\_b & ape" in tex


def test_table_plot(saved_pair, tmp_path, capsys):
    pytest.importorskip("matplotlib")
    a, b = saved_pair
    out = tmp_path / "t.png"
    assert main(["table", a, b, "--plot", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("argv", [
    ["ape", GT, EST, "--align", "se3", "--robust", "huber", "--align-t-start", "2", "--project-to-plane", "xy",
     "--estimate-offset"],
    ["ape", GT, EST, "--align", "sim3"],
    ["rpe", GT, EST, "--delta", "1", "--delta-unit", "m", "--align", "se3", "--robust", "cauchy"],
    ["rel", GT, EST, "--lengths", "1", "2"],
])
def test_table_errors_describe_the_evaluation_options(argv, tmp_path, capsys):
    """The errors column is the metric's own description of the options (the bench tables'),
    from the options the file records and, in an older file without them, from its result."""
    from slameval.core.options import options_dict
    from slameval.metrics.registry import METRICS

    saved = tmp_path / "r.json"
    assert main([*argv, "-q", "--save-results", str(saved)]) == 0
    kind = argv[0]
    opts = METRICS[kind].options(**{k: tuple(v) if isinstance(v, list) else v
                                    for k, v in slameval.load_result(str(saved)).options.items()
                                    if k not in ("sync", "read")})
    expected = METRICS[kind].describe(options_dict(opts))
    if "--project-to-plane" in argv:
        assert "robust huber" in expected
        assert "window 2 s .. end" in expected and "xy" in expected and "offset" in expected
    data = json.loads(saved.read_text())
    data.pop("options")
    old = tmp_path / "old.json"
    old.write_text(json.dumps(data))
    capsys.readouterr()
    assert main(["table", str(saved), str(old), "--format", "json"]) == 0
    rows = json.loads(capsys.readouterr().out)["results"]
    assert rows[0]["errors"] == expected
    if kind == "rel":  # the older file knows the lengths the result used, in metres
        assert rows[1]["errors"] == "relative error (rpg), sub-trajectories 1, 2 m, align posyaw"
    else:
        assert rows[1]["errors"] == expected


def test_label_count_mismatch_is_exit_2(saved_pair, capsys):
    a, b = saved_pair
    assert main(["table", a, b, "--label", "only-one"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == "slameval: error: --label given 1 times for 2 results: give one per result, in order, " \
                           "or none\n"


@pytest.mark.parametrize(("change", "message"), [
    (lambda d: d.update(version=2), "version 2 is newer than this slameval reads (version 1); update slameval"),
    (lambda d: d.update(kind="nees"), "not a slameval result file (kind 'nees' is not one of ape, rpe, kitti, rel)"),
    (lambda d: d.update(format="slameval-bench-results"),
     "not a slameval result file (it is a bench results file: slameval compare reads it)"),
    (lambda d: d.update(version="1"), "not a slameval result file (version '1' is not a version number)"),
    (lambda d: d["errors"].update(values=[1.0, "x"]), "not a slameval result file (errors.values must be a list "
                                                      "of numbers)"),
    (lambda d: d["errors"].update(stamps_ns=[1, 2]), "not a slameval result file (errors.stamps_ns has 2 stamps "
                                                     "for 190 errors)"),
    (lambda d: d.pop("inputs"), "not a slameval result file (inputs must be a JSON list)"),
    (lambda d: d["errors"]["stamps_ns"].__setitem__(0, 1.5), "not a slameval result file (errors.stamps_ns must be "
                                                              "a list of integers)"),
    (lambda d: d["errors"].update(columns=[]), "not a slameval result file (errors.columns is a list, not an "
                                               "object of columns)"),
    (lambda d: d["stats"].update(n=189), "not a slameval result file (stats.n is 189 for 190 errors in "
                                         "errors.values)"),
    (lambda d: d["errors"].update(values=d["errors"]["values"][:-1], stamps_ns=d["errors"]["stamps_ns"][:-1]),
     "not a slameval result file (stats.n is 190 for 189 errors in errors.values)"),
])
def test_files_of_another_version_or_kind_are_refused(saved_pair, tmp_path, capsys, change, message):
    data = json.loads(Path(saved_pair[0]).read_text())
    change(data)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    with pytest.raises(slameval.SlamevalError) as e:
        slameval.load_result(str(bad))
    assert str(e.value) == f"{bad}: {message}"
    assert main(["table", str(bad)]) == 2
    assert capsys.readouterr().err == f"slameval: error: {bad}: {message}\n"


def test_a_file_that_is_not_a_result(tmp_path, capsys):
    other = tmp_path / "x.json"
    other.write_text(json.dumps({"metric": "ape", "stats": {}}))
    assert main(["table", str(other)]) == 2
    assert capsys.readouterr().err == (f"slameval: error: {other}: not a slameval result file (write one with "
                                       "slameval ape|rpe|kitti|rel --save-results FILE.json)\n")
    text = tmp_path / "t.json"
    text.write_text("{oops")
    assert main(["table", str(text)]) == 2
    assert capsys.readouterr().err.startswith(f"slameval: error: {text}:1: not a JSON results file")


# --------------------------------------------------------------------------- compare


def with_interval(path: str, out: Path, lo: float, hi: float) -> str:
    data = json.loads(Path(path).read_text())
    data["values"].update(rmse_ci_lo=lo, rmse_ci_hi=hi)
    out.write_text(json.dumps(data))
    return str(out)


def test_compare_two_saved_results(saved_pair, capsys):
    a, b = saved_pair
    assert main(["compare", a, b, "--json", "--fail-on-worse"]) == 1
    out = json.loads(capsys.readouterr().out)
    rmse = next(c for c in out["changes"] if c["value"] == "rmse")
    assert rmse["baseline"] == slameval.load_result(a).stats["rmse"]
    assert rmse["current"] == slameval.load_result(b).stats["rmse"] and rmse["status"] == "worse"
    assert main(["compare", a, a, "--fail-on-worse"]) == 0
    assert "same inputs" in capsys.readouterr().out


@pytest.mark.parametrize(("extra", "differ"), [
    (["--align-first", "50"], "align.first"),
    (["--align-t-start", "2"], "align.t_start"),
    (["--robust", "huber"], "align.robust"),
    (["--robust", "huber", "--robust-scale", "0.05"], "align.robust, align.robust_scale"),
    (["--project-to-plane", "xy"], "project_to_plane"),
    (["--estimate-offset"], "offset.estimate"),
    (["--ci", "95"], "ci"),
    (["--duplicates", "first"], "read.duplicates"),
    (["--max-dt", "0.02"], "sync.max_dt"),
])
def test_compare_of_results_evaluated_with_other_options_says_which(extra, differ, tmp_path, capsys):
    """The same inputs evaluated with other options are not "same inputs": the note names the
    options that differ, from the options the files record and, for older files without them,
    from what their results show."""
    base, other = str(tmp_path / "base.json"), str(tmp_path / "other.json")
    assert main(["ape", GT, EST, "--align", "se3", "-q", "--save-results", base]) == 0
    assert main(["ape", GT, EST, "--align", "se3", *extra, "-q", "--save-results", other]) == 0
    assert slameval.load_result(other).options["sync"]["max_dt"] == (0.02 if "--max-dt" in extra else 0.01)
    capsys.readouterr()
    assert main(["compare", base, other, "--json"]) == 0
    notes = {c["note"] for c in json.loads(capsys.readouterr().out)["changes"]}
    assert notes == {f"options differ ({differ})"}
    assert main(["compare", other, other, "--json"]) == 0
    assert {c["note"] for c in json.loads(capsys.readouterr().out)["changes"]} == {"same inputs"}
    old = []
    for path in (base, other):  # files of a slameval that did not record the options
        data = json.loads(Path(path).read_text())
        data.pop("options")
        old.append(tmp_path / f"old_{Path(path).name}")
        old[-1].write_text(json.dumps(data))
    assert main(["compare", str(old[0]), str(old[1]), "--json"]) == 0
    notes = {c["note"] for c in json.loads(capsys.readouterr().out)["changes"]}
    if differ in ("read.duplicates",):  # a reading option: nothing in the result shows it
        assert notes == {"same inputs"}
    else:
        assert len(notes) == 1 and notes.pop().startswith("options differ")


def test_compare_refuses_mixed_inputs(saved_pair, tmp_path, tum, capsys):
    a, _ = saved_pair
    ref, est, _ = tum
    r = save(tmp_path, "rpe.json", rpe(ref, est, delta=1, delta_unit="m"), GT, EST, ref, est)
    assert main(["compare", a, r]) == 2
    assert capsys.readouterr().err == ("slameval: error: the baseline is a saved ape result, the current a saved rpe "
                                       "result: compare results of one metric\n")
    bench = tmp_path / "bench.json"
    bench.write_text(json.dumps({"format": "slameval-bench-results", "runs": []}))
    assert main(["compare", str(bench), a]) == 2
    assert "two bench results or two saved results" in capsys.readouterr().err


def test_significant_worse_needs_intervals_apart(saved_pair, tmp_path, capsys):
    a, b = saved_pair
    rmse_a, rmse_b = slameval.load_result(a).stats["rmse"], slameval.load_result(b).stats["rmse"]
    apart_a = with_interval(a, tmp_path / "ia.json", rmse_a * 0.9, rmse_a * 1.1)
    apart_b = with_interval(b, tmp_path / "ib.json", rmse_b * 0.9, rmse_b * 1.1)
    assert main(["compare", apart_a, apart_b, "--significant", "--fail-on-worse", "--json"]) == 1
    changes = {c["value"]: c for c in json.loads(capsys.readouterr().out)["changes"]}
    assert changes["rmse"]["status"] == "worse"
    assert changes["rmse"]["baseline_ci"] == [rmse_a * 0.9, rmse_a * 1.1]
    assert changes["rmse_pct"]["status"] == "untested"  # grew, but has no interval: not a regression by itself
    # the current's interval reaches down into the baseline's: not significant
    wide_b = with_interval(b, tmp_path / "wb.json", rmse_a, rmse_b * 1.1)
    assert main(["compare", apart_a, wide_b, "--significant", "--fail-on-worse"]) == 0
    text = capsys.readouterr().out
    assert "the intervals overlap" in text and f"± {(rmse_b * 1.1 - rmse_a) / 2:.2g}" in text
    # without --significant the same pair is worse
    assert main(["compare", apart_a, wide_b, "--fail-on-worse"]) == 1
    capsys.readouterr()


def test_significant_without_any_interval_is_exit_2(saved_pair, capsys):
    a, b = saved_pair
    assert main(["compare", a, b, "--significant", "--fail-on-worse"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == ("slameval: error: --significant: no compared value has a confidence interval in both "
                            "results (evaluate with --ci LEVEL, e.g. ape --ci 95)\n")


def test_significant_on_bench_runs():
    from slameval.runs.compare import compare

    def run(rmse, lo=None, hi=None, trial="0"):
        values = {"rmse": rmse, "rmse_pct": rmse}
        if lo is not None:
            values.update(rmse_ci_lo=lo, rmse_ci_hi=hi)
        return {"algorithm": "a", "sequence": "s", "trial": trial, "metric": "ape", "kind": "ape", "status": "ok",
                "error": None, "values": values, "options": {}, "sync": {}}

    base = [run(1.0, 0.9, 1.1, "0"), run(1.0, 0.9, 1.1, "1"), run(1.0, None, None, "2")]
    cur = [run(1.5, 1.2, 1.8, "0"), run(1.5, 1.05, 1.9, "1"), run(1.5, 1.4, 1.6, "2")]
    got = {(c.trial, c.key): c.status for c in compare(base, cur, ["rmse"], significant=True)}
    assert got == {("0", "rmse"): "worse", ("1", "rmse"): "same", ("2", "rmse"): "untested"}
    assert all(c.status == "worse" for c in compare(base, cur, ["rmse"]))
    better = {c.trial: c.status for c in compare(cur, base, ["rmse"], significant=True)}
    assert better == {"0": "better", "1": "same", "2": "untested"}


def test_table_curve_breaks_at_the_reference_dropout(saved_pair):
    from slameval.runs.saved_tables import curve

    s = slameval.load_result(saved_pair[0])
    x, y, label = curve(s)
    gaps = np.flatnonzero(np.isnan(y))
    assert label == "time since the first pose (s)" and len(gaps) == 1 and np.isnan(x[gaps[0]])
    # the fixture's reference drops out for 1 s at 8 s: the line stops before it and restarts after it
    assert x[gaps[0] - 1] < 8.0 < x[gaps[0] + 1] and x[gaps[0] + 1] - x[gaps[0] - 1] > 0.5
    assert np.array_equal(y[~np.isnan(y)], s.errors[np.argsort(s.stamps_ns, kind="stable")])


def test_segment_errors_are_dots_at_their_start(tmp_path, tum):
    from slameval.runs.saved_tables import curve

    gt, est = str(DATA / "kitti_groundtruth.txt"), str(DATA / "kitti_estimate.txt")
    ref, e = read_trajectory(gt), read_trajectory(est)
    res = kitti_odometry(ref, e)
    s = slameval.load_result(save(tmp_path, "k.json", res, gt, est, ref, e))
    x, y, label = curve(s)
    order = np.argsort(res.segments.first_frame, kind="stable")
    assert label == "segment start frame" and not np.isnan(y).any()
    assert np.array_equal(x, res.segments.first_frame[order].astype(float))
    assert np.array_equal(y, 100.0 * res.segments.t_err.astype(np.float64)[order])
    tref, test_ = tum[0], tum[1]
    x, y, label = curve(slameval.load_result(save(tmp_path, "rel.json", rel(tref, test_), GT, EST, tref, test_)))
    assert label == "time since the first pose (s)" and not np.isnan(y).any() and np.all(np.diff(x) >= 0)


def test_a_file_without_warnings_or_coverage_still_reads(saved_pair, tmp_path, capsys):
    data = json.loads(Path(saved_pair[0]).read_text())
    for key in ("warnings", "coverage"):
        data["result"].pop(key, None)
    for key in ("coverage_pct", "n_warnings"):
        data["values"].pop(key, None)
    old = tmp_path / "old.json"
    old.write_text(json.dumps(data))
    s = slameval.load_result(str(old))
    assert s.warnings == [] and s.coverage_pct is None and s.rmse_ci is None
    assert main(["table", str(old), "--format", "csv"]) == 0
    header = capsys.readouterr().out.splitlines()[0].split(",")
    assert "coverage_pct" not in header and "rmse_ci_lo" not in header and header[4] == "rmse"


def test_table_lists_a_results_warnings(tmp_path, tum, capsys):
    ref, est, _ = tum
    res = ape(ref, est, align={"method": "se3", "first": 3})  # three poses lie on a line: the rotation about it is free
    assert res.to_dict()["warnings"], "the degenerate fit warns"
    path = save(tmp_path, "w.json", res, GT, EST, ref, est)
    assert main(["table", path]) == 0
    out = capsys.readouterr().out
    row = out.splitlines()[2].split("|")
    assert row[-3].strip() == str(len(res.to_dict()["warnings"]))  # the warnings column counts them
    first = res.to_dict()["warnings"][0]
    assert f"- tum_estimate.txt: {first['code']}: {first['message']}" in out.split("warnings:")[1]
