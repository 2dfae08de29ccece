"""The results history: a SQLite database of every result a benchmark recorded.

Tables:

- ``results``: one row per distinct result, keyed by the sha256 of (reference sha256,
  estimate sha256, metric kind, its options and the association, slameval version). The
  same evaluation recorded twice is one row; a changed estimate (or option, or version) is a
  new one, so a stale result can never be served for new input.
- ``benches``: one row per ``slameval bench`` (a history *entry*): time, title, config,
  command line, free labels (``--label commit=abc123``), version, status (``running`` until
  it finished; ``interrupted`` when a signal or an error stopped it; a ``kill -9`` leaves it
  ``running``).
- ``bench_runs``: which result each (algorithm, sequence, trial, metric) of an entry had, or
  the error of a failed run.

The database is in WAL mode; each batch of results is one transaction, so concurrent
writers lose nothing (they wait for each other, up to ``timeout`` seconds) and a writer
killed at any point leaves a consistent database holding every batch it committed.
"""

from __future__ import annotations

import hashlib
import json
import os
import socket
import sqlite3
import time
from collections.abc import Iterable
from typing import Any

from slameval.core.errors import SlamevalError
from slameval.version import __version__

SCHEMA_VERSION = 1
SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS results (
    id INTEGER PRIMARY KEY,
    key TEXT NOT NULL UNIQUE,
    kind TEXT NOT NULL,
    options TEXT NOT NULL,
    stats TEXT NOT NULL,
    ref_path TEXT,
    est_path TEXT,
    ref_sha256 TEXT NOT NULL,
    est_sha256 TEXT NOT NULL,
    version TEXT NOT NULL,
    created REAL NOT NULL
);
CREATE TABLE IF NOT EXISTS benches (
    id INTEGER PRIMARY KEY,
    created REAL NOT NULL,
    finished REAL,
    status TEXT NOT NULL,
    title TEXT,
    config TEXT,
    argv TEXT,
    labels TEXT NOT NULL,
    version TEXT NOT NULL,
    host TEXT,
    n_runs INTEGER,
    n_failed INTEGER
);
CREATE TABLE IF NOT EXISTS bench_runs (
    bench_id INTEGER NOT NULL REFERENCES benches(id),
    algorithm TEXT NOT NULL,
    sequence TEXT NOT NULL,
    trial TEXT NOT NULL,
    metric TEXT NOT NULL,
    kind TEXT NOT NULL,
    result_id INTEGER REFERENCES results(id),
    error TEXT,
    PRIMARY KEY (bench_id, algorithm, sequence, trial, metric)
);
CREATE INDEX IF NOT EXISTS bench_runs_by_name ON bench_runs (algorithm, sequence, metric);
CREATE INDEX IF NOT EXISTS results_by_inputs ON results (est_sha256, ref_sha256);
"""


# the files SQLite keeps beside a database in WAL mode, or while a rollback journal is open: the
# database's owner (``bench --db X``) owns them too, so no input may be one of them
SIDE_SUFFIXES = ("-wal", "-shm", "-journal")


def database_files(path: str) -> list[str]:
    """The database ``path`` and the side files SQLite may write beside it."""
    return [path] + [path + suffix for suffix in SIDE_SUFFIXES]


# a stored time (s since 1970) this far from now is no time: a damaged or foreign database
MAX_STORED_TIME_S = 1e11


def _stored_json(text: object, path: str, what: str, kind: type = dict) -> Any:
    """A JSON column of the history (``what``: "entry 3 labels") decoded, of type ``kind``;
    a SlamevalError naming the database and the column otherwise (it is read from a file that
    anyone may have written)."""
    try:
        value = json.loads(text) if isinstance(text, (str, bytes)) else None
    except ValueError:
        value = None
    if not isinstance(value, kind):
        shown = str(text)[:60]
        raise SlamevalError(f"{what}: the stored {shown!r} is not a JSON {'object' if kind is dict else 'list'} "
                            "(a damaged or foreign history database)", path)
    return value


def _stored_time(t: object, path: str, what: str) -> float | None:
    """A stored time (s since 1970), finite and within MAX_STORED_TIME_S; None stays None."""
    if t is None:
        return None
    if isinstance(t, bool) or not isinstance(t, (int, float)) or not abs(t) < MAX_STORED_TIME_S:
        raise SlamevalError(f"{what}: the stored time {t!r} is not one (a damaged or foreign history database)", path)
    return float(t)


def result_key(ref_sha256: str, est_sha256: str, kind: str, options: dict, version: str) -> str:
    """What identifies a result: its inputs, what was computed on them, and by which version."""
    blob = json.dumps([ref_sha256, est_sha256, kind, options, version], sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()


class History:
    """A connection to the history at ``path`` (created when missing)."""

    def __init__(self, path: str = "slameval.db", timeout: float = 60.0, create: bool = True):
        self.path = path
        if not create and not os.path.exists(path):
            raise SlamevalError("no history database here (record one with slameval bench --db PATH)", path)
        from slameval.formats.output_paths import check_folder  # the formats package: numpy, unused here

        check_folder(path, "the history")
        try:
            self.db = sqlite3.connect(path, timeout=timeout, isolation_level=None)
            self._init(timeout)
        except sqlite3.DatabaseError as e:
            raise SlamevalError(f"cannot open the history database: {e}", path) from None

    def _init(self, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while True:
            try:
                mode = self.db.execute("PRAGMA journal_mode=WAL").fetchone()[0]
                break
            except sqlite3.OperationalError as e:  # another process is creating it right now
                if "locked" not in str(e) or time.monotonic() > deadline:
                    raise
                time.sleep(0.05)
        if mode.lower() != "wal":
            raise SlamevalError(f"the history database cannot use WAL mode (journal mode {mode})", self.path)
        self.db.execute("PRAGMA synchronous=NORMAL")
        self.db.execute("PRAGMA foreign_keys=ON")
        with self.transaction():
            for stmt in SCHEMA.split(";"):
                if stmt.strip():
                    self.db.execute(stmt)
            row = self.db.execute("SELECT value FROM meta WHERE key='schema'").fetchone()
            if row is None:
                self.db.execute("INSERT INTO meta VALUES ('schema', ?)", (str(SCHEMA_VERSION),))
            elif int(row[0]) > SCHEMA_VERSION:
                raise SlamevalError(f"the history was written by a newer slameval (schema {row[0]})", self.path)

    def close(self) -> None:
        self.db.close()

    def __enter__(self) -> History:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def transaction(self):
        return _Transaction(self.db)

    # ---- writing

    def start_bench(self, *, title: str = "", config: str | None = None, argv: list[str] | None = None,
                    labels: dict | None = None, n_runs: int | None = None) -> int:
        with self.transaction():
            cur = self.db.execute(
                "INSERT INTO benches (created, status, title, config, argv, labels, version, host, n_runs) "
                "VALUES (?, 'running', ?, ?, ?, ?, ?, ?, ?)",
                (time.time(), title, config, json.dumps(argv or []), json.dumps(labels or {}, sort_keys=True),
                 __version__, socket.gethostname(), n_runs),
            )
            bench_id = cur.lastrowid
            assert bench_id is not None  # an INSERT sets it
            return bench_id

    def finish_bench(self, bench_id: int, n_runs: int, n_failed: int) -> None:
        with self.transaction():
            self.db.execute("UPDATE benches SET status='finished', finished=?, n_runs=?, n_failed=? WHERE id=?",
                            (time.time(), n_runs, n_failed, bench_id))

    def interrupt_bench(self, bench_id: int) -> None:
        """Mark a still running entry ``interrupted`` (the bench was stopped before its end; its
        recorded runs stay)."""
        with self.transaction():
            self.db.execute("UPDATE benches SET status='interrupted', finished=? WHERE id=? AND status='running'",
                            (time.time(), bench_id))

    def record(self, bench_id: int, outcomes: Iterable) -> int:
        """Store a batch of runs (outcome.Outcome or their dicts) of entry ``bench_id`` in one
        transaction; returns how many new result rows it added."""
        added = 0
        now = time.time()
        with self.transaction():
            for o in outcomes:
                d = o.to_dict() if hasattr(o, "to_dict") else o
                result_id = None
                if d["status"] == "ok":
                    options = {"metric": d["options"], "sync": d.get("sync") or {}, "read": d.get("read") or {}}
                    version = d.get("version") or __version__
                    key = result_key(d["ref_sha256"], d["est_sha256"], d["kind"], options, version)
                    cur = self.db.execute(
                        "INSERT OR IGNORE INTO results (key, kind, options, stats, ref_path, est_path, ref_sha256, "
                        "est_sha256, version, created) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                        (key, d["kind"], json.dumps(options, sort_keys=True), json.dumps(d["values"], allow_nan=False),
                         d.get("ref"), d.get("est"), d["ref_sha256"], d["est_sha256"], version, now),
                    )
                    added += cur.rowcount
                    result_id = self.db.execute("SELECT id FROM results WHERE key=?", (key,)).fetchone()[0]
                self.db.execute(
                    "INSERT OR REPLACE INTO bench_runs (bench_id, algorithm, sequence, trial, metric, kind, result_id, "
                    "error) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                    (bench_id, d["algorithm"], d["sequence"], str(d["trial"]), d["metric"], d["kind"], result_id,
                     d.get("error")),
                )
        return added

    # ---- reading

    def count(self, table: str = "results") -> int:
        if table not in ("results", "benches", "bench_runs"):
            raise ValueError(table)
        return int(self.db.execute(f"SELECT COUNT(*) FROM {table}").fetchone()[0])

    def benches(self, limit: int | None = None, labels: dict | None = None) -> list[dict]:
        """History entries, newest first."""
        rows = self.db.execute(
            "SELECT id, created, finished, status, title, config, labels, version, host, n_runs, n_failed "
            "FROM benches ORDER BY id DESC").fetchall()
        out = []
        for r in rows:
            d = dict(zip(("id", "created", "finished", "status", "title", "config", "labels", "version", "host",
                          "n_runs", "n_failed"), r))
            d["labels"] = _stored_json(d["labels"], self.path, f"entry {d['id']} labels")
            d["created"] = _stored_time(d["created"], self.path, f"entry {d['id']} created")
            d["finished"] = _stored_time(d["finished"], self.path, f"entry {d['id']} finished")
            if labels and any(d["labels"].get(k) != v for k, v in labels.items()):
                continue
            out.append(d)
            if limit is not None and len(out) >= limit:
                break
        return out

    def resolve(self, ref: str) -> int:
        """A history entry id from ``@ID``, ``ID`` or ``@-1`` (latest), ``@-2`` (the one before), ..."""
        text = ref[1:] if ref.startswith("@") else ref
        try:
            n = int(text)
        except ValueError:
            raise SlamevalError(f"not a history entry: {ref!r} (use @ID, or @-1 for the latest)") from None
        ids = [r[0] for r in self.db.execute("SELECT id FROM benches ORDER BY id DESC").fetchall()]
        if n < 0:
            if -n > len(ids):
                raise SlamevalError(f"the history has {len(ids)} entries; {ref} does not exist", self.path)
            return ids[-n - 1]
        if n not in ids:
            raise SlamevalError(f"the history has no entry {n}", self.path)
        return n

    def bench_runs(self, bench_id: int) -> list[dict]:
        """The runs of one entry, in the shape of outcome.Outcome.to_dict."""
        rows = self.db.execute(
            "SELECT br.algorithm, br.sequence, br.trial, br.metric, br.error, br.kind, r.options, r.stats, "
            "r.ref_path, r.est_path, r.ref_sha256, r.est_sha256, r.version FROM bench_runs br "
            "LEFT JOIN results r ON r.id = br.result_id WHERE br.bench_id=? "
            "ORDER BY br.algorithm, br.sequence, br.metric, br.trial", (bench_id,)).fetchall()
        out = []
        for alg, seq, trial, metric, error, kind, options, stats, ref, est, rsha, esha, version in rows:
            opts = _stored_json(options, self.path, f"entry {bench_id} options") if options else {}
            out.append({"algorithm": alg, "sequence": seq, "trial": trial, "metric": metric,
                        "kind": kind, "status": "ok" if stats is not None else "failed",
                        "error": error,
                        "values": _stored_json(stats, self.path, f"entry {bench_id} stats") if stats else None,
                        "options": opts.get("metric", {}), "sync": opts.get("sync", {}), "ref": ref, "est": est,
                        "ref_sha256": rsha, "est_sha256": esha, "version": version})
        return out

    def trend(self, metric: str = "ape.rmse", algorithm: str | None = None, sequence: str | None = None,
              labels: dict | None = None) -> list[dict]:
        """One row per (entry, algorithm, sequence, metric name): the value ``METRIC.KEY`` over
        the entry's trials (mean, min, max, n), oldest entry first. ``METRIC`` is a metric's
        name (``ape`` is the metric named ape, not ``ape_sim3``); a kind that no recorded metric
        is named after stands for the one metric of that kind, an error when there are several."""
        name, _, key = metric.partition(".")
        if not name or not key:
            raise SlamevalError(f"--metric takes METRIC.VALUE such as ape.rmse, got {metric!r}")
        name = self.metric_name(name, key)
        sql = ("SELECT b.id, b.created, b.labels, br.algorithm, br.sequence, br.metric, r.stats "
               "FROM bench_runs br JOIN benches b ON b.id = br.bench_id "
               "LEFT JOIN results r ON r.id = br.result_id WHERE br.metric = ?")
        args: list = [name]
        if algorithm:
            sql += " AND br.algorithm GLOB ?"
            args.append(algorithm)
        if sequence:
            sql += " AND br.sequence GLOB ?"
            args.append(sequence)
        sql += " ORDER BY b.id, br.algorithm, br.sequence, br.metric, br.trial"
        groups: dict[tuple, dict] = {}
        for bid, created, blabels, alg, seq, mname, stats in self.db.execute(sql, args):
            lab = _stored_json(blabels, self.path, f"entry {bid} labels")
            created = _stored_time(created, self.path, f"entry {bid} created")
            if labels and any(lab.get(k) != v for k, v in labels.items()):
                continue
            g = groups.setdefault((bid, alg, seq, mname), {
                "bench_id": bid, "created": created, "labels": lab, "algorithm": alg, "sequence": seq,
                "metric": mname, "key": key, "values": [], "n_trials": 0, "n_failed": 0})
            g["n_trials"] += 1
            if stats is None:
                g["n_failed"] += 1
                continue
            v = _stored_json(stats, self.path, f"entry {bid} stats").get(key)
            if isinstance(v, (int, float)):
                g["values"].append(float(v))
        out = []
        for g in groups.values():
            vals = g.pop("values")
            g.update(mean=sum(vals) / len(vals) if vals else None, min=min(vals) if vals else None,
                     max=max(vals) if vals else None, n=len(vals))
            out.append(g)
        return out


    def metric_name(self, name: str, key: str = "VALUE") -> str:
        """The recorded metric ``name`` refers to: itself when some run has that name, else the
        one metric of kind ``name``; SlamevalError when several metrics are of that kind."""
        if self.db.execute("SELECT 1 FROM bench_runs WHERE metric = ? LIMIT 1", (name,)).fetchone():
            return name
        of_kind = [r[0] for r in self.db.execute(
            "SELECT DISTINCT metric FROM bench_runs WHERE kind = ? ORDER BY metric", (name,))]
        if len(of_kind) > 1:
            raise SlamevalError(f"--metric {name}.{key}: no recorded metric is named {name!r} and {len(of_kind)} "
                                f"are of that kind ({', '.join(of_kind)}); name one, e.g. --metric "
                                f"{of_kind[0]}.{key}", self.path)
        return of_kind[0] if of_kind else name


class _Transaction:
    """BEGIN IMMEDIATE ... COMMIT (ROLLBACK on error): writers queue instead of deadlocking."""

    def __init__(self, db: sqlite3.Connection):
        self.db = db

    def __enter__(self):
        self.db.execute("BEGIN IMMEDIATE")
        return self.db

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            self.db.execute("COMMIT")
        else:
            self.db.execute("ROLLBACK")
        return False
