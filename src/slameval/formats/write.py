"""Writing text files atomically (never half-written) with round-trip float precision."""

from __future__ import annotations

import os
import re

import numpy as np

from slameval.core.errors import SlamevalError
from slameval.core.timestamps import ns_to_seconds_text


def format_rows(
    values: np.ndarray, stamps_ns: np.ndarray | None, ns_integer: bool = False, sep: str = " "
) -> str:
    """Rows of ``repr`` floats (shortest exact round trip), led by the stamp when given."""
    rows = [sep.join(map(repr, r)) for r in values.tolist()]
    if stamps_ns is not None:
        stamp_text = [str(s) for s in stamps_ns.tolist()] if ns_integer else ns_to_seconds_text(stamps_ns)
        rows = [s + sep + r for s, r in zip(stamp_text, rows)]
    return "\n".join(rows) + ("\n" if rows else "")


def safe_filename(s: str) -> str:
    """``s`` as a file name part: runs of characters other than letters, digits, ``_.-`` become ``_``."""
    return re.sub(r"[^A-Za-z0-9_.\-]+", "_", s).strip("_") or "x"


def check_folder(path: str, what: str = "") -> str:
    """The folder an output ``path`` goes to; an error (naming the output ``what``) when it
    does not exist."""
    directory = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(directory):
        raise SlamevalError(f"{what}: cannot write: the folder does not exist" if what
                            else "cannot write: the folder does not exist", path)
    return directory


def atomic_write(path: str, text: str | bytes) -> None:
    """Write to a temporary file beside ``path`` and rename it over, so readers never see a
    partial file and a failure leaves nothing behind."""
    directory = check_folder(path)
    import tempfile  # ~4 ms to import: only when writing

    fd, tmp = tempfile.mkstemp(dir=directory, prefix=".slameval-", suffix=".tmp")
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        with os.fdopen(fd, "wb") as f:
            f.write(text.encode("utf-8") if isinstance(text, str) else text)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
