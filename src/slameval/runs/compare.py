"""Comparing two benchmark results (results files or history entries) run by run."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass

from slameval.core.errors import SlamevalError
from slameval.metrics.registry import METRICS
from slameval.runs.results import FORMAT_TAG


@dataclass(frozen=True)
class Change:
    algorithm: str
    sequence: str
    trial: str
    metric: str
    key: str
    baseline: float | None
    current: float | None
    status: str  # worse, better, same, failed (newly), fixed, missing, added, both failed
    note: str = ""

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
        return self.status in ("worse", "failed", "missing")

    def to_dict(self) -> dict:
        return {"algorithm": self.algorithm, "sequence": self.sequence, "trial": self.trial, "metric": self.metric,
                "value": self.key, "baseline": self.baseline, "current": self.current, "change": self.delta,
                "relative_change": self.rel, "status": self.status, "note": self.note}


MAX_INT_DIGITS = 30  # a results file's integers are counts: more digits than this is not one


def _bounded_int(text: str) -> int:
    if len(text.lstrip("-")) > MAX_INT_DIGITS:
        raise ValueError(f"an integer of {len(text)} digits")
    return int(text)


def load_runs(ref: str, db: str | None) -> tuple[str, list[dict]]:
    """(description, runs) of a results file (``slameval bench -o FILE.json``) or a history
    entry (``@ID``, ``@-1`` the latest, ``@-2`` the one before)."""
    if os.path.isfile(ref) and not ref.startswith("@"):
        try:
            with open(ref, encoding="utf-8") as f:
                data = json.load(f, parse_int=_bounded_int)
        except (OSError, UnicodeDecodeError) as e:
            raise SlamevalError(f"cannot read: {e}", ref) from None
        except json.JSONDecodeError as e:
            raise SlamevalError(f"not a JSON results file: {e.msg}", ref, e.lineno) from None
        except RecursionError:
            raise SlamevalError("not a slameval bench results file: nested too deeply", ref) from None
        except ValueError as e:  # a number beyond _bounded_int's digits
            raise SlamevalError(f"not a slameval bench results file: {e}", ref) from None
        if not isinstance(data, dict) or data.get("format") != FORMAT_TAG or not isinstance(data.get("runs"), list):
            raise SlamevalError("not a slameval bench results file (write one with slameval bench -o FILE.json)", ref)
        return ref, data["runs"]
    if ref.startswith("@") or ref.lstrip("-").isdigit():
        from slameval.runs.history import History

        path = db or "slameval.db"
        with History(path, create=False) as h:
            bench_id = h.resolve(ref)
            return f"{path} entry {bench_id}", h.bench_runs(bench_id)
    raise SlamevalError("no such results file (or give a history entry as @ID, @-1 for the latest)", ref)


def compare(baseline: list[dict], current: list[dict], values: list[str] | None = None, rel_tol: float = 0.05,
            abs_tol: float = 0.0) -> list[Change]:
    """Per run and value: the change from ``baseline`` to ``current``; *worse* when the value
    grew by more than max(abs_tol, rel_tol * |baseline|)."""

    def key(r: dict) -> tuple[str, str, str, str]:
        return (r["algorithm"], r["sequence"], str(r["trial"]), r["metric"])

    base = {key(r): r for r in baseline}
    cur = {key(r): r for r in current}
    out: list[Change] = []
    for k in sorted(set(base) | set(cur), key=lambda k: (k[3], k[0], k[1], _natural(k[2]))):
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
            note = "options differ"
        elif b.get("est_sha256") == c.get("est_sha256") and b.get("ref_sha256") == c.get("ref_sha256"):
            note = "same inputs"
        for v in keys:
            bv, cv = b["values"].get(v), c["values"].get(v)
            if not isinstance(bv, (int, float)) or not isinstance(cv, (int, float)):
                continue
            limit = max(abs_tol, rel_tol * abs(bv))
            status = "worse" if cv - bv > limit else "better" if bv - cv > limit else "same"
            out.append(Change(*k, v, float(bv), float(cv), status, note))
    return out


def _natural(s: str):
    from slameval.runs.patterns import natural_key

    return natural_key(s)


def render(changes: list[Change], base_name: str, cur_name: str, digits: int = 4, only_changes: bool = False) -> str:
    from slameval.output.markup import markdown_grid
    from slameval.runs.tables import fmt

    rows = [["algorithm", "sequence", "trial", "value", "baseline", "current", "change", "%", "status", "note"]]
    for c in changes:
        if only_changes and c.status == "same":
            continue
        rel = "" if c.rel is None else f"{100 * c.rel:+.1f}"
        delta = "" if c.delta is None else f"{c.delta:+.{digits}g}"
        flag = c.status.upper() if c.is_regression else c.status
        rows.append([c.algorithm, c.sequence, c.trial, f"{c.metric}.{c.key}" if c.key != "*" else c.metric,
                     fmt(c.baseline, digits) if c.baseline is not None else "-",
                     fmt(c.current, digits) if c.current is not None else "-", delta, rel, flag, c.note])
    counts: dict[str, int] = {}
    for c in changes:
        counts[c.status] = counts.get(c.status, 0) + 1
    summary = ", ".join(f"{n} {s}" for s, n in sorted(counts.items()))
    head = f"baseline: {base_name}\ncurrent:  {cur_name}\n\n"
    table = markdown_grid(rows) if len(rows) > 1 else "(no differences)"
    return head + table + f"\n\n{len(changes)} comparisons: {summary or 'none'}\n"
