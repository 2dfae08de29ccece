"""Regression gates (``--fail-if``) and their JUnit XML.

A gate is ``[SCOPE:] [AGG(]METRIC.VALUE[)] OP NUMBER``:

- ``METRIC`` a metric's configured name (``ape``, ``ape_sim3``, ``rpe_1m``...: ``ape`` names the
  metric called ``ape``, never ``ape_sim3``); a kind (``ape``, ``rpe``, ``kitti``, ``rel``) that no
  metric is named after stands for the one metric of that kind, and is an error when there are
  several; ``VALUE`` one of its values (``rmse``, ``rmse_pct``, ``t_err_pct``, ...);
- ``OP`` one of ``>``, ``>=``, ``<``, ``<=``: the gate *fails* when the comparison holds;
- ``SCOPE`` (optional) ``SEQUENCE`` or ``ALGORITHM/SEQUENCE``, shell patterns
  (``fr2_*: ape.rmse > 0.05``); without it the gate applies to every run;
- ``AGG`` (optional) ``mean``, ``median``, ``min`` or ``max`` over the trials of each
  (algorithm, sequence) instead of each trial on its own.

A run that failed (missing file, no matches) fails every gate that concerns it.
"""

from __future__ import annotations

import fnmatch
import math
import operator
import re
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from slameval.core.errors import SlamevalError
from slameval.output.markup import markdown_grid
from slameval.output.markup import xml_attr as quoteattr

if TYPE_CHECKING:
    from slameval.runs.metric_specs import MetricSpec

OPS = {">": operator.gt, ">=": operator.ge, "<": operator.lt, "<=": operator.le}
AGGS: dict[str, Callable[[np.ndarray], Any]] = {"mean": np.mean, "median": np.median, "min": np.min, "max": np.max}
_GATE_RE = re.compile(
    r"^\s*(?:(?P<scope>[^:]+?)\s*:)?\s*(?:(?P<agg>mean|median|min|max)\s*\(\s*)?"
    r"(?P<metric>[A-Za-z_][A-Za-z0-9_\-]*)\.(?P<key>[A-Za-z0-9_.]+?)\s*(?(agg)\))\s*"
    r"(?P<op>>=|<=|>|<)\s*(?P<num>[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*$"
)


@dataclass(frozen=True)
class Gate:
    text: str
    metric: str
    key: str
    op: str
    threshold: float
    agg: str | None = None
    algorithm: str = "*"
    sequence: str = "*"

    @property
    def label(self) -> str:
        return f"{self.metric}.{self.key}" if not self.agg else f"{self.agg}({self.metric}.{self.key})"

    def metric_names(self, metrics: Iterable[tuple[str, str]]) -> list[str]:
        """The names, among ``metrics`` (name, kind), of the metrics this gate is about: the
        one named :attr:`metric`; else, when :attr:`metric` is a kind, the metrics of that kind
        (the caller refuses several, see :func:`parse_gate`)."""
        known = dict(metrics)
        if self.metric in known:
            return [self.metric]
        return sorted(name for name, kind in known.items() if kind == self.metric)

    def in_scope(self, algorithm: str, sequence: str) -> bool:
        return fnmatch.fnmatchcase(algorithm, self.algorithm) and fnmatch.fnmatchcase(sequence, self.sequence)

    def fails(self, value: float) -> bool:
        return bool(OPS[self.op](value, self.threshold))


@dataclass(frozen=True)
class GateCheck:
    """One gate on one run (trial) or, with an aggregate, one (algorithm, sequence)."""

    gate: Gate
    algorithm: str
    sequence: str
    trial: str
    metric: str
    value: float | None
    passed: bool
    message: str

    def to_dict(self) -> dict:
        return {"gate": self.gate.text, "algorithm": self.algorithm, "sequence": self.sequence, "trial": self.trial,
                "metric": self.metric, "value": self.value, "threshold": self.gate.threshold,
                "passed": self.passed, "message": self.message}


def parse_gate(text: str, metrics: list[MetricSpec] | None = None) -> Gate:
    """The gate ``text``; with ``metrics``, also checks that it names one of them and a value
    it has. Raises SlamevalError with a one-line reason."""
    m = _GATE_RE.match(text)
    if not m:
        raise SlamevalError(
            f"cannot read the gate {text!r}: expected [SEQUENCE:] METRIC.VALUE OP NUMBER with OP one of "
            "> >= < <=, e.g. 'ape.rmse > 0.05' or 'fr2_desk: mean(ape.rmse_pct) > 0.5'"
        )
    scope = (m["scope"] or "").strip()
    algorithm, sequence = "*", "*"
    if scope:
        algorithm, _, sequence = scope.rpartition("/") if "/" in scope else ("*", "", scope)
        algorithm, sequence = algorithm.strip() or "*", sequence.strip() or "*"
    threshold = float(m["num"])
    if not math.isfinite(threshold):
        shown = m["num"] if len(m["num"]) <= 20 else m["num"][:17] + "..."
        raise SlamevalError(f"the gate {text[:60]!r}: the threshold must be a finite number, got {shown}")
    gate = Gate(text.strip(), m["metric"], m["key"], m["op"], threshold, m["agg"], algorithm, sequence)
    if metrics is not None:
        names = gate.metric_names((s.name, s.kind) for s in metrics)
        matching = [s for s in metrics if s.name in names]
        if not matching:
            raise SlamevalError(f"the gate {text!r} names no metric of this benchmark; it has "
                                f"{', '.join(s.name for s in metrics)}")
        if len(matching) > 1:
            raise SlamevalError(f"the gate {text!r}: no metric is named {gate.metric!r} and {len(matching)} are of "
                                f"that kind ({', '.join(names)}); name one, e.g. {names[0]}.{gate.key}")
        if not any(s.metric.knows(gate.key) for s in matching):
            raise SlamevalError(
                f"the gate {text!r}: {gate.metric} has no value {gate.key!r}; it has "
                f"{', '.join(matching[0].metric.value_names)}"
            )
    return gate


