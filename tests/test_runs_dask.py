"""``slameval bench --scheduler``: the same benchmark on a real Dask distributed LocalCluster
of two worker processes on loopback; the coordinator alone writes the history."""

from __future__ import annotations

import sqlite3

import pytest

from slameval.cli import main
from slameval.formats import write_trajectory
from slameval.runs import load_config, run_bench
from slameval.synthetic import make_pair

distributed = pytest.importorskip("distributed")


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as c:
        yield c


def test_dask_gives_the_pool_numbers_and_the_coordinator_records(tmp_path, synthetic, cluster, capsys):
    d = tmp_path / "est"
    d.mkdir()
    for t in range(5):
        ref, est, _ = make_pair(1000, seed=t)
        write_trajectory(str(d / f"syn_{t}.txt"), est, "tum")
    write_trajectory(str(tmp_path / "gt_syn.txt"), ref, "tum")
    cfg = tmp_path / "b.yaml"
    cfg.write_text(
        f"sequences:\n  syn: gt_syn.txt\n  fr2_desk: {synthetic('tum_groundtruth.txt')}\n"
        "algorithms:\n  a: {estimate: 'est/{sequence}_{trial}.txt'}\n"
        f"  orb: {{estimate: {synthetic('tum_estimate.txt')}, sequences: [fr2_desk]}}\n"
        "metrics: {ape: {align: se3}, rpe: {delta: 1, delta_unit: m}}\n")
    config = load_config(str(cfg))
    pool = run_bench(config, jobs=2, progress=False)
    db = str(tmp_path / "d.db")
    dask = run_bench(config, scheduler=cluster.scheduler_address, db=db, progress=False)
    assert [o.run_key for o in dask.outcomes] == [o.run_key for o in pool.outcomes]
    assert [o.values for o in dask.outcomes] == [o.values for o in pool.outcomes]
    assert [o.status for o in dask.outcomes].count("failed") == 2  # a on fr2_desk: no file, ape and rpe
    assert dask.summary("a", "syn", "ape").trials["rmse"] == pool.summary("a", "syn", "ape").trials["rmse"]
    with sqlite3.connect(db) as c:
        assert c.execute("SELECT COUNT(*) FROM results").fetchone()[0] == 12
        assert c.execute("SELECT COUNT(*) FROM bench_runs").fetchone()[0] == 14
    # the command line, with a gate
    assert main(["bench", str(cfg), "-q", "--no-record", "--scheduler", cluster.scheduler_address,
                 "--fail-if", "orb/*: ape.rmse > 0.005"]) == 1
    assert "1 of 1 checks failed" in capsys.readouterr().out


def test_unreachable_scheduler_is_a_one_line_error(tmp_path, synthetic, capsys):
    cfg = tmp_path / "b.yaml"
    cfg.write_text(f"sequences: {{s: {synthetic('tum_groundtruth.txt')}}}\n"
                   f"algorithms: {{orb: {synthetic('tum_estimate.txt')}}}\nmetrics: [ape]\n")
    assert main(["bench", str(cfg), "-q", "--no-record", "--scheduler", "tcp://127.0.0.1:9",
                 "--scheduler-timeout", "1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("slameval: error: cannot reach the Dask scheduler at tcp://127.0.0.1:9") and \
        len(err.strip().splitlines()) == 1


def test_scheduler_local_starts_its_own_cluster(tmp_path, synthetic, capsys):
    cfg = tmp_path / "b.yaml"
    cfg.write_text(f"sequences: {{s: {synthetic('tum_groundtruth.txt')}}}\n"
                   f"algorithms: {{orb: {synthetic('tum_estimate.txt')}}}\nmetrics: {{ape: {{align: se3}}}}\n")
    assert main(["bench", str(cfg), "-q", "--db", str(tmp_path / "l.db"), "--scheduler", "local:2",
                 "--format", "json"]) == 0
    import json

    from slameval import ape, read_trajectory

    data = json.loads(capsys.readouterr().out)
    direct = ape(read_trajectory(synthetic("tum_groundtruth.txt")), read_trajectory(synthetic("tum_estimate.txt")),
                 align="se3")
    assert data["runs"][0]["values"]["rmse"] == direct.stats.rmse and data["bench_id"] == 1
