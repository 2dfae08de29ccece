"""What a benchmark is, once its config is read: sequences, algorithms, the runs (tasks) and
the whole :class:`BenchConfig`. Plain dataclasses; reading and validation are in
:mod:`slameval.runs.config`."""

from __future__ import annotations

from dataclasses import dataclass, field

from slameval.formats.options import ReadOptions
from slameval.runs.gates import Gate
from slameval.runs.metric_specs import MetricSpec
from slameval.runs.robustness import RobustnessOptions


@dataclass(frozen=True)
class Sequence:
    """A sequence: its ground truth, read with ``read`` (its format, KITTI times file, bag
    topic, duplicates...: :class:`~slameval.formats.options.ReadOptions`)."""

    name: str
    groundtruth: str
    label: str = ""
    read: ReadOptions = ReadOptions()
    sync: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Algorithm:
    """An algorithm: its estimates' path pattern, read with ``read`` (``times`` there is
    unset: each trial's KITTI times file comes from the pattern ``times``)."""

    name: str
    estimate: str
    label: str = ""
    trials: str | list[int | str] | range = "glob"  # "glob" or the trial ids (range(N) for N trials)
    read: ReadOptions = ReadOptions()
    times: str | None = None
    sync: dict = field(default_factory=dict)
    sequences: tuple[str, ...] | None = None


@dataclass(frozen=True)
class Task:
    """One (algorithm, sequence, trial): its ``metrics`` run on one (reference, estimate)
    pair, each input read with its own reading options (``ref_read``, ``est_read``). ``sync``
    holds the association options the config gave (the run's identity; the others default).
    ``error`` set: the run fails without reading anything (no file for this trial)."""

    algorithm: str
    sequence: str
    trial: str
    ref: str
    est: str | None
    metrics: tuple[MetricSpec, ...]
    sync: dict
    ref_read: ReadOptions = ReadOptions()
    est_read: ReadOptions = ReadOptions()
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
