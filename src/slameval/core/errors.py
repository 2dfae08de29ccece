"""User-facing errors and warnings.

Every problem with the user's input is a :class:`SlamevalError` that knows the file and line
it concerns, so the command line can print ``slameval: error: FILE:LINE: message`` and stop.
"""

from __future__ import annotations

import warnings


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
    """Issue a :class:`SlamevalWarning` located at ``path:line`` when given."""
    warnings.warn(str(SlamevalError(message, path, line)), SlamevalWarning, stacklevel=3)
