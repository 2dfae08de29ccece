"""Robustness scores of benchmarks (slameval.runs.robustness): success rates, the cumulative
error curve and its AUC, threshold points; in the bench tables (md, csv, latex, json), the
report and ``slameval table``; the config's ``robustness:`` keys checked at their line."""

from __future__ import annotations

import csv
import io
import json
import textwrap

import numpy as np
import pytest

import slameval
from slameval import ape, read_trajectory
from slameval.cli import main
from slameval.core.options import OptionError
from slameval.metrics.absolute import ApeOptions
from slameval.runs import bench_tables as tables
from slameval.runs import load_config
from slameval.runs.bench_results import BenchResults
from slameval.runs.metric_specs import MetricSpec
from slameval.runs.outcome import Outcome
from slameval.runs.report import bench_page
from slameval.runs.robustness import (
    RobustnessOptions,
    band_points,
    counted_runs,
    curve_auc,
    error_curve,
    success_rates,
)

# four trials: ATE (m), coverage (%), finished; the third failed, the fourth covers too little
ATE = np.array([0.04, 0.15, np.nan, 0.3])
COVERAGE = np.array([100.0, 95.0, np.nan, 80.0])
FINISHED = np.array([True, True, False, True])


def test_formulas_on_four_trials():
    counted = counted_runs(FINISHED, COVERAGE, 90.0)
    assert counted.tolist() == [True, True, False, False]
    assert counted_runs(FINISHED, COVERAGE, 0.0).tolist() == [True, True, False, True]
    assert success_rates(ATE, counted, [0.05, 0.1, 0.2, 0.5]).tolist() == [0.25, 0.25, 0.5, 0.5]
    assert error_curve(ATE, counted, np.array([0.0, 0.04, 0.149, 0.15, 10.0])).tolist() == [0, 0.25, 0.25, 0.5, 0.5]
    # (1/L) int_0^L F = mean(max(0, 1 - ATE/L)) over all four runs, 0 for those that do not count
    assert curve_auc(ATE, counted, 0.5) == pytest.approx((0.92 + 0.7) / 4, rel=1e-15, abs=0)
    assert curve_auc(ATE, counted, 0.1) == pytest.approx(0.6 / 4, rel=1e-15, abs=0)  # 0.15 > L: 0
    assert curve_auc(np.zeros(3), np.ones(3, bool), 0.5) == 1.0
    # the integral itself, numerically, agrees
    e = np.linspace(0, 0.5, 200_001)
    assert np.trapezoid(error_curve(ATE, counted, e), e) / 0.5 == pytest.approx(0.405, abs=1e-5)
    # bands <= 0.05: 10, <= 0.1: 6, <= 0.2: 3, <= 0.5: 1, beyond 0; an edge belongs to its band
    bands, points = (0.05, 0.1, 0.2, 0.5), (10, 6, 3, 1)
    assert band_points(ATE, counted, bands, points).tolist() == [10, 3, 0, 0]
    edges = np.array([0.05, 0.1, 0.2, 0.5, 0.50001, 0.0])
    assert band_points(edges, np.ones(6, bool), bands, points).tolist() == [10, 6, 3, 1, 0, 10]
    assert np.isnan(curve_auc(np.array([]), np.array([], bool), 1.0))


def test_options_are_checked():
    assert RobustnessOptions().score_points == (10.0, 6.0, 3.0, 1.0)
    for kw, field in [({"success_ate": (0.2, 0.1)}, "success_ate"), ({"score_bands": (0.1, 0.1)}, "score_bands"),
                      ({"success_min_coverage": 101}, "success_min_coverage"), ({"auc_limit": 0}, "auc_limit"),
                      ({"score_points": (1, 2)}, "score_points"), ({"success_ate": (-1,)}, "success_ate")]:
        with pytest.raises(OptionError) as e:
            RobustnessOptions(**kw)
        assert e.value.field == field


def outcome(alg: str, seq: str, trial: int, ate: float | None, coverage: float | None) -> Outcome:
    ok = ate is not None
    return Outcome(alg, seq, str(trial), "ape", "ape", SPEC.options_json, "ok" if ok else "failed",
                   None if ok else "no matching stamps",
                   {"rmse": ate, "coverage_pct": coverage, "n_warnings": 0} if ok else None)


SPEC = MetricSpec("ape", "ape", ApeOptions(align="se3"))


def hand_made(robustness: RobustnessOptions | None) -> BenchResults:
    """orb: the four trials on s1, one on s2 (0.08 m); vins: one on s1 beyond every band (0.6 m)."""
    runs = [outcome("orb", "s1", i, None if np.isnan(a) else float(a), None if np.isnan(c) else float(c))
            for i, (a, c) in enumerate(zip(ATE, COVERAGE))]
    runs += [outcome("orb", "s2", 0, 0.08, 99.0), outcome("vins", "s1", 0, 0.6, 100.0)]
    return BenchResults("t", [SPEC], [("s1", "S one"), ("s2", "")], [("orb", "ORB"), ("vins", "")], runs,
                        robustness=robustness)


