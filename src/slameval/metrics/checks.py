"""Checks on finished results for scripts and CI: ``fail_on_warning`` (any result warning is
an error, exit 2) and ``min_coverage`` (a gate: an estimate covering less of the reference's
time than this percentage fails, exit 1, as a bench ``--fail-if`` gate)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from slameval.core.options import check_options, option

WARNING_STATUS = 2
GATE_STATUS = 1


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


def check_results(results: Sequence[tuple[str, Any]], checks: ResultChecks) -> tuple[int, str] | None:
    """The first failed check of ``results`` [(label, result)] as (exit status, one line), or
    None when every check passes. Warnings come first (they make a number untrustworthy), then
    the coverage gate. A result without ``coverage`` is not gated."""
    if checks.fail_on_warning:
        flagged = [(label, w) for label, res in results for w in getattr(res, "warnings", ())]
        if flagged:
            label, w = flagged[0]
            more = f" (and {len(flagged) - 1} more)" if len(flagged) > 1 else ""
            return WARNING_STATUS, f"{label}: warning {w.code}: {w.message}{more} (`fail_on_warning`)"
    if checks.min_coverage is not None:
        for label, res in results:
            coverage = getattr(res, "coverage", None)
            if coverage is None:
                continue
            pct = coverage.percent
            if pct is None or pct < checks.min_coverage:
                got = "an undefined share (the reference spans no time)" if pct is None else f"{pct:.4g} %"
                return GATE_STATUS, (f"{label} covers {got} of the reference's time, below `min_coverage` "
                                     f"{checks.min_coverage:g} %")
    return None
