"""The SQLite history: one row per distinct result, new rows for changed input, concurrent
writers in real processes, a SIGKILL'ed writer, ``slameval history`` and ``slameval compare``."""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import signal
import sqlite3
import subprocess
import sys
import time

import numpy as np
import pytest

from slameval.cli import main
from slameval.core.options import options_dict
from slameval.formats import write_trajectory
from slameval.metrics.absolute import ApeOptions
from slameval.runs.history import History
from slameval.synthetic import make_pair


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    """One sequence, algorithm 'a' with 4 trials, and a config for it."""
    root = tmp_path_factory.mktemp("hist")
    (root / "a").mkdir()
    for t in range(4):
        ref, est, _ = make_pair(800, seed=t)
        write_trajectory(str(root / "a" / f"s1_{t}.txt"), est, "tum")
    write_trajectory(str(root / "gt_s1.txt"), ref, "tum")
    return root


def config(root, path=None, estimate="a/{sequence}_{trial}.txt", trials="") -> str:
    p = path or root / "bench.yaml"
    p.write_text(f"root: {root}\nsequences: {{s1: gt_s1.txt}}\nalgorithms:\n  a: {{estimate: '{estimate}'{trials}}}\n"
                 "metrics: {ape: {align: se3}, rpe: {delta: 1, delta_unit: m}}\n")
    return str(p)


def rows(db: str, table: str = "results") -> int:
    with sqlite3.connect(db) as c:
        return c.execute(f"SELECT COUNT(*) FROM {table}").fetchone()[0]


def test_same_result_twice_is_one_row_changed_estimate_is_a_new_row(tmp_path, tree):
    db = str(tmp_path / "h.db")
    cfg = config(tree)
    assert main(["bench", cfg, "-q", "--db", db, "--label", "commit=aaa"]) == 0
    assert (rows(db), rows(db, "benches"), rows(db, "bench_runs")) == (8, 1, 8)
    assert main(["bench", cfg, "-q", "--db", db, "--label", "commit=bbb"]) == 0
    assert (rows(db), rows(db, "benches"), rows(db, "bench_runs")) == (8, 2, 16)
    with sqlite3.connect(db) as c:
        assert c.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        (opts, stats, ref_sha, est_sha, version), = c.execute(
            "SELECT options, stats, ref_sha256, est_sha256, version FROM results r JOIN bench_runs br "
            "ON br.result_id = r.id WHERE br.bench_id = 1 AND br.trial = '2' AND br.metric = 'ape'").fetchall()
    import hashlib

    import slameval

    assert est_sha == hashlib.sha256((tree / "a" / "s1_2.txt").read_bytes()).hexdigest()
    assert ref_sha == hashlib.sha256((tree / "gt_s1.txt").read_bytes()).hexdigest()
    assert json.loads(opts)["metric"] == options_dict(ApeOptions(align="se3"))
    assert version == slameval.__version__ and json.loads(stats)["n"] > 0
    # a changed estimate: a new row, never the stale one
    changed = tmp_path / "changed"
    (changed / "a").mkdir(parents=True)
    for t in range(4):
        os.symlink(tree / "a" / f"s1_{t}.txt", changed / "a" / f"s1_{t}.txt")
    _, est, _ = make_pair(800, seed=99)
    os.unlink(changed / "a" / "s1_3.txt")
    write_trajectory(str(changed / "a" / "s1_3.txt"), est, "tum")
    os.symlink(tree / "gt_s1.txt", changed / "gt_s1.txt")
    assert main(["bench", config(changed), "-q", "--db", db]) == 0
    assert rows(db) == 10
    with History(db) as h:
        latest = {(r["trial"], r["metric"]): r for r in h.bench_runs(h.resolve("@-1"))}
        first = {(r["trial"], r["metric"]): r for r in h.bench_runs(h.resolve("@1"))}
    assert latest[("3", "ape")]["values"] != first[("3", "ape")]["values"]
    assert latest[("0", "ape")]["values"] == first[("0", "ape")]["values"]


def test_a_changed_read_option_is_a_new_row(tmp_path, tree):
    """Same files, but duplicates dropped: other poses, so another result, never the stale one."""
    db = str(tmp_path / "h.db")
    dup = tmp_path / "dup"
    (dup / "a").mkdir(parents=True)
    lines = (tree / "a" / "s1_0.txt").read_text().splitlines(keepends=True)
    (dup / "a" / "s1_0.txt").write_text("".join(line for line in lines for _ in (0, 1)))  # every pose twice
    os.symlink(tree / "gt_s1.txt", dup / "gt_s1.txt")
    counts = []
    for reading in ("drop_duplicates: false", "drop_duplicates: true", "duplicates: first", "duplicates: last",
                    "duplicates: last, ignore_covariances: true"):
        (dup / "bench.yaml").write_text(
            f"root: {dup}\nsequences: {{s1: gt_s1.txt}}\n"
            f"algorithms:\n  a: {{estimate: 'a/{{sequence}}_{{trial}}.txt', {reading}}}\n"
            "metrics: {ape: {align: se3}}\n")
        assert main(["bench", str(dup / "bench.yaml"), "-q", "--db", db]) == 0
        counts.append(rows(db))
    # duplicates first is the old drop_duplicates: the same identity, no new row; last and
    # ignore_covariances are new ones
    assert counts == [1, 2, 2, 3, 4]
    with History(db) as h:
        n = [h.bench_runs(h.resolve(k))[0]["values"]["n"] for k in ("@1", "@2", "@4")]
    assert n[0] == 2 * n[1] and n[2] == n[1]


