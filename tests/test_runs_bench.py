"""``slameval bench``: the numbers equal direct metric calls, multi-trial statistics, failed
runs reported and counted, tables in every format, gates with exit status and JUnit XML,
figures and the report."""

from __future__ import annotations

import csv
import io
import json
import os
import textwrap
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from slameval import SyncOptions, ape, read_trajectory
from slameval.cli import main
from slameval.core.stats import error_stats
from slameval.formats import write_trajectory
from slameval.metrics.kitti import kitti_odometry
from slameval.metrics.relative import rpe
from slameval.metrics.subtrajectory import rel
from slameval.runs import load_config, run_bench
from slameval.synthetic import make_pair


def write(path, text: str) -> str:
    path.write_text(textwrap.dedent(text).lstrip("\n"))
    return str(path)


@pytest.fixture(scope="module")
def synth(tmp_path_factory):
    """2 sequences x 2 algorithms x 3 trials of synthetic pairs; alg 'bad' is noisier."""
    root = tmp_path_factory.mktemp("synth")
    for s, start in (("seqA", 1.7e9), ("seqB", 1.8e9)):
        for a, noise in (("good", 0.005), ("bad", 0.03)):
            (root / a).mkdir(exist_ok=True)
            for t in range(3):
                ref, est, _ = make_pair(1500, start_s=start, seed=100 * t + int(noise * 1000), noise_m=noise)
                write_trajectory(str(root / f"gt_{s}.txt"), ref, "tum")
                write_trajectory(str(root / a / f"{s}_{t}.txt"), est, "tum")
    return root


def synth_config(root, extra: str = "", metrics: str = "ape: {align: se3}\nrpe: {delta: 1, delta_unit: m}") -> str:
    text = ("sequences: {seqA: gt_seqA.txt, seqB: gt_seqB.txt}\n"
            "algorithms:\n"
            '  good: {estimate: "good/{sequence}_{trial}.txt"}\n'
            '  bad: {estimate: "bad/{sequence}_{trial}.txt"}\n'
            "metrics:\n" + "".join(f"  {line}\n" for line in metrics.splitlines()) + extra)
    path = root / "bench.yaml"
    path.write_text(text)
    return str(path)


def test_bench_numbers_equal_direct_calls(tmp_path, synthetic):
    gt, orb = synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt")
    kgt, korb = synthetic("kitti_groundtruth.txt"), synthetic("kitti_estimate.txt")
    cfg = write(tmp_path / "b.yaml", f"""
        sequences:
          tum: {gt}
          kitti00: {{groundtruth: {kgt}, format: kitti}}
        algorithms:
          orb: {{estimate: "{os.path.dirname(orb)}/{{sequence}}_estimate.txt"}}
          orbk: {{estimate: {korb}, format: kitti, sequences: [kitti00]}}
        metrics:
          ape: {{align: se3}}
          ape_rot: {{type: ape, relation: rot, align: se3}}
          rpe: {{delta: 1, delta_unit: m}}
          rel: {{}}
          kitti: {{}}
    """)
    res = run_bench(load_config(cfg), jobs=2, progress=False)
    got = {(o.algorithm, o.sequence, o.metric): o for o in res.outcomes}
    g, e = read_trajectory(gt), read_trajectory(orb)
    a = ape(g, e, align="se3", sync=SyncOptions())
    assert got[("orb", "tum", "ape")].values["rmse"] == a.stats.rmse
    assert got[("orb", "tum", "ape")].values["rmse_pct"] == a.rmse_pct
    np.testing.assert_array_equal(got[("orb", "tum", "ape")].errors, a.errors)
    rot = ape(g, e, relation="rot", align="se3")
    assert got[("orb", "tum", "ape_rot")].values["rmse"] == rot.stats.rmse
    assert got[("orb", "tum", "rpe")].values == rpe(g, e, delta=1, delta_unit="m").values()
    r = rel(g, e)
    assert got[("orb", "tum", "rel")].values["trans_pct.mean"] == pytest.approx(
        np.mean(np.concatenate([x.errors["trans_pct"] for x in r.lengths])), rel=1e-15)
    length0 = r.lengths[0]
    assert got[("orb", "tum", "rel")].values[f"{length0.length:g}m.trans.median"] == length0.stats["trans"].median
    # the TUM estimate (10 m) is too short for KITTI's 100 m segments: a failed run, not a crash
    assert got[("orb", "tum", "kitti")].status == "failed"
    assert "no KITTI segment" in got[("orb", "tum", "kitti")].error
    k = kitti_odometry(read_trajectory(kgt, "kitti"), read_trajectory(korb, "kitti"))
    kv = got[("orbk", "kitti00", "kitti")].values
    assert (kv["t_err_pct"], kv["r_err_deg_per_100m"], kv["n_segments"]) == (k.t_err_pct, k.r_err_deg_per_100m,
                                                                            k.n_segments)
    # orb's pattern on kitti00 names kitti00_estimate.txt, which does not exist: failed, once per metric
    assert all(not got[("orb", "kitti00", m)].ok for m in ("ape", "rpe", "kitti"))
    assert res.n_failed == 1 + 5 + 0  # tum kitti, and the 5 metrics of orb on kitti00
    s = res.summary("orb", "tum", "ape")
    assert s.n_ok == s.n_trials == 1 and s.trials["rmse"]["mean"] == a.stats.rmse


