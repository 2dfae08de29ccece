"""The results of a benchmark as one value, and their JSON file (what ``compare`` reads)."""

from __future__ import annotations

import time
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from slameval.core.stats import to_json_text
from slameval.runs.gates import GateCheck
from slameval.runs.metric_specs import MetricSpec
from slameval.runs.outcome import Outcome
from slameval.runs.robustness import RobustnessOptions, Scores, is_ate_metric, scores_of
from slameval.runs.trials import Summary, summarize
from slameval.version import __version__

FORMAT_TAG = "slameval-bench-results"
FORMAT_VERSION = 1


@dataclass
class BenchResults:
    title: str
    metrics: list[MetricSpec]
    sequences: list[tuple[str, str]]  # (name, label)
    algorithms: list[tuple[str, str]]
    outcomes: list[Outcome]
    summaries: list[Summary] = field(default_factory=list)
    checks: list[GateCheck] = field(default_factory=list)
    labels: dict = field(default_factory=dict)
    config: str | None = None
    seconds: float = 0.0
    created: float = field(default_factory=time.time)
    bench_id: int | None = None
    robustness: RobustnessOptions | None = None  # the config's robustness: thresholds; None: no scores

    def __post_init__(self):
        if not self.summaries and self.outcomes:
            self.summaries = summarize(self.outcomes)

    @property
    def runs(self) -> list[dict]:
        return [o.to_dict() for o in self.outcomes]

    @property
    def n_failed(self) -> int:
        return sum(1 for o in self.outcomes if not o.ok)

    @property
    def failed_checks(self) -> list[GateCheck]:
        return [c for c in self.checks if not c.passed]

    def summary(self, algorithm: str, sequence: str, metric: str) -> Summary | None:
        for s in self.summaries:
            if (s.algorithm, s.sequence, s.metric) == (algorithm, sequence, metric):
                return s
        return None

    def robustness_scores(self) -> dict[str, list[Scores]]:
        """{metric name: its :class:`~slameval.runs.robustness.Scores`} of every ATE metric (ape,
        relation trans) when the config asks for robustness; empty otherwise."""
        if self.robustness is None:
            return {}
        return {spec.name: bench_scores(self.outcomes, spec, self.algorithms, self.sequences, self.robustness)
                for spec in self.metrics if is_ate_metric(spec)}

    def to_json(self) -> dict:
        return {
            "format": FORMAT_TAG,
            "format_version": FORMAT_VERSION,
            "slameval_version": __version__,
            "created": self.created,
            "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(self.created)),
            "title": self.title,
            "config": self.config,
            "labels": self.labels,
            "bench_id": self.bench_id,
            "seconds": self.seconds,
            "metrics": [m.to_dict() for m in self.metrics],
            "sequences": [{"name": n, "label": lab} for n, lab in self.sequences],
            "algorithms": [{"name": n, "label": lab} for n, lab in self.algorithms],
            "n_runs": len(self.outcomes),
            "n_failed": self.n_failed,
            "runs": self.runs,
            "summary": [s.to_dict() for s in self.summaries],
            "gates": [c.to_dict() for c in self.checks],
            **({} if self.robustness is None else {"robustness": {
                "options": self.robustness.to_dict(),
                "scores": {name: [x.to_dict() for x in rows] for name, rows in self.robustness_scores().items()},
            }}),
        }

    def dumps(self) -> str:
        return to_json_text(self.to_json())


def run_arrays(outcomes: Iterable[Outcome]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(algorithm, sequence, ATE, coverage %, finished) arrays of ``outcomes`` (NaN for a failed
    run's ATE and for an unknown coverage)."""
    rows = [(o.algorithm, o.sequence, _number((o.values or {}).get("rmse")) if o.ok else np.nan,
             _number((o.values or {}).get("coverage_pct")), o.ok) for o in outcomes]
    if not rows:
        empty = np.array([], dtype=object)
        return empty, empty, np.array([]), np.array([]), np.array([], dtype=bool)
    alg, seq, ate, cov, ok = zip(*rows)
    return (np.array(alg, dtype=object), np.array(seq, dtype=object), np.array(ate, dtype=np.float64),
            np.array(cov, dtype=np.float64), np.array(ok, dtype=bool))


def _number(v: object) -> float:
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else np.nan


def bench_scores(outcomes: list[Outcome], spec: MetricSpec, algorithms: list[tuple[str, str]],
                 sequences: list[tuple[str, str]], options: RobustnessOptions) -> list[Scores]:
    """The scores of the metric ``spec``: per algorithm (in table order) one row per sequence
    it has runs on, then one over all its sequences (``sequence`` None)."""
    alg, seq, ate, cov, ok = run_arrays(o for o in outcomes if o.metric == spec.name)
    out = []
    for a, _ in algorithms:
        mine = alg == a
        if not mine.any():
            continue
        for s, _ in sequences:
            cell = mine & (seq == s)
            if cell.any():
                out.append(scores_of(a, s, ate[cell], cov[cell], ok[cell], options))
        out.append(scores_of(a, None, ate[mine], cov[mine], ok[mine], options))
    return out
