"""The results of a benchmark as one value, and their JSON file (what ``compare`` reads)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from slameval.core.stats import to_json_text
from slameval.runs.gates import GateCheck
from slameval.runs.metrics import MetricSpec
from slameval.runs.robustness import RobustnessOptions, Scores, bench_scores, is_ate_metric
from slameval.runs.runner import Outcome, Summary, summarize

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
        from slameval.version import __version__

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