def _writer(db: str, worker: int, batches: int, per_batch: int, go) -> None:
    h = History(db, timeout=120)
    go.wait(60)  # all writers start together
    bench = h.start_bench(title=f"w{worker}")
    for b in range(batches):
        h.record(bench, [fake_outcome(worker, b, i) for i in range(per_batch)])
    h.finish_bench(bench, batches * per_batch, 0)
    h.close()


def fake_outcome(worker: int, batch: int, i: int) -> dict:
    return {"algorithm": f"w{worker}", "sequence": "s", "trial": f"{batch}.{i}", "metric": "ape", "kind": "ape",
            "status": "ok", "error": None, "values": {"rmse": worker + batch / 1000 + i / 1e6},
            "options": {"align": "se3"}, "sync": {}, "ref": "gt", "est": f"e{worker}_{batch}_{i}",
            "ref_sha256": "0" * 64, "est_sha256": f"{worker:08d}{batch:08d}{i:08d}".ljust(64, "0")}


def test_concurrent_writers_in_real_processes_lose_no_row(tmp_path):
    db = str(tmp_path / "c.db")
    n_workers, batches, per_batch = 4, 40, 5
    ctx = mp.get_context("spawn")
    History(db).close()  # created once; the writers then race on it
    go = ctx.Event()
    procs = [ctx.Process(target=_writer, args=(db, w, batches, per_batch, go)) for w in range(n_workers)]
    for p in procs:
        p.start()
    time.sleep(0.5)
    go.set()
    for p in procs:
        p.join(120)
        assert p.exitcode == 0
    assert rows(db) == n_workers * batches * per_batch
    assert rows(db, "bench_runs") == n_workers * batches * per_batch
    assert rows(db, "benches") == n_workers
    with sqlite3.connect(db) as c:
        assert c.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        assert c.execute("SELECT COUNT(*) FROM benches WHERE status='finished'").fetchone()[0] == n_workers


KILL_WRITER = """
import sys
from slameval.runs.history import History
sys.path.insert(0, {tests!r})
from test_runs_history import fake_outcome
h = History({db!r})
bench = h.start_bench(title="doomed")
for b in range(100000):
    h.record(bench, [fake_outcome(0, b, i) for i in range(7)])
    print(b, flush=True)
"""


def test_sigkilled_writer_leaves_a_consistent_database(tmp_path):
    db = str(tmp_path / "k.db")
    code = KILL_WRITER.format(tests=os.path.dirname(__file__), db=db)
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    acknowledged = -1
    for line in p.stdout:
        acknowledged = int(line)
        if acknowledged >= 30:
            break
    os.kill(p.pid, signal.SIGKILL)  # wherever it is: usually inside the next transaction
    p.wait(10)
    n = rows(db)
    assert n % 7 == 0 and n >= 7 * (acknowledged + 1)  # whole batches only, every acknowledged one
    with sqlite3.connect(db) as c:
        assert c.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        assert c.execute("SELECT COUNT(*) FROM bench_runs WHERE result_id IS NULL").fetchone()[0] == 0
        assert c.execute("SELECT status FROM benches").fetchall() == [("running",)]
    with History(db) as h:  # still usable
        h.record(h.start_bench(), [fake_outcome(1, 0, 0)])
    assert rows(db) == n + 1


def test_sigkilled_bench_keeps_its_finished_rows(tmp_path, tree):
    """A bench blocked on its last input (a FIFO nobody writes) is killed: the runs it had
    finished are in the database, complete; running it again completes without duplicates."""
    d = tmp_path / "t"
    (d / "a").mkdir(parents=True)
    os.symlink(tree / "gt_s1.txt", d / "gt_s1.txt")
    for t in range(11):
        _, est, _ = make_pair(300, seed=50 + t)
        write_trajectory(str(d / "a" / f"s1_{t}.txt"), est, "tum")
    os.mkfifo(d / "a" / "s1_11.txt")
    cfg = config(d, trials=", trials: 12")
    db = str(tmp_path / "b.db")
    exe = os.path.join(os.path.dirname(sys.executable), "slameval")
    p = subprocess.Popen([exe, "bench", cfg, "-q", "--jobs", "1", "--db", db], stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL)
    # chunks of 3 tasks (12 tasks, 1 worker): 3 chunks are recorded, the 4th blocks on the FIFO
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        if os.path.exists(db) and _safe_rows(db) >= 18:
            break
        time.sleep(0.02)
    time.sleep(0.2)
    assert p.poll() is None
    os.kill(p.pid, signal.SIGKILL)
    p.wait(10)
    assert rows(db) == 18 and rows(db, "bench_runs") == 18
    with History(db) as h:
        (entry,) = h.benches()
        assert entry["status"] == "running"
        runs = h.bench_runs(entry["id"])
        assert sorted({int(r["trial"]) for r in runs}) == list(range(9))
        assert all(r["status"] == "ok" and r["values"]["n"] > 0 for r in runs)
    os.unlink(d / "a" / "s1_11.txt")
    _, est, _ = make_pair(300, seed=61)
    write_trajectory(str(d / "a" / "s1_11.txt"), est, "tum")
    assert main(["bench", cfg, "-q", "--db", db]) == 0
    assert rows(db) == 24 and rows(db, "bench_runs") == 18 + 24


