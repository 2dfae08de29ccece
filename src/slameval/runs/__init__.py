"""Many runs at once: algorithms x sequences x trials x metrics, with tables, regression gates,
a results history in SQLite, and scale-out on a Dask cluster.

>>> from slameval.runs import load_config, run_bench
>>> results = run_bench(load_config("bench.yaml"), db="slameval.db")
>>> print(results.summaries[0].trials["rmse"]["mean"])

The command line is ``slameval bench``, ``slameval compare`` and ``slameval history``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

# the public names by the module that defines them, imported on first use: a command that needs
# one module of runs/ (the gates, saved results) does not import the whole benchmark machinery
_EXPORTS = {
    "BenchConfig": "config", "ConfigErrors": "config", "load_config": "config",
    "BenchResults": "bench_results", "execute": "coordinator", "run_bench": "benchmark",
    "Gate": "gates", "GateCheck": "gates", "evaluate_gates": "gates", "parse_gate": "gates",
    "MetricSpec": "metric_specs", "Outcome": "outcome", "Summary": "trials", "summarize": "trials",
}
__all__ = [
    "BenchConfig", "BenchResults", "ConfigErrors", "Gate", "GateCheck", "MetricSpec", "Outcome", "Summary",
    "evaluate_gates", "execute", "load_config", "parse_gate", "run_bench", "summarize",
]

if TYPE_CHECKING:
    from slameval.runs.bench_results import BenchResults
    from slameval.runs.benchmark import run_bench
    from slameval.runs.config import BenchConfig, ConfigErrors, load_config
    from slameval.runs.coordinator import execute
    from slameval.runs.gates import Gate, GateCheck, evaluate_gates, parse_gate
    from slameval.runs.metric_specs import MetricSpec
    from slameval.runs.outcome import Outcome
    from slameval.runs.trials import Summary, summarize


def __getattr__(name: str) -> Any:
    """A public name, imported from its module on first use."""
    import importlib

    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value
