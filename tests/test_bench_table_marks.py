"""Bench tables: coverage beside the value, the best mark only among results of comparable
coverage (within 5 points of the column's best), the others marked not comparable, a mark on
results with warnings explained below the table, and ``value ± half-width`` from rmse_ci."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest

from slameval.core.trajectory import Trajectory
from slameval.formats import write_trajectory
from slameval.metrics.absolute import ApeOptions
from slameval.runs import bench_tables as tables
from slameval.runs import load_config, run_bench
from slameval.runs.bench_results import BenchResults
from slameval.runs.metric_specs import MetricSpec
from slameval.runs.outcome import Outcome
from slameval.synthetic import make_pair


@pytest.fixture(scope="module")
def half_run(tmp_path_factory):
    """'full' covers the whole reference, 'half' stops after 45 % of it (lower RMSE: less drift)."""
    root = tmp_path_factory.mktemp("cov")
    ref, est, _ = make_pair(1000, seed=1)
    write_trajectory(str(root / "gt.txt"), ref, "tum")
    write_trajectory(str(root / "full.txt"), est, "tum")
    assert est.orientations_xyzw is not None and est.stamps_ns is not None
    half = Trajectory(est.positions[:450], est.orientations_xyzw[:450], est.stamps_ns[:450])
    write_trajectory(str(root / "half.txt"), half, "tum")
    cfg = root / "bench.yaml"
    cfg.write_text(f"root: {root}\nsequences: {{s: gt.txt}}\nalgorithms:\n  full: {{estimate: full.txt}}\n"
                   "  half: {estimate: half.txt}\nmetrics:\n  ape: {align: se3}\n"
                   "  ape_first: {type: ape, align: se3, align_first: 3}\n")
    return run_bench(load_config(str(cfg)), jobs=1, progress=False)


def test_best_only_among_comparable_coverage(half_run):
    full, half = half_run.summary("full", "s", "ape"), half_run.summary("half", "s", "ape")
    assert full is not None and half is not None
    cov_full, cov_half = full.trials["coverage_pct"]["mean"], half.trials["coverage_pct"]["mean"]
    assert cov_full > 99 and cov_half < 50
    assert half.trials["rmse"]["mean"] < full.trials["rmse"]["mean"]  # the lower number, over less of the run
    key, rows = tables.metric_grid(half_run, half_run.metrics[0], None, "rpg", 4)
    (_, (full_cell,)), (_, (half_cell,)) = rows
    assert full_cell.best and full_cell.comparable and not half_cell.best and not half_cell.comparable
    assert (full_cell.coverage, half_cell.coverage) == (cov_full, cov_half)
    md = tables.markdown(half_run)
    f = tables.fmt
    assert f"| full      | **{f(full.trials['rmse']['mean'])} [{f(cov_full, 3)} %]** |" in md
    assert f"| half      | {f(half.trials['rmse']['mean'])} [{f(cov_half, 3)} %]‡     |" in md
    assert (f"‡ half on s: not comparable, it covers {f(cov_half, 3)} % of the reference against {f(cov_full, 3)} % "
            "(more than 5 points less); not ranked") in md
    rows_csv = list(csv.DictReader(io.StringIO(tables.to_csv(half_run))))
    by = {(r["metric"], r["algorithm"]): r for r in rows_csv}
    assert (by[("ape", "full")]["best"], by[("ape", "full")]["comparable"]) == ("1", "1")
    assert (by[("ape", "half")]["best"], by[("ape", "half")]["comparable"]) == ("0", "0")
    assert float(by[("ape", "half")]["coverage_pct"]) == cov_half
    assert r"$^\ddagger$" in tables.latex(half_run)


def test_results_with_warnings_are_marked_and_explained(half_run):
    runs = {(o.algorithm, o.metric): o for o in half_run.outcomes}
    assert runs[("full", "ape_first")].values["n_warnings"] >= 1  # 3 poses on a line: a degenerate se3 fit
    assert runs[("full", "ape")].values["n_warnings"] == 0 and runs[("full", "ape")].warnings == []
    md = tables.markdown(half_run)
    section = md.split("### ape_first")[1]
    assert "]†**" in section and "]†‡" in section
    note = next(line for line in section.splitlines() if line.startswith("† full on s"))
    assert "alignment_degenerate: se3 alignment is degenerate" in note
    assert "†" not in md.split("### ape_first")[0]


def outcome(alg: str, trial: str, rmse: float, ci: tuple[float, float] | None) -> Outcome:
    values = {"rmse": rmse, "coverage_pct": 100.0, "n_warnings": 0}
    if ci is not None:
        values.update(rmse_ci_lo=ci[0], rmse_ci_hi=ci[1])
    return Outcome(alg, "s", trial, "ape", "ape", {}, "ok", values=values, errors=np.array([rmse]))


def test_rmse_plus_minus_half_width():
    res = BenchResults("", [MetricSpec("ape", "ape", ApeOptions(align="se3"))],
                       [("s", "")], [("a", ""), ("b", ""), ("c", "")],
                       [outcome("a", "0", 0.1234, (0.11, 0.14)), outcome("b", "0", 0.2, None),
                        outcome("c", "0", 0.3, (0.2, 0.4)), outcome("c", "1", 0.31, (0.2, 0.4))])
    md = tables.markdown(res)
    assert "| a         | **0.1234 ± 0.015 [100 %]**        |" in md
    assert "| b         | 0.2 [100 %]" in md
    assert "±" not in md.split("| c")[1]  # several trials show their spread, not one interval
    assert r"0.1234 $\pm$ 0.015" in tables.latex(res)
    row = next(r for r in csv.DictReader(io.StringIO(tables.to_csv(res))) if r["algorithm"] == "a")
    assert (float(row["ci_lo"]), float(row["ci_hi"])) == (0.11, 0.14)


def test_the_best_cell_is_the_lowest_error_the_nees_nearest_3_and_the_highest_coverage():
    from slameval.runs.bench_tables import badness

    assert badness("rmse", 0.1) < badness("rmse", 0.2)
    assert badness("nees_position_mean", 3.02) < badness("nees_position_mean", 0.75)  # underconfident is not best
    assert badness("nees_orientation_mean", 2.9) < badness("nees_orientation_mean", 3.5)
    assert badness("coverage_pct", 99.0) < badness("coverage_pct", 90.0)
