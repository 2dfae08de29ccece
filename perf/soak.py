"""Soak test of slameval as a process: kill -9 of ``bench``, parallel history writers, and
signals at random moments; prints what is left behind.

Each of ``--rounds`` rounds does three things, on synthetic data made once in ``--work``
(default perf/out/soak, gitignored):

1. kill -9: ``bench --record --db kill.db -j 2`` on 480 runs (~4 s; with ``--dask`` also
   ``--scheduler local:2``), killed at a random moment (0.1-2.5 s after its workers
   appeared); then, 2 s later, the processes it started that still run (orphans), and the
   history: intact (``PRAGMA integrity_check``, ``foreign_key_check``), the killed entries
   left ``running`` with the runs they committed.
2. parallel writers: 8-12 ``bench --record --db same.db`` at once on the same 20 runs (10
   estimates, ape and rpe); every
   one must exit 0 and its entry be ``finished``; rows expected vs present (``benches``, one
   ``bench_runs`` row per run and entry, ``results`` shared: one per distinct run).
3. signals: SIGINT, SIGTERM or SIGHUP at a random moment of ``ape`` or ``convert`` on a
   48 MB ground truth; expected: exit 128 + N, one line, no traceback, the output of
   ``convert`` absent or whole (never partial), no temporary file left. A signal sent before
   the process handles signals (the interpreter starting, before ``slameval.cli`` is
   imported: told by /proc/PID/status) is Python's, counted apart.

At the end: one table of expected vs found, orphan processes and leftover temporary files
(``.slameval-*`` / ``*.tmp`` anywhere under the work folder). Linux only (/proc). Exit status
1 when anything was wrong.

    python perf/soak.py --rounds 5
    python perf/soak.py --rounds 20 --signals 20 --cmd /path/to/slameval
"""

from __future__ import annotations

import argparse
import hashlib
import os
import random
import shutil
import signal
import sqlite3
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))

from procfs import alive, descendants, handles_signals, wait_for  # noqa: E402  (tests/procfs.py)

SIGNALS = ("SIGINT", "SIGTERM", "SIGHUP")


# ------------------------------------------------------------------------------- data


def make_data(work: Path, python: str) -> dict:
    """The configs and files, made once (kept between runs)."""
    work.mkdir(parents=True, exist_ok=True)
    marker = work / "data.v3.ok"
    if not marker.exists():
        script = f"""
import os
from slameval.formats import write_trajectory
from slameval.synthetic import make_pair
w = {str(work)!r}
ref, est, _ = make_pair(20_000, seed=5)
write_trajectory(w + "/gt.txt", ref, "tum")
os.makedirs(w + "/a", exist_ok=True)
write_trajectory(w + "/a/s_0.txt", est, "tum")
for t in range(1, 240):
    if not os.path.exists(w + f"/a/s_{{t}}.txt"):
        os.link(w + "/a/s_0.txt", w + f"/a/s_{{t}}.txt")
os.makedirs(w + "/b", exist_ok=True)
for t in range(10):  # ten different estimates: ten distinct results per metric
    write_trajectory(w + f"/b/s_{{t}}.txt", make_pair(20_000, seed=100 + t)[1], "tum")
ref, est, _ = make_pair(60_000, seed=3)
write_trajectory(w + "/big_gt.txt", ref, "tum")
write_trajectory(w + "/big_est.txt", est, "tum")
"""
        subprocess.run([python, "-c", script], check=True, timeout=600)
        marker.write_text("ok\n")
    metrics = "metrics:\n  ape: {align: se3}\n  rpe: {delta: 1, delta_unit: m}\n"
    (work / "kill.yaml").write_text('sequences: {s: gt.txt}\nalgorithms: {a: {estimate: "a/{sequence}_{trial}.txt"}}\n'
                                    + metrics)
    (work / "small.yaml").write_text('sequences: {s: gt.txt}\nalgorithms: {b: {estimate: "b/{sequence}_{trial}.txt"}}\n'
                                     + metrics)
    return {"kill_runs": 480, "small_runs": 20}


# ------------------------------------------------------------------------------- the phases