def test_bench_scores_per_cell_and_over_sequences():
    results = hand_made(RobustnessOptions())
    got = {(x.algorithm, x.sequence): x for x in results.robustness_scores()["ape"]}
    assert list(got) == [("orb", "s1"), ("orb", "s2"), ("orb", None), ("vins", "s1"), ("vins", None)]
    s1, s2, orb = got[("orb", "s1")], got[("orb", "s2")], got[("orb", None)]
    assert (s1.n_runs, s1.n_counted, s1.success, s1.points, s1.curve_ate) == (4, 2, (0.25, 0.5, 0.5), 13.0,
                                                                              (0.04, 0.15))
    assert s1.auc == pytest.approx(0.405, rel=1e-15)
    assert (s2.success, s2.points, s2.auc) == ((1.0, 1.0, 1.0), 6.0, pytest.approx(0.84, rel=1e-15))
    assert (orb.n_runs, orb.n_counted, orb.success, orb.points) == (5, 3, (0.4, 0.6, 0.6), 19.0)
    assert orb.auc == pytest.approx((0.92 + 0.7 + 0.84) / 5, rel=1e-15)
    vins = got[("vins", None)]
    assert (vins.n_counted, vins.success, vins.points, vins.auc) == (1, (0.0, 0.0, 0.0), 0.0, 0.0)


def test_tables_show_the_scores_only_when_asked():
    plain = hand_made(None)
    assert plain.robustness_scores() == {}
    for name in tables.FORMATS:
        text = tables.render(plain, name)
        assert "robustness" not in text and "success" not in text and "score_points" not in text
    results = hand_made(RobustnessOptions())
    md = tables.markdown(results)
    assert "### ape: robustness over trials (ATE: rmse [m])" in md
    lines = md.splitlines()
    head = next(line for line in lines if line.startswith("| algorithm | sequence"))
    assert [c.strip() for c in head.strip("|").split("|")] == [
        "algorithm", "sequence", "trials", "counted", "success ≤ 0.1 m", "success ≤ 0.2 m", "success ≤ 0.5 m",
        "points", "AUC ≤ 0.5 m"]
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in lines
            if line.startswith(("| ORB", "| vins"))][-3:]
    assert rows[0] == ["ORB", "all sequences", "5", "3", "0.4", "0.6", "0.6", "19", "0.492"]
    assert "| ORB       | S one         | 4      | 2       | 0.25" in md
    assert "a run counts when it finished with coverage ≥ 90 %" in md
    by = {(r["algorithm"], r["sequence"]): r for r in csv.DictReader(io.StringIO(tables.to_csv(results)))}
    r = by[("orb", "s1")]
    assert [float(r[k]) for k in ("success_ate_0.1", "success_ate_0.2", "success_ate_0.5", "score_points")] == [
        0.25, 0.5, 0.5, 13.0]
    assert float(r["auc"]) == curve_auc(ATE, counted_runs(FINISHED, COVERAGE, 90.0), 0.5)
    assert (float(r["score_points_all_sequences"]), float(by[("orb", "s2")]["score_points_all_sequences"])) == (19, 19)
    tex = tables.latex(results)
    assert r"success $\le$ 0.1 m" in tex and r"ORB & all sequences & 5 & 3 & 0.4 & 0.6 & 0.6 & 19 & 0.492 \\" in tex
    assert r"\label{tab:ape-robustness}" in tex
    data = json.loads(tables.render(results, "json"))["robustness"]
    assert data["options"]["score_bands"] == [0.05, 0.1, 0.2, 0.5]
    first = data["scores"]["ape"][0]
    assert (first["sequence"], first["success"], first["points"], first["curve_ate"]) == (
        "s1", [0.25, 0.5, 0.5], 13.0, [0.04, 0.15])
    assert data["scores"]["ape"][2]["sequence"] is None


def test_report_has_the_robustness_section():
    pytest.importorskip("matplotlib")
    html = bench_page(hand_made(RobustnessOptions()), pngs={}).html()
    assert "ape: robustness</h2>" in html and "all sequences" in html and "0.492" in html
    assert 'alt="ape cumulative error curve"' in html
    assert "robustness</h2>" not in bench_page(hand_made(None), pngs={}).html()


def write(path, text: str) -> str:
    path.write_text(textwrap.dedent(text).lstrip("\n"))
    return str(path)


@pytest.fixture
def config_head(synthetic):
    return (f"sequences: {{fr2: {synthetic('tum_groundtruth.txt')}}}\n"
            f"algorithms: {{orb: {{estimate: {synthetic('tum_estimate.txt')}}}}}\n")


