"""Reading a result file of either kind: slameval's own (``--save-results FILE.json``,
:mod:`slameval.runs.saved_results`) or evo's (``--save_results FILE.zip``,
:mod:`slameval.runs.evo_results`), as a :class:`~slameval.runs.saved_results.SavedResult`. Above both
modules, so that neither imports the other's way of reading."""

from __future__ import annotations

from slameval.runs.evo_results import is_zip, load_evo_result
from slameval.runs.saved_results import SavedResult, parse_result, read_json


def load_result(path: str) -> SavedResult:
    """The result file ``path`` (written by ``--save-results`` or
    :func:`~slameval.runs.saved_results.save_result`, or an evo ``--save_results`` zip) as a
    :class:`SavedResult`; SlamevalError naming the file when it is not one this version reads."""
    if is_zip(path):
        return load_evo_result(path)
    return parse_result(read_json(path, "slameval result file"), path)