def evaluate_gates(gates: list[Gate], runs: list[dict]) -> list[GateCheck]:
    """Every gate against every run (dicts of outcome.Outcome.to_dict shape) it concerns."""
    checks: list[GateCheck] = []
    metrics = {(r["metric"], r["kind"]) for r in runs}
    for gate in gates:
        names = gate.metric_names(metrics)
        names = names if len(names) == 1 else []  # a kind of several metrics names none of them
        mine = [r for r in runs if r["metric"] in names and gate.in_scope(r["algorithm"], r["sequence"])]
        if gate.agg is None:
            for r in mine:
                checks.append(_check_one(gate, r))
            continue
        groups: dict[tuple, list[dict]] = {}
        for r in mine:
            groups.setdefault((r["algorithm"], r["sequence"], r["metric"]), []).append(r)
        for (alg, seq, metric), group in groups.items():
            failed = [r for r in group if r["status"] != "ok"]
            vals = [r["values"].get(gate.key) for r in group if r["status"] == "ok"]
            trial = f"{len(group)} trials"
            if failed:
                msg = f"{len(failed)} of {len(group)} trials failed: {failed[0]['error']}"
                checks.append(GateCheck(gate, alg, seq, trial, metric, None, False, msg))
            elif any(v is None for v in vals):
                checks.append(GateCheck(gate, alg, seq, trial, metric, None, False, f"no value {gate.key}"))
            else:
                v = float(AGGS[gate.agg](np.asarray(vals, dtype=float)))
                checks.append(_verdict(gate, alg, seq, trial, metric, v))
    return checks


def _check_one(gate: Gate, r: dict) -> GateCheck:
    a, s, t, m = r["algorithm"], r["sequence"], r["trial"], r["metric"]
    if r["status"] != "ok":
        return GateCheck(gate, a, s, t, m, None, False, f"the run failed: {r['error']}")
    v = r["values"].get(gate.key)
    if v is None:
        return GateCheck(gate, a, s, t, m, None, False, f"the run has no value {gate.key}")
    return _verdict(gate, a, s, t, m, float(v))


def _verdict(gate: Gate, a: str, s: str, t: str, m: str, v: float) -> GateCheck:
    failed = gate.fails(v)
    label = gate.label if gate.metric == m else gate.label.replace(gate.metric + ".", m + ".", 1)
    msg = f"{label} = {v:.6g} {gate.op} {gate.threshold:g}" if failed else f"{label} = {v:.6g}"
    return GateCheck(gate, a, s, t, m, v, not failed, msg)


def failed_table(checks: list[GateCheck]) -> str:
    """The checks that failed as a Markdown table (empty string when none did)."""
    bad = [c for c in checks if not c.passed]
    if not bad:
        return ""
    rows = [["gate", "metric", "algorithm", "sequence", "trial", "value", "why"]]
    for c in bad:
        rows.append([c.gate.text, c.metric, c.algorithm, c.sequence, c.trial,
                     "-" if c.value is None else f"{c.value:.6g}", c.message])
    return markdown_grid(rows)


def junit_xml(checks: list[GateCheck], runs: list[dict], suite: str = "slameval bench", seconds: float = 0.0) -> str:
    """JUnit XML: one test case per (run, gate); without gates one per run (failed runs are
    errors). Runs concerned by no gate are still listed, as passed (or errored) runs."""
    cases = []
    gated = set()
    for c in checks:
        gated.add((c.algorithm, c.sequence, c.trial, c.metric))
        name = f"{c.metric}: {c.gate.text}"
        body = ""
        if not c.passed:
            tag = "failure"
            body = f"<{tag} message={quoteattr(c.message)} type={quoteattr('gate')}/>"
        cases.append((f"{c.algorithm}.{c.sequence}.{c.trial}", name, body))
    for r in runs:
        if (r["algorithm"], r["sequence"], r["trial"], r["metric"]) in gated:
            continue
        body = "" if r["status"] == "ok" else f"<error message={quoteattr(r['error'] or '')} type=\"run\"/>"
        cases.append((f"{r['algorithm']}.{r['sequence']}.{r['trial']}", r["metric"], body))
    n_fail = sum(1 for *_, b in cases if b.startswith("<failure"))
    n_err = sum(1 for *_, b in cases if b.startswith("<error"))
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<testsuites name={quoteattr(suite)} tests="{len(cases)}" failures="{n_fail}" errors="{n_err}" '
             f'time="{seconds:.3f}">',
             f'  <testsuite name={quoteattr(suite)} tests="{len(cases)}" failures="{n_fail}" errors="{n_err}" '
             f'time="{seconds:.3f}">']
    for classname, name, body in cases:
        if body:
            lines.append(f"    <testcase classname={quoteattr(classname)} name={quoteattr(name)}>{body}</testcase>")
        else:
            lines.append(f"    <testcase classname={quoteattr(classname)} name={quoteattr(name)}/>")
    lines += ["  </testsuite>", "</testsuites>", ""]
    return "\n".join(lines)
