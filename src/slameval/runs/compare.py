"""Comparing two benchmark results (results files or history entries) run by run, or two
saved results (``--save-results``) with each other.

A value is *worse* when it grew by more than max(abs_tol, rel_tol * |baseline|). With
``significant``, a value that has a confidence interval in both results (``rmse`` with
``rmse_ci_lo`` / ``rmse_ci_hi``, from ``--ci``) is worse (better) only when, beyond that, the
two intervals do not overlap; a value without intervals cannot be tested that way: its change
is ``untested`` instead of worse or better (never a regression)."""

from __future__ import annotations

import os
from dataclasses import dataclass

from slameval.core.errors import SlamevalError
from slameval.formats.text.source import special_file_kind
from slameval.metrics.registry import METRICS
from slameval.output.markup import markdown_grid, md_text
from slameval.runs.bench_results import FORMAT_TAG
from slameval.runs.bench_tables import plus_minus
from slameval.runs.evo_results import is_zip, load_evo_result
from slameval.runs.patterns import natural_key
from slameval.runs.saved_results import (
    SavedResult,
    interval,
    is_finite_number,
    is_saved_result,
    parse_result,
    read_json,
)


@dataclass(frozen=True)
class Change:
    algorithm: str
    sequence: str
    trial: str
    metric: str
    key: str
    baseline: float | None
    current: float | None
    status: str  # worse, better, same, untested, failed (newly), fixed, missing, added, both failed, no value
    note: str = ""
    baseline_ci: tuple[float, float] | None = None
    current_ci: tuple[float, float] | None = None

    @property
    def delta(self) -> float | None:
        if self.baseline is None or self.current is None:
            return None
        return self.current - self.baseline

    @property
    def rel(self) -> float | None:
        b, d = self.baseline, self.delta
        if b is None or d is None or b == 0:
            return None
        return d / abs(b)

    @property
    def is_regression(self) -> bool:
        return self.status in ("worse", "failed", "missing", "no value")

    def to_dict(self) -> dict:
        return {"algorithm": self.algorithm, "sequence": self.sequence, "trial": self.trial, "metric": self.metric,
                "value": self.key, "baseline": self.baseline, "current": self.current, "change": self.delta,
                "relative_change": self.rel, "status": self.status, "note": self.note,
                "baseline_ci": None if self.baseline_ci is None else list(self.baseline_ci),
                "current_ci": None if self.current_ci is None else list(self.current_ci)}


SAVED_RUN = ("-", "-", "-")  # the (algorithm, sequence, trial) of a saved result compared with another


def saved_run(result: SavedResult) -> dict:
    """A saved result as a run of the shape :func:`compare` reads (one run per file, keyed
    by its kind, so that two saved results compare with each other); its ``options`` are the
    result's evaluation options (:attr:`SavedResult.options`), so that results evaluated
    differently are noted "options differ", not "same inputs"."""
    options = result.options  # every evaluation option (or, in an older file, those its result shows)
    sync = result.result.get("sync")
    # the pairing as the result did it, for an older file whose options hold no sync
    sync_options = {} if "sync" in options or not isinstance(sync, dict) else {
        k: sync.get(k) for k in ("method", "max_dt", "offset")}
    algorithm, sequence, trial = SAVED_RUN
    return {"algorithm": algorithm, "sequence": sequence, "trial": trial, "metric": result.kind, "kind": result.kind,
            "status": "ok", "error": None, "values": result.values, "options": options, "sync": sync_options,
            "ref_sha256": result.input_sha256("ref"), "est_sha256": result.input_sha256("est")}


