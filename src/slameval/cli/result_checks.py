"""The metric commands' checks on finished results, for scripts and CI, and their exit status:
``fail_on_warning`` (any result warning is an error, exit 2) and ``min_coverage``, a gate
(:class:`slameval.runs.gates.Gate` ``coverage_pct < PCT``, as a bench ``--fail-if`` gate: an
estimate covering less of the reference's time fails, exit 1)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from slameval.core.errors import SlamevalError
from slameval.core.options import check_options, option

if TYPE_CHECKING:
    from slameval.runs.gates import Gate


@dataclass(frozen=True)
class ResultChecks:
    """``fail_on_warning``: a result that carries a warning fails (exit 2);
    ``min_coverage``: a result whose coverage (100 x ref_time_fraction) is below it fails (exit 1)."""

    fail_on_warning: bool = option(False, "after printing the results, exit 2 if any result carries a warning "
                                   "(a degenerate alignment...)", group="checks")
    min_coverage: float | None = option(None, "after printing the results, exit 1 if an estimate covers less than "
                                        "PCT % of the reference's time", minimum=0.0, maximum=100.0, unit="%",
                                        metavar="PCT", group="checks")

    def __post_init__(self) -> None:
        check_options(self)

    def coverage_gate(self, kind: str) -> Gate | None:
        """``min_coverage`` as the gate ``KIND.coverage_pct < PCT`` (None when not given)."""
        if self.min_coverage is None:
            return None
        from slameval.runs.gates import Gate  # the gates' module, only for a run that asks for one

        return Gate(f"{kind}.coverage_pct < {self.min_coverage:g}", kind, "coverage_pct", "<", self.min_coverage)


def check_results(results: Sequence[tuple[str, Any]], checks: ResultChecks) -> str | None:
    """The first failed check of ``results`` [(label, result)] as one line, or None when
    every check passes. A warning raises :class:`SlamevalError` (exit 2: it makes a number
    untrustworthy); then the coverage gate, whose failure is the line returned (exit 1). A
    result without ``coverage`` is not gated; one whose coverage is undefined fails."""
    if checks.fail_on_warning:
        flagged = [(label, w) for label, res in results for w in getattr(res, "warnings", ())]
        if flagged:
            label, w = flagged[0]
            more = f" (and {len(flagged) - 1} more)" if len(flagged) > 1 else ""
            raise SlamevalError(f"{label}: warning {w.code}: {w.message}{more} (`fail_on_warning`)")
    for label, res in results:
        gate = checks.coverage_gate(res.metric)
        coverage = getattr(res, "coverage", None)
        if gate is None or coverage is None:
            continue
        pct = coverage.percent
        if pct is None or gate.fails(pct):
            got = "an undefined share (the reference spans no time)" if pct is None else f"{pct:.4g} %"
            return f"{label} covers {got} of the reference's time, below `min_coverage` {gate.threshold:g} %"
    return None