def _safe_rows(db: str) -> int:
    try:
        return rows(db)
    except sqlite3.OperationalError:
        return 0


def test_history_command_trend_and_compare(tmp_path, tree, capsys):
    db = str(tmp_path / "t.db")
    cfg = config(tree)
    assert main(["bench", cfg, "-q", "--db", db, "--label", "commit=c1", "-o", str(tmp_path / "base.json")]) == 0
    worse = tmp_path / "worse"
    (worse / "a").mkdir(parents=True)
    os.symlink(tree / "gt_s1.txt", worse / "gt_s1.txt")
    for t in range(4):
        if t == 1:
            _, est, _ = make_pair(800, seed=t, noise_m=0.05)
            write_trajectory(str(worse / "a" / "s1_1.txt"), est, "tum")
        else:
            os.symlink(tree / "a" / f"s1_{t}.txt", worse / "a" / f"s1_{t}.txt")
    assert main(["bench", config(worse), "-q", "--db", db, "--label", "commit=c2",
                 "-o", str(tmp_path / "cur.json")]) == 0
    capsys.readouterr()

    assert main(["history", "--db", db, "--list"]) == 0
    out = capsys.readouterr().out
    assert "commit=c1" in out and "commit=c2" in out and "finished" in out

    assert main(["history", "--db", db, "--metric", "ape.rmse", "--format", "json", "--plot",
                 str(tmp_path / "trend.png"), "--report", str(tmp_path / "trend.html")]) == 0
    points = json.loads(capsys.readouterr().out)
    assert [(p["bench_id"], p["n"], p["labels"]["commit"]) for p in points] == [(1, 4, "c1"), (2, 4, "c2")]
    base = json.loads((tmp_path / "base.json").read_text())
    rmses = [r["values"]["rmse"] for r in base["runs"] if r["metric"] == "ape"]
    assert points[0]["mean"] == pytest.approx(np.mean(rmses), rel=1e-14) and points[0]["max"] == max(rmses)
    assert points[1]["mean"] > points[0]["mean"]
    assert (tmp_path / "trend.png").read_bytes()[:4] == b"\x89PNG"
    assert "<img" in (tmp_path / "trend.html").read_text()
    assert main(["history", "--db", db, "--metric", "ape.rmse", "--label", "commit=c2"]) == 0
    out = capsys.readouterr().out
    assert "commit=c2" in out and "commit=c1" not in out

    # compare: results files and history entries give the same verdicts
    for a, b in ((str(tmp_path / "base.json"), str(tmp_path / "cur.json")), ("@1", "@-1")):
        assert main(["compare", a, b, "--db", db, "--json"]) == 0
        data = json.loads(capsys.readouterr().out)
        worse_rows = [(c["trial"], c["metric"], c["value"]) for c in data["changes"] if c["status"] == "worse"]
        assert ("1", "ape", "rmse") in worse_rows and all(t == "1" for t, _, _ in worse_rows)
        same = [c for c in data["changes"] if c["trial"] == "0"]
        assert same and all(c["status"] == "same" and c["note"] == "same inputs" for c in same)
        assert main(["compare", a, b, "--db", db, "--fail-on-worse"]) == 1
        assert "WORSE" in capsys.readouterr().out
    assert main(["compare", "@1", "@1", "--db", db, "--fail-on-worse"]) == 0
    capsys.readouterr()
    assert main(["compare", "@7", "@1", "--db", db]) == 2
    assert "has no entry 7" in capsys.readouterr().err


def test_interrupted_bench_is_marked_and_a_bad_scheduler_records_nothing(tmp_path, tree, monkeypatch):
    import slameval.runs as runs
    from slameval.core.errors import SlamevalError

    db = str(tmp_path / "h.db")
    cfg = runs.load_config(config(tree))
    with pytest.raises(SlamevalError):
        runs.run_bench(cfg, db=db, scheduler="local:0", progress=False)
    assert not os.path.exists(db) or rows(db, "benches") == 0

    def stopped(*args, **kwargs):
        raise KeyboardInterrupt

    import slameval.runs.benchmark as benchmark

    monkeypatch.setattr(benchmark, "execute", stopped)
    with pytest.raises(KeyboardInterrupt):
        runs.run_bench(cfg, db=db, progress=False)
    with sqlite3.connect(db) as c:
        assert c.execute("SELECT status FROM benches").fetchall() == [("interrupted",)]