def test_multi_trial_statistics(synth):
    res = run_bench(load_config(synth_config(synth)), jobs=2, progress=False)
    assert len(res.outcomes) == 2 * 2 * 3 * 2 and res.n_failed == 0
    g = read_trajectory(str(synth / "gt_seqB.txt"))
    direct = [ape(g, read_trajectory(str(synth / "bad" / f"seqB_{t}.txt")), align="se3") for t in range(3)]
    rmses = np.array([d.stats.rmse for d in direct])
    s = res.summary("bad", "seqB", "ape")
    assert (s.n_trials, s.n_ok) == (3, 3)
    t = s.trials["rmse"]
    assert t["mean"] == pytest.approx(rmses.mean(), rel=1e-15) and t["median"] == np.median(rmses)
    assert (t["min"], t["max"]) == (rmses.min(), rmses.max())
    assert t["std"] == pytest.approx(rmses.std(), rel=1e-12)
    pooled = error_stats(np.concatenate([d.errors for d in direct]))
    assert s.pooled["rmse"] == pytest.approx(pooled.rmse, rel=1e-15) and s.pooled["n"] == pooled.n
    # a process pool and inline give the same numbers
    inline = run_bench(load_config(synth_config(synth)), jobs=1, progress=False)
    assert [o.values for o in inline.outcomes] == [o.values for o in res.outcomes]


def test_failed_runs_are_reported_and_counted_never_stop_the_others(tmp_path, synth):
    d = tmp_path / "est"
    d.mkdir()
    os.symlink(synth / "good" / "seqA_0.txt", d / "seqA_0.txt")
    os.symlink(synth / "good" / "seqA_2.txt", d / "seqA_2.txt")
    ref, est, _ = make_pair(300, start_s=1.0e9)  # another time range: no pose pairs
    write_trajectory(str(d / "seqB_0.txt"), est, "tum")
    (d / "seqB_1.txt").write_text("not a trajectory\n")
    cfg = write(tmp_path / "b.yaml", f"""
        root: {synth}
        sequences: {{seqA: gt_seqA.txt, seqB: gt_seqB.txt}}
        algorithms: {{x: {{estimate: "{d}/{{sequence}}_{{trial}}.txt", trials: 3}}}}
        metrics: {{ape: {{align: se3}}}}
    """)
    res = run_bench(load_config(cfg), jobs=2, progress=False)
    status = {(o.sequence, o.trial): (o.status, o.error) for o in res.outcomes}
    assert status[("seqA", "0")] == ("ok", None) and status[("seqA", "2")] == ("ok", None)
    assert "missing file" in status[("seqA", "1")][1]
    assert "no pose pairs" in status[("seqB", "0")][1]
    assert status[("seqB", "1")][0] == "failed" and "seqB_1.txt" in status[("seqB", "1")][1]
    assert "missing file" in status[("seqB", "2")][1]
    assert res.n_failed == 4
    assert res.summary("x", "seqA", "ape").n_ok == 2 and res.summary("x", "seqB", "ape").n_ok == 0
    from slameval.runs.bench_tables import markdown

    md = markdown(res)
    assert "| x         | " in md and "(2/3 ok)" in md and "| failed" in md
    assert "6 runs, 2 ok, 4 failed" in md and "### Failed runs" in md