class Soak:
    def __init__(self, cmd: str, work: Path, rng: random.Random):
        self.cmd, self.work, self.rng = cmd, work, rng
        self.env = {k: v for k, v in os.environ.items() if k != "SLAMEVAL_DEBUG"}
        self.rows: list[tuple[str, str, str, str]] = []  # (what, expected, found, ok)
        self.orphans: list[int] = []
        self.problems: list[str] = []
        self.signal_outcomes: Counter = Counter()
        self.kills = 0
        self.writer_rounds: list[tuple[int, int, int, int, int]] = []

    def start(self, *args: str, **kw) -> subprocess.Popen:
        kw.setdefault("stdout", subprocess.DEVNULL)
        kw.setdefault("stderr", subprocess.PIPE)
        return subprocess.Popen([self.cmd, *args], cwd=self.work, env=self.env, text=True, **kw)

    # 1 -------------------------------------------------------------------------------
    def kill_9(self, *how: str) -> None:
        p = self.start("bench", "kill.yaml", "-q", "--db", "kill.db", *(how or ("-j", "2")))
        wait_for(lambda: len(descendants(p.pid)) >= 2 or p.poll() is not None, 30, every=0.01)
        time.sleep(self.rng.uniform(0.1, 2.5))
        kids = descendants(p.pid)
        if p.poll() is not None:
            self.problems.append(f"kill -9: bench ended by itself first (status {p.returncode})")
            p.communicate()
            return
        p.kill()
        p.wait(timeout=60)
        self.kills += 1
        time.sleep(2.0)
        left = [k for k in kids if alive(k)]
        self.orphans += left
        for k in left:
            self.problems.append(f"kill -9: process {k} of bench {' '.join(how)} still runs 2 s after")
        p.stderr.close()

    def check_kill_db(self, kill_runs: int) -> None:
        path = self.work / "kill.db"
        if not path.exists():
            self.rows.append(("kill -9: history entries", str(self.kills), "no database", "NO"))
            return
        with sqlite3.connect(path) as db:
            integrity = db.execute("PRAGMA integrity_check").fetchone()[0]
            fk = db.execute("PRAGMA foreign_key_check").fetchall()
            benches = db.execute("SELECT status, COUNT(*) FROM benches GROUP BY status").fetchall()
            per = db.execute("SELECT b.id, COUNT(r.bench_id) FROM benches b LEFT JOIN bench_runs r "
                             "ON r.bench_id = b.id GROUP BY b.id").fetchall()
            dangling = db.execute("SELECT COUNT(*) FROM bench_runs r WHERE r.result_id IS NOT NULL AND NOT EXISTS "
                                  "(SELECT 1 FROM results s WHERE s.id = r.result_id)").fetchone()[0]
        statuses = dict(benches)
        ok = integrity == "ok" and not fk and dangling == 0
        self.rows.append(("kill -9: history intact (integrity, foreign keys, results of runs)", "ok",
                          f"{integrity}, {len(fk)} bad keys, {dangling} missing results", "yes" if ok else "NO"))
        self.rows.append(("kill -9: entries left 'running' (one per kill)", str(self.kills),
                          str(statuses.get("running", 0)), "yes" if statuses.get("running", 0) == self.kills else "NO"))
        counts = sorted(n for _, n in per)
        self.rows.append((f"kill -9: runs committed per killed entry (of {kill_runs})", f"0..{kill_runs}",
                          f"min {counts[0]}, median {counts[len(counts) // 2]}, max {counts[-1]}" if counts else "-",
                          "yes" if all(0 <= n <= kill_runs for n in counts) else "NO"))

    # 2 -------------------------------------------------------------------------------
    def writers(self) -> None:
        n = self.rng.randint(8, 12)
        db = self.work / "same.db"
        before = self._counts(db)
        procs = [self.start("bench", "small.yaml", "-q", "--db", "same.db", "-j", "1",
                            "--label", f"writer={i}") for i in range(n)]
        statuses = []
        for p in procs:
            _, err = p.communicate(timeout=600)
            statuses.append(p.returncode)
            if p.returncode != 0:
                self.problems.append(f"writers: bench exit {p.returncode}: {err.strip().splitlines()[-1:]}")
        after = self._counts(db)
        self.writer_rounds.append((n, sum(s == 0 for s in statuses), after[0] - before[0], after[1] - before[1],
                                   after[2] - before[2]))

    @staticmethod
    def _counts(db: Path) -> tuple[int, int, int]:
        if not db.exists():
            return 0, 0, 0
        with sqlite3.connect(db) as c:
            return (c.execute("SELECT COUNT(*) FROM benches WHERE status='finished'").fetchone()[0],
                    c.execute("SELECT COUNT(*) FROM bench_runs").fetchone()[0],
                    c.execute("SELECT COUNT(*) FROM results").fetchone()[0])

    def check_writers(self, small_runs: int) -> None:
        n = sum(r[0] for r in self.writer_rounds)
        ok = sum(r[1] for r in self.writer_rounds)
        finished = sum(r[2] for r in self.writer_rounds)
        runs = sum(r[3] for r in self.writer_rounds)
        results = sum(r[4] for r in self.writer_rounds)
        expected_results = small_runs if self.writer_rounds else 0  # the same inputs: one row per run, ever
        self.rows.append(("writers: benches run at once (8-12 a round), exit 0", str(n), str(ok),
                          "yes" if ok == n else "NO"))
        self.rows.append(("writers: entries 'finished'", str(n), str(finished), "yes" if finished == n else "NO"))
        self.rows.append(("writers: bench_runs rows (runs x entries)", str(n * small_runs), str(runs),
                          "yes" if runs == n * small_runs else "NO"))
        self.rows.append(("writers: results rows (one per distinct run, shared)", str(expected_results),
                          str(results), "yes" if results == expected_results else "NO"))

    # 3 -------------------------------------------------------------------------------
    def durations(self) -> dict[str, float]:
        out = {}
        for what in ("ape", "convert"):
            t = time.monotonic()
            p = self.start(*self._args(what, self.work / "sig_probe"))
            p.communicate(timeout=600)
            out[what] = time.monotonic() - t
        shutil.rmtree(self.work / "sig_probe", ignore_errors=True)
        return out

    def _args(self, what: str, folder: Path) -> list[str]:
        if what == "ape":
            return ["ape", "big_gt.txt", "big_est.txt"]
        folder.mkdir(parents=True, exist_ok=True)
        return ["convert", "big_gt.txt", str(folder / "out.txt")]

    def reference_output(self) -> str:
        folder = self.work / "sig_ref"
        if not (folder / "out.txt").exists():
            p = self.start(*self._args("convert", folder))
            p.communicate(timeout=600)
        return hashlib.sha256((folder / "out.txt").read_bytes()).hexdigest()

    def one_signal(self, i: int, durations: dict[str, float], reference: str) -> None:
        what = self.rng.choice(("ape", "convert"))
        sig_name = self.rng.choice(SIGNALS)
        sig = getattr(signal, sig_name)
        folder = self.work / f"sig_{i}"
        p = self.start(*self._args(what, folder))
        time.sleep(self.rng.uniform(0, durations[what] * 0.95))
        handled = handles_signals(p.pid)
        finished_first = p.poll() is not None
        if not finished_first:
            p.send_signal(sig)
        _, err = p.communicate(timeout=600)
        lines = err.strip().splitlines()
        expected_line = "slameval: error: interrupted" if sig == signal.SIGINT else \
            f"slameval: error: terminated by {sig_name}"
        if finished_first:
            kind = "finished before the signal"
            good = p.returncode == 0
        elif not handled:
            kind = "sent before slameval handles signals (Python's)"
            good = True  # the interpreter's own behaviour: counted, not judged (a file left is still bad)
        else:
            kind = f"{what} {sig_name}"
            good = p.returncode in (128 + sig, 0) and (lines == [expected_line] if p.returncode else lines == [])
        # the output of convert: absent or whole; nothing else in its folder
        if what == "convert":
            names = sorted(x.name for x in folder.iterdir())
            extra = [n for n in names if n != "out.txt"]
            if extra:
                good = False
                self.problems.append(f"signals: {sig_name} of convert left {extra}")
            out = folder / "out.txt"
            if out.exists() and hashlib.sha256(out.read_bytes()).hexdigest() != reference:
                good = False
                self.problems.append(f"signals: {sig_name} of convert left a partial output ({out.stat().st_size} B)")
            shutil.rmtree(folder, ignore_errors=True)
        if not good:
            self.problems.append(f"signals: {what} {sig_name}: exit {p.returncode}, stderr {lines[:3]}")
        if "Traceback" in err and handled:
            self.problems.append(f"signals: {what} {sig_name}: a traceback")
        verdict = "not judged" if kind.startswith("sent before") and good else ("ok" if good else "BAD")
        self.signal_outcomes[(kind, verdict)] += 1
        if not handled and not finished_first:
            self.signal_outcomes[("  of which: exit -N (killed) / one line / a traceback",
                                  "-N" if p.returncode < 0 else ("one line" if len(lines) == 1 else "traceback"))] += 1

    def check_signals(self) -> None:
        sub = "  of which: exit -N (killed) / one line / a traceback"
        for (kind, verdict), n in sorted(self.signal_outcomes.items()):
            if kind != sub:
                self.rows.append((f"signals: {kind}", "-", str(n), verdict))
            if kind.startswith("sent before"):
                self.rows += [(f"signals: {sub}", "-", str(m), how)
                              for (k, how), m in sorted(self.signal_outcomes.items()) if k == sub]

    # -------------------------------------------------------------------------------
    def leftovers(self) -> list[str]:
        out = []
        for root, _, files in os.walk(self.work):
            for name in files:
                if name.startswith(".slameval-") or name.endswith(".tmp"):
                    out.append(os.path.relpath(os.path.join(root, name), self.work))
        return sorted(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=5, help="rounds of the three phases (default 5)")
    ap.add_argument("--signals", type=int, default=10, help="signals sent per round (default 10)")
    ap.add_argument("--cmd", default=str(Path(sys.executable).with_name("slameval")),
                    help="the slameval console script (default: the one beside this python)")
    ap.add_argument("--work", default=str(HERE / "out" / "soak"), help="work folder (default perf/out/soak)")
    ap.add_argument("--seed", type=int, default=None, help="random seed (default: random)")
    ap.add_argument("--dask", action="store_true",
                    help="also kill -9 a bench --scheduler local:2 each round (needs Dask distributed)")
    args = ap.parse_args(argv)
    if not sys.platform.startswith("linux"):
        print("soak.py reads /proc: Linux only", file=sys.stderr)
        return 2
    if args.rounds < 1 or args.signals < 0:
        ap.error("--rounds must be at least 1, --signals at least 0")
    seed = args.seed if args.seed is not None else random.randrange(1 << 30)
    work = Path(args.work).resolve()
    python = str(Path(args.cmd).with_name("python")) if Path(args.cmd).with_name("python").exists() else sys.executable
    sizes = make_data(work, python)
    for name in ("kill.db", "same.db"):  # judged per run: fresh
        for suffix in ("", "-wal", "-shm"):
            (work / (name + suffix)).unlink(missing_ok=True)
    soak = Soak(args.cmd, work, random.Random(seed))
    print(f"soak: {args.rounds} rounds, {args.signals} signals a round, seed {seed}, {args.cmd}, work {work}")
    durations = soak.durations()
    reference = soak.reference_output()
    print(f"  ape takes {durations['ape']:.2f} s, convert {durations['convert']:.2f} s here")
    t0 = time.monotonic()
    for r in range(args.rounds):
        soak.kill_9()
        if args.dask:
            soak.kill_9("--scheduler", "local:2")
        soak.writers()
        for i in range(args.signals):
            soak.one_signal(r * args.signals + i, durations, reference)
        print(f"  round {r + 1}/{args.rounds} done ({time.monotonic() - t0:.0f} s)", flush=True)
    soak.check_kill_db(sizes["kill_runs"])
    soak.check_writers(sizes["small_runs"])
    soak.check_signals()
    left = soak.leftovers()
    soak.rows.append(("orphan processes (2 s after kill -9)", "0", str(len(soak.orphans)),
                      "yes" if not soak.orphans else "NO"))
    soak.rows.append(("leftover temporary files (.slameval-*, *.tmp)", "0", str(len(left)),
                      "yes" if not left else "NO"))
    width = max(len(r[0]) for r in soak.rows)
    print(f"\n| {'what'.ljust(width)} | expected | found | ok |\n| {'-' * width} | --- | --- | --- |")
    for what, expected, found, ok in soak.rows:
        print(f"| {what.ljust(width)} | {expected} | {found} | {ok} |")
    for line in soak.problems[:50]:
        print(f"problem: {line}")
    for name in left[:20]:
        print(f"left: {name}")
    bad = any(r[3] in ("NO", "BAD") for r in soak.rows)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
