"""What a benchmark is, once its config is read: sequences, algorithms, the runs (tasks) and
the whole :class:`BenchConfig`. Plain dataclasses; reading and validation are in
:mod:`slameval.runs.config`."""

from __future__ import annotations

from dataclasses import dataclass, field

from slameval.runs.gates import Gate
from slameval.runs.metrics import MetricSpec
from slameval.runs.robustness import RobustnessOptions


@dataclass(frozen=True)
class Sequence:
    name: str
    groundtruth: str
    label: str = ""
    format: str | None = None
    times: str | None = None
    sync: dict = field(default_factory=dict)
    duplicates: str = "keep"  # the ReadOptions fields (drop_duplicates resolved into duplicates)
    ignore_covariances: bool = False


@dataclass(frozen=True)
class Algorithm:
    name: str
    estimate: str
    label: str = ""
    trials: str | list[int | str] | range = "glob"  # "glob" or the trial ids (range(N) for N trials)
    format: str | None = None
    times: str | None = None
    sync: dict = field(default_factory=dict)
    sequences: tuple[str, ...] | None = None
    duplicates: str = "keep"
    ignore_covariances: bool = False


@dataclass(frozen=True)
class Task:
    """One (algorithm, sequence, trial): its ``metrics`` run on one (reference, estimate)
    pair, each read with its reading options (``duplicates``, ``ignore_covariances``: the
    fields of :class:`~slameval.formats.options.ReadOptions`). ``error`` set: the run fails
    without reading anything (no file for this trial)."""

    algorithm: str
    sequence: str
    trial: str
    ref: str
    est: str | None
    metrics: tuple[MetricSpec, ...]
    sync: dict
    ref_format: str | None = None
    est_format: str | None = None
    ref_times: str | None = None
    est_times: str | None = None
    ref_duplicates: str = "keep"
    est_duplicates: str = "keep"
    ref_ignore_covariances: bool = False
    est_ignore_covariances: bool = False
    error: str | None = None


@dataclass
class BenchConfig:
    path: str | None
    title: str
    sequences: list[Sequence]
    algorithms: list[Algorithm]
    metrics: list[MetricSpec]
    tasks: list[Task]
    sync: dict = field(default_factory=dict)
    gates: list[Gate] = field(default_factory=list)
    labels: dict = field(default_factory=dict)
    source: str = "config"
    robustness: RobustnessOptions | None = None  # the robustness: key's thresholds; None: no scores

    @property
    def n_runs(self) -> int:
        return sum(len(t.metrics) for t in self.tasks)

    def sequence_label(self, name: str) -> str:
        for s in self.sequences:
            if s.name == name:
                return s.label or s.name
        return name