def test_tables_in_every_format(tmp_path, synth):
    from slameval.runs import bench_tables as tables

    res = run_bench(load_config(synth_config(synth)), jobs=2, progress=False)
    md = tables.markdown(res)
    good, bad = res.summary("good", "seqA", "ape").trials["rmse"], res.summary("bad", "seqA", "ape").trials["rmse"]
    assert good["mean"] < bad["mean"]
    f = tables.fmt
    cov = f(res.summary("good", "seqA", "ape").trials["coverage_pct"]["mean"], 3)
    assert f"**{f(good['mean'])}, {f(good['median'])} ({f(good['min'])} - {f(good['max'])}) [{cov} %]**" in md
    assert f"| {f(bad['mean'])}, {f(bad['median'])} ({f(bad['min'])} - {f(bad['max'])})" in md
    tex = tables.latex(res, cell="median")
    assert tex.count(r"\toprule") == 2 and tex.count(r"\bottomrule") == 2 and r"\midrule" in tex
    assert rf"\textbf{{{f(good['median'])} {{[}}{cov}\,\%{{]}}}}" in tex and "rpe\\_1m" not in tex.split("caption")[0]
    rows = list(csv.DictReader(io.StringIO(tables.to_csv(res))))
    row = next(r for r in rows if (r["metric"], r["algorithm"], r["sequence"]) == ("ape", "good", "seqA"))
    assert float(row["mean"]) == good["mean"] and row["best"] == "1" and row["n_ok"] == "3"
    data = json.loads(tables.render(res, "json"))
    assert data["format"] == "slameval-bench-results" and len(data["runs"]) == 24
    pooled = tables.markdown(res, stat="max", cell="pooled")
    assert "ape: APE trans, align se3; max [m], all trials' errors pooled" in pooled
    assert f(res.summary("bad", "seqB", "ape").pooled["max"]) in pooled


def test_cli_gates_exit_status_and_junit(tmp_path, synth, capsys):
    cfg = synth_config(synth)
    good = res_rmse(synth, "good")
    bad = res_rmse(synth, "bad")
    threshold = (max(good) + min(bad)) / 2
    junit = tmp_path / "j.xml"
    rc = main(["bench", cfg, "--no-record", "-q", "--fail-if", f"ape.rmse > {threshold}", "--fail-if",
               "seqA: rpe.rmse > 100", "--junit", str(junit), "-o", str(tmp_path / "t.json")])
    out = capsys.readouterr().out
    assert rc == 1
    assert "Regression gates: 6 of 18 checks failed" in out
    assert out.count(f"ape.rmse > {threshold}") >= 6
    tree = ET.parse(junit).getroot()
    cases = tree.findall(".//testcase")
    assert len(cases) == 12 + 6 + 6  # 12 ape runs x gate 1, 6 seqA rpe runs x gate 2, 6 seqB rpe runs ungated
    failures = [c for c in cases if c.find("failure") is not None]
    assert len(failures) == 6 and all(c.get("classname").startswith("bad.") for c in failures)
    assert tree.get("failures") == "6" and tree.get("errors") == "0"
    data = json.loads((tmp_path / "t.json").read_text())
    assert sum(not g["passed"] for g in data["gates"]) == 6
    # passing gates: exit 0; aggregate gate over trials
    rc = main(["bench", cfg, "--no-record", "-q", "--fail-if", f"good/*: max(ape.rmse) > {max(good) * 1.0001}"])
    assert rc == 0 and "all 2 checks passed" in capsys.readouterr().out
    rc = main(["bench", cfg, "--no-record", "-q", "--fail-if", f"good/*: max(ape.rmse) > {max(good) * 0.9999}"])
    assert rc == 1


def res_rmse(root, alg: str) -> list[float]:
    out = []
    for s in ("seqA", "seqB"):
        g = read_trajectory(str(root / f"gt_{s}.txt"))
        out += [ape(g, read_trajectory(str(root / alg / f"{s}_{t}.txt")), align="se3").stats.rmse
                for t in range(3)]
    return out


def test_figures_and_report(tmp_path, synth, capsys):
    cfg = synth_config(synth, metrics="ape: {align: se3}")
    figs, report = tmp_path / "figs", tmp_path / "r.html"
    assert main(["bench", cfg, "--no-record", "-q", "--plot", str(figs), "--report", str(report)]) == 0
    names = sorted(os.listdir(figs))
    assert names == ["ape_overview.png", "ape_seqA_box.png", "ape_seqB_box.png"]
    for n in names:
        assert (figs / n).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    page = report.read_text()
    assert page.startswith("<!DOCTYPE html>") and page.count("data:image/png;base64,") == 3
    assert "default-src 'none'" in page and '<td class="best">' in page
