"""The ``diagnosis`` option of ape and its precondition (``MIN_PAIRS`` matched pairs), apart
from the diagnosis itself (:mod:`slameval.metrics.diagnosis`), which a run imports only when it
diagnoses (not with ``--no-diagnosis``)."""

from __future__ import annotations

from typing import Any

from slameval.core.errors import ResultWarning
from slameval.core.options import option

MIN_PAIRS = 50  # fewer matched pairs: no diagnosis (diagnosis_skipped)


def diagnosis_option() -> Any:
    """The ``diagnosis`` option of ape (the command line offers ``--no-diagnosis``)."""
    return option(True, "say what kind of error it is: drift, jumps or noise (see slameval.metrics.diagnosis)",
                  group="diagnosis")


def skipped_warning(n_pairs: int) -> ResultWarning | None:
    """``diagnosis_skipped`` when ``n_pairs`` is below MIN_PAIRS (else None)."""
    if n_pairs >= MIN_PAIRS:
        return None
    return ResultWarning("diagnosis_skipped", f"no diagnosis: {n_pairs} matched pairs, fewer than the {MIN_PAIRS} it "
                         "needs to tell jumps, drift and noise apart", n_pairs=n_pairs, min_pairs=MIN_PAIRS)