def load_source(ref: str, db: str | None) -> tuple[str, list[dict], str]:
    """(description, runs, what) of a results file (``slameval bench -o FILE.json``), a saved
    result (``--save-results FILE.json``, or evo's ``--save_results FILE.zip``; one run) or a
    history entry (``@ID``, ``@-1`` the latest, ``@-2`` the one before); ``what`` is "bench" or
    "result"."""
    if os.path.isfile(ref) and not ref.startswith("@"):
        data = None if is_zip(ref) else read_json(ref, "slameval bench results file")
        if data is None or is_saved_result(data):
            saved = load_evo_result(ref) if data is None else parse_result(data, ref)
            where = f" on {os.path.basename(saved.ref_path)}" if saved.ref_path else ""
            return f"{ref} ({saved.kind} of {saved.label}{where})", [saved_run(saved)], "result"
        if not isinstance(data, dict) or data.get("format") != FORMAT_TAG or not isinstance(data.get("runs"), list):
            raise SlamevalError("not a slameval bench results file (write one with slameval bench -o FILE.json, "
                                "or a result with ape|rpe|kitti|rel --save-results FILE.json)", ref)
        return ref, checked_runs(data["runs"], ref, "runs"), "bench"
    if ref.startswith("@") or ref.lstrip("-").isdigit():
        from slameval.runs.history import History

        path = db or "slameval.db"
        with History(path, create=False) as h:
            bench_id = h.resolve(ref)
            runs = checked_runs(h.bench_runs(bench_id), path, f"entry {bench_id} runs")
            return f"{path} entry {bench_id}", runs, "bench"
    kind = special_file_kind(ref)
    if kind is not None:
        raise SlamevalError(f"is {kind}, not a results file", ref)
    raise SlamevalError("no such results file (or give a history entry as @ID, @-1 for the latest)", ref)


RUN_TEXT_KEYS = ("algorithm", "sequence", "metric", "kind", "status")


def checked_runs(runs: list, path: str, where: str) -> list[dict]:
    """The runs of a bench results file or a history entry (untrusted: written by anyone), each
    an object with the text keys :data:`RUN_TEXT_KEYS` and, when ``ok``, ``values`` of finite
    numbers (or null); a SlamevalError naming ``path`` and the key otherwise (a NaN rmse would
    compare as "same", a string would drop its row)."""
    for i, run in enumerate(runs):
        at = f"{where}[{i}]"
        if not isinstance(run, dict):
            raise SlamevalError(f"{at} is not an object: not a bench results file", path)
        for key in RUN_TEXT_KEYS:
            if not isinstance(run.get(key), str):
                raise SlamevalError(f"{at}.{key} is {run.get(key)!r}, not a text", path)
        if isinstance(run.get("trial"), bool) or not isinstance(run.get("trial"), (int, str)):
            raise SlamevalError(f"{at}.trial is {run.get('trial')!r}, not a trial id", path)
        if run["status"] != "ok":
            continue
        values = run.get("values")
        if not isinstance(values, dict):
            raise SlamevalError(f"{at}.values is {values!r}, not an object of numbers", path)
        for key, v in values.items():
            if v is not None and not is_finite_number(v):
                raise SlamevalError(f"{at}.values.{key} is {v!r}, not a finite number", path)
    return runs


