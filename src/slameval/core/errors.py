"""User-facing errors and warnings.

Every problem with the user's input is a :class:`SlamevalError` that knows the file and line
it concerns, so the command line can print ``slameval: error: FILE:LINE: message`` and stop.
"""

from __future__ import annotations

import os
import sys
import warnings
from typing import Any

# the package's folder: a warning points at the first frame outside it (the caller's own line)
_PACKAGE = os.path.dirname(os.path.dirname(os.path.abspath(__file__))) + os.sep


class SlamevalError(ValueError):
    """Bad input or an impossible request; ``str()`` gives ``FILE:LINE: message``."""

    def __init__(self, message: str, path: str | None = None, line: int | None = None):
        super().__init__(message)
        self.message = message
        self.path = path
        self.line = line

    def __str__(self) -> str:
        where = ""
        if self.path is not None:
            where = f"{self.path}:" + (f"{self.line}:" if self.line is not None else "") + " "
        return where + self.message


class SlamevalWarning(UserWarning):
    """Something was wrong with the input but has a defined, documented fix-up."""


def warn(message: str, path: str | None = None, line: int | None = None) -> None:
    """Issue a :class:`SlamevalWarning` located at ``path:line`` when given, attributed to the
    caller's line (the first frame outside the package), as a library's warnings are."""
    level, frame = 2, sys._getframe(1)
    while frame.f_back is not None and frame.f_code.co_filename.startswith(_PACKAGE):
        level, frame = level + 1, frame.f_back
    warnings.warn(str(SlamevalError(message, path, line)), SlamevalWarning, stacklevel=level)


class ResultWarning:
    """A warning attached to a result (not raised): ``code`` names its kind
    (``alignment_degenerate``, ``low_coverage``, ...), ``message`` says it in one line, and
    ``numbers`` holds the measured values behind it. JSON: ``{"code", "message", **numbers}``.
    A plain class, for its constructor that takes the numbers as keywords (``ResultWarning(code,
    message, rmse_m=0.1)``)."""

    __slots__ = ("code", "message", "numbers")

    def __init__(self, code: str, message: str, **numbers: Any):
        self.code = code
        self.message = message
        self.numbers = numbers

    def __repr__(self) -> str:
        return f"ResultWarning({self.code!r}, {self.message!r})"

    def __eq__(self, other: object) -> bool:
        return (isinstance(other, ResultWarning) and (self.code, self.message, self.numbers)
                == (other.code, other.message, other.numbers))

    def to_dict(self) -> dict[str, Any]:
        return {"code": self.code, "message": self.message, **self.numbers}
