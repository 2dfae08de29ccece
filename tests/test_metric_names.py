"""Metrics are known by their configured name in gates and the history (``ape.rmse`` is not
``ape_sim3.rmse``), gate tables and history legends show the metric, and two metrics of one
name in a config are an error at the second one's key and line."""

from __future__ import annotations

import pytest

from slameval.cli import main
from slameval.core.errors import SlamevalError
from slameval.formats import write_trajectory
from slameval.metrics.absolute import ApeOptions
from slameval.runs import load_config, run_bench
from slameval.runs.gates import evaluate_gates, failed_table, parse_gate
from slameval.runs.history import History
from slameval.runs.metric_specs import MetricSpec
from slameval.synthetic import make_pair


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    root = tmp_path_factory.mktemp("names")
    ref, est, _ = make_pair(400, seed=3)
    write_trajectory(str(root / "gt.txt"), ref, "tum")
    write_trajectory(str(root / "est.txt"), est, "tum")
    return root


def config(root, metrics: str, name: str = "bench.yaml") -> str:
    p = root / name
    p.write_text(f"root: {root}\nsequences: {{s: gt.txt}}\nalgorithms:\n  a: {{estimate: est.txt}}\n"
                 f"metrics:\n{metrics}")
    return str(p)


TWO_APE = "  ape: {align: se3}\n  ape_sim3: {type: ape, align: sim3}\n"
SE3_AND_SIM3 = "  ape_se3: {type: ape, align: se3}\n  ape_sim3: {type: ape, align: sim3}\n"


def run(metric: str, kind: str, rmse: float) -> dict:
    return {"algorithm": "a", "sequence": "s", "trial": "0", "metric": metric, "kind": kind, "status": "ok",
            "error": None, "values": {"rmse": rmse}}


def test_a_gate_names_its_metric_not_every_metric_of_the_kind():
    runs = [run("ape", "ape", 1.0), run("ape_sim3", "ape", 5.0)]
    checks = evaluate_gates([parse_gate("ape.rmse > 2")], runs)
    assert [(c.metric, c.passed) for c in checks] == [("ape", True)]
    checks = evaluate_gates([parse_gate("ape_sim3.rmse > 2")], runs)
    assert [(c.metric, c.passed) for c in checks] == [("ape_sim3", False)]
    # a kind no metric is named after: the one metric of that kind
    only = [run("ape_se3", "ape", 3.0), run("rpe_1m", "rpe", 0.1)]
    assert [c.metric for c in evaluate_gates([parse_gate("ape.rmse > 2")], only)] == ["ape_se3"]


def test_a_kind_of_several_metrics_is_refused_by_name():
    specs = [MetricSpec("ape_se3", "ape", ApeOptions(align="se3")),
             MetricSpec("ape_sim3", "ape", ApeOptions(align="sim3"))]
    with pytest.raises(SlamevalError) as e:
        parse_gate("ape.rmse > 1", specs)
    assert str(e.value) == ("the gate 'ape.rmse > 1': no metric is named 'ape' and 2 are of that kind "
                            "(ape_se3, ape_sim3); name one, e.g. ape_se3.rmse")
    assert parse_gate("ape_sim3.rmse > 1", specs).metric == "ape_sim3"
    runs = [run("ape_se3", "ape", 3.0), run("ape_sim3", "ape", 3.0)]
    assert evaluate_gates([parse_gate("ape.rmse > 1")], runs) == []


def test_gate_table_shows_the_metric():
    runs = [run("ape", "ape", 1.0), run("ape_sim3", "ape", 5.0)]
    checks = evaluate_gates([parse_gate("ape.rmse > 0.5"), parse_gate("ape_sim3.rmse > 0.5")], runs)
    lines = failed_table(checks).splitlines()
    assert [c.strip() for c in lines[0].split("|")[1:4]] == ["gate", "metric", "algorithm"]
    assert lines[2].split("|")[2].strip() == "ape" and lines[3].split("|")[2].strip() == "ape_sim3"


def test_bench_gate_on_a_name(tree, capsys):
    cfg = config(tree, TWO_APE)
    results = run_bench(load_config(cfg), jobs=1, progress=False)
    rmse = {o.metric: o.values["rmse"] for o in results.outcomes}
    assert rmse["ape_sim3"] != rmse["ape"]
    between = (rmse["ape"] + rmse["ape_sim3"]) / 2
    worse = "ape_sim3" if rmse["ape_sim3"] > rmse["ape"] else "ape"
    better = "ape" if worse == "ape_sim3" else "ape_sim3"
    assert main(["bench", cfg, "--no-record", "-q", "--fail-if", f"{better}.rmse > {between}"]) == 0
    capsys.readouterr()
    assert main(["bench", cfg, "--no-record", "-q", "--fail-if", f"{worse}.rmse > {between}"]) == 1
    capsys.readouterr()


def test_history_follows_one_name_and_says_which(tree, tmp_path, capsys):
    db = str(tmp_path / "h.db")
    assert main(["bench", config(tree, TWO_APE), "-q", "--db", db]) == 0
    capsys.readouterr()
    with History(db, create=False) as h:
        assert {p["metric"] for p in h.trend("ape.rmse")} == {"ape"}
        assert {p["metric"] for p in h.trend("ape_sim3.rmse")} == {"ape_sim3"}
    db2 = str(tmp_path / "h2.db")
    assert main(["bench", config(tree, SE3_AND_SIM3, "b2.yaml"), "-q", "--db", db2]) == 0
    capsys.readouterr()
    assert main(["history", "--db", db2, "--metric", "ape.rmse"]) == 2
    assert capsys.readouterr().err == (f"slameval: error: {db2}: --metric ape.rmse: no recorded metric is named "
                                       "'ape' and 2 are of that kind (ape_se3, ape_sim3); name one, e.g. --metric "
                                       "ape_se3.rmse\n")


def test_history_legend_names_the_metric(tree, tmp_path, capsys):
    pytest.importorskip("matplotlib")
    from slameval.runs.figures import trend_figure

    db = str(tmp_path / "h.db")
    assert main(["bench", config(tree, TWO_APE), "-q", "--db", db]) == 0
    capsys.readouterr()
    with History(db, create=False) as h:
        points = h.trend("ape_sim3.rmse")
    legend = trend_figure(points, "ape_sim3.rmse").axes[0].get_legend()
    assert [t.get_text() for t in legend.get_texts()] == ["a / s: ape_sim3"]


def test_duplicate_metric_names_are_an_error_at_the_second(tree, capsys):
    cfg = config(tree, "  - type: ape\n  - {type: rpe, name: ape}\n", "dup.yaml")
    assert main(["bench", cfg, "--no-record", "-q"]) == 2
    assert capsys.readouterr().err == (f"slameval: error: {cfg}:7: metrics[1]: a second metric named 'ape' (the "
                                       "first is metrics[0], line 6): give each metric its own name, as gates and "
                                       "the history know metrics by name\n")
    cfg = config(tree, "  - {type: rpe, name: r, delta: [1, 2]}\n  - {type: rpe, name: r_2frames}\n", "dup2.yaml")
    with pytest.raises(SlamevalError) as e:
        load_config(cfg)
    assert f"{cfg}:7: metrics[1]: a second metric named 'r_2frames' (the first is metrics[0].delta[1], line 6)" \
        in str(e.value)