def compare(baseline: list[dict], current: list[dict], values: list[str] | None = None, rel_tol: float = 0.05,
            abs_tol: float = 0.0, significant: bool = False) -> list[Change]:
    """Per run and value: the change from ``baseline`` to ``current``; *worse* when the value
    grew by more than max(abs_tol, rel_tol * |baseline|) and, with ``significant``, the two
    confidence intervals do not overlap (see the module)."""

    def key(r: dict) -> tuple[str, str, str, str]:
        return (r["algorithm"], r["sequence"], str(r["trial"]), r["metric"])

    base = {key(r): r for r in baseline}
    cur = {key(r): r for r in current}
    out: list[Change] = []
    for k in sorted(set(base) | set(cur), key=lambda k: (k[3], k[0], k[1], natural_key(k[2]))):
        b, c = base.get(k), cur.get(k)
        run = b or c
        assert run is not None  # k is a key of base or of cur
        kind = run["kind"]
        keys = list(values) if values else list(METRICS[kind].compared if kind in METRICS else ("rmse",))
        if b is None:
            out.append(Change(*k, "*", None, None, "added", run.get("error") or ""))
            continue
        if c is None:
            out.append(Change(*k, "*", None, None, "missing", "the run is not in the current results"))
            continue
        if b["status"] != "ok" or c["status"] != "ok":
            if b["status"] != "ok" and c["status"] != "ok":
                out.append(Change(*k, "*", None, None, "both failed", c["error"] or ""))
            elif c["status"] != "ok":
                out.append(Change(*k, "*", None, None, "failed", c["error"] or ""))
            else:
                out.append(Change(*k, "*", None, None, "fixed", f"failed before: {b['error']}"))
            continue
        note = ""
        if (b.get("options"), b.get("sync")) != (c.get("options"), c.get("sync")):
            note = "options differ" + _which(b, c)
        elif b.get("est_sha256") is not None and (b.get("est_sha256"), b.get("ref_sha256")) == (
                c.get("est_sha256"), c.get("ref_sha256")):
            note = "same inputs"
        for v in keys:
            bv, cv = b["values"].get(v), c["values"].get(v)
            if bv is None:
                continue  # nothing to compare with (a NEES without covariances, a value evo has not)
            if cv is None:  # the gate cannot show it is not worse: a regression
                out.append(Change(*k, v, bv, None, "no value", f"no {v} in the current results"))
                continue
            limit = max(abs_tol, rel_tol * abs(bv))
            status = "worse" if cv - bv > limit else "better" if bv - cv > limit else "same"
            b_ci, c_ci = interval(b["values"], v), interval(c["values"], v)
            why = note
            if significant and status != "same":
                if b_ci is None or c_ci is None:
                    side = "baseline" if b_ci is None else "current"
                    status, why = "untested", _joined(note, f"no {v} interval in the {side}")
                elif c_ci[0] <= b_ci[1] and b_ci[0] <= c_ci[1]:
                    status, why = "same", _joined(note, "the intervals overlap")
            out.append(Change(*k, v, float(bv), float(cv), status, why, b_ci, c_ci))
    return out


def _which(b: dict, c: dict) -> str:
    """`` (align_first, sync.offset)``: the options that differ between the runs ``b`` and ``c``
    (empty when they cannot be told apart by name)."""
    names: list[str] = []
    for part, prefix in (("options", ""), ("sync", "sync.")):
        x, y = b.get(part) or {}, c.get(part) or {}
        if not isinstance(x, dict) or not isinstance(y, dict):
            continue
        for k in dict.fromkeys([*x, *y]):
            if isinstance(x.get(k), dict) and isinstance(y.get(k), dict):
                names += [f"{prefix}{k}.{n}" for n in dict.fromkeys([*x[k], *y[k]]) if x[k].get(n) != y[k].get(n)]
            elif x.get(k) != y.get(k):
                names.append(prefix + k)
    return f" ({', '.join(names)})" if names else ""


def _joined(*notes: str) -> str:
    return "; ".join(n for n in notes if n)


def render(changes: list[Change], base_name: str, cur_name: str, digits: int = 4, only_changes: bool = False) -> str:
    rows = [["algorithm", "sequence", "trial", "value", "baseline", "current", "change", "%", "status", "note"]]
    for c in changes:
        if only_changes and c.status == "same":
            continue
        rel = "" if c.rel is None else f"{100 * c.rel:+.1f}"
        delta = "" if c.delta is None else f"{c.delta:+.{digits}g}"
        flag = c.status.upper() if c.is_regression else c.status
        rows.append([c.algorithm, c.sequence, c.trial, f"{c.metric}.{c.key}" if c.key != "*" else c.metric,
                     plus_minus(c.baseline, c.baseline_ci, digits) if c.baseline is not None else "-",
                     plus_minus(c.current, c.current_ci, digits) if c.current is not None else "-", delta, rel, flag,
                     c.note])
    counts: dict[str, int] = {}
    for c in changes:
        counts[c.status] = counts.get(c.status, 0) + 1
    summary = ", ".join(f"{n} {s}" for s, n in sorted(counts.items()))
    head = f"baseline: {md_text(base_name)}\ncurrent:  {md_text(cur_name)}\n\n"
    table = markdown_grid(rows) if len(rows) > 1 else "(no differences)"
    return head + table + f"\n\n{len(changes)} comparisons: {summary or 'none'}\n"