@pytest.mark.parametrize("body, line, message", [
    ("robustness:\n  success_ate: [0.2, 0.1]\n", 5, "robustness.success_ate: must be increasing, got [0.2, 0.1]"),
    ("robustness:\n  auc_limit: 0\n", 5, "robustness.auc_limit: must be positive, got 0"),
    ("robustness:\n  success_min_coverage: 120\n", 5,
     "robustness.success_min_coverage: must be at most 100 %, got 120"),
    ("robustness:\n  score_bands: [0.1, 0.2]\n", 4,
     "robustness.score_points: must give one number per band of `score_bands` (2), got 4"),
    ("robustness:\n  score_bands: [0.1, -0.2]\n", 5, "robustness.score_bands: must be positive, got -0.2"),
    ("robustness:\n  limit: 1\n", 5, "robustness.limit: unknown key 'limit'; known keys: success_ate, "
     "success_min_coverage, auc_limit, score_bands, score_points"),
    ("robustness: [0.1]\n", 4, "robustness: must be a mapping of thresholds ({} for the defaults): success_ate, "
     "success_min_coverage, auc_limit, score_bands, score_points"),
])
def test_bad_config_values_exit_2_at_their_line(tmp_path, config_head, capsys, body, line, message):
    cfg = write(tmp_path / "bench.yaml", config_head + "metrics: {ape: {align: se3}}\n" + body)
    assert main(["bench", cfg, "--no-record"]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [f"slameval: error: {cfg}:{line}: {message}"]


def test_config_needs_an_ate_metric(tmp_path, config_head, capsys):
    cfg = write(tmp_path / "bench.yaml", config_head + "metrics: {rpe: {delta: 1}}\nrobustness: {}\n")
    assert main(["bench", cfg, "--no-record"]) == 2
    assert capsys.readouterr().err.strip() == (
        f"slameval: error: {cfg}:4: robustness: the scores need the ATE: add an ape metric of relation trans")


def test_bench_run_with_robustness(tmp_path, config_head, capsys):
    cfg = write(tmp_path / "bench.yaml", config_head + "metrics: {ape: {align: se3}}\n"
                "robustness: {success_ate: [0.5, 5], auc_limit: 5, score_bands: [5], score_points: [2]}\n")
    assert load_config(cfg).robustness == RobustnessOptions((0.5, 5.0), 90.0, 5.0, (5.0,), (2.0,))
    out = tmp_path / "r.json"
    assert main(["bench", cfg, "--no-record", "-q", "-o", str(out)]) == 0
    md = capsys.readouterr().out
    data = json.loads(out.read_text())
    run = data["runs"][0]
    rmse = run["values"]["rmse"]
    assert rmse < 5 and run["values"]["coverage_pct"] >= 90
    (cell, overall) = data["robustness"]["scores"]["ape"]
    assert (cell["success"][1], cell["points"], cell["auc"]) == (1.0, 2.0, max(0.0, 1 - rmse / 5))
    assert "### ape: robustness over trials" in md


@pytest.fixture()
def saved(tmp_path, synthetic):
    gt, good, drift = (synthetic(n) for n in ("tum_groundtruth.txt", "tum_estimate.txt", "tum_estimate_drift.txt"))
    ref = read_trajectory(gt)
    paths = []
    for name, est_path in (("a.json", good), ("b.json", drift)):
        est = read_trajectory(est_path)
        out = str(tmp_path / name)
        slameval.save_result(out, ape(ref, est, align="se3"), ref_info={"path": gt, "format": "tum", "n": len(ref)},
                             est_info={"path": est_path, "format": "tum", "n": len(est)}, argv=["ape"])
        paths.append(out)
    return paths


def test_table_scores_saved_results(saved, capsys):
    a, b = (slameval.load_result(p) for p in saved)
    assert main(["table", *saved, "--format", "csv"]) == 0
    assert "success" not in capsys.readouterr().out  # unchanged without the flags
    limit = 2 * max(a.stats["rmse"], b.stats["rmse"])
    middle = (a.stats["rmse"] + b.stats["rmse"]) / 2
    lo, hi = sorted((a.stats["rmse"], b.stats["rmse"]))
    flags = ["--success-ate", str(middle), str(limit), "--auc-limit", str(limit), "--success-min-coverage", "0",
             "--score-bands", str(middle), str(limit), "--score-points", "5", "1"]
    assert main(["table", *saved, "--format", "csv", *flags]) == 0
    rows = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    better = 0 if a.stats["rmse"] < b.stats["rmse"] else 1
    assert [float(r[f"success_ate_{middle:g}"]) for r in rows] == [1.0 - better, float(better)]
    assert [float(r["score_points"]) for r in rows] == [5.0 - 4 * better, 1.0 + 4 * better]
    assert main(["table", *saved, "--format", "json", *flags]) == 0
    overall = json.loads(capsys.readouterr().out)["robustness"]["all"]
    assert (overall["n_runs"], overall["success"], overall["points"]) == (2, [0.5, 1.0], 6.0)
    assert overall["auc"] == pytest.approx(((1 - lo / limit) + (1 - hi / limit)) / 2, rel=1e-15)
    assert main(["table", *saved, "--robustness"]) == 0
    md = capsys.readouterr().out
    assert "score_points" in md and "robustness over the 2 ape results" in md
    assert main(["table", *saved, "--robustness", "--format", "latex"]) == 0
    assert r"\caption{robustness over the 2 ape results" in capsys.readouterr().out


def test_table_bad_flag_is_exit_2(saved, capsys):
    assert main(["table", *saved, "--score-bands", "0.1", "0.2"]) == 2
    assert capsys.readouterr().err.strip() == (
        "slameval: error: --score-points must give one number per band of --score-bands (2), got 4")
