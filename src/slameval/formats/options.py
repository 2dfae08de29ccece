"""The reading options of every trajectory reader, declared once (the command line's input flags
and the bench config keys come from these fields)."""

from __future__ import annotations

from dataclasses import dataclass

from slameval.core.errors import SlamevalError
from slameval.core.options import check_options, option

# what becomes of poses that repeat a stamp: all kept in file order (evo), the first (the old
# drop_duplicates), the last (the TUM benchmark scripts, whose dict keeps the last line of a stamp)
DUPLICATES = ("keep", "first", "last")


@dataclass(frozen=True)
class ReadOptions:
    """How a trajectory file is read."""

    duplicates: str = option("keep", "poses repeating a timestamp: keep all (evo), the first, or the last (the TUM "
                                     "benchmark scripts)", choices=DUPLICATES, group="input")
    ignore_covariances: bool = option(False, "read the poses without the covariances the file carries (no NEES)",
                                      group="input")

    def __post_init__(self) -> None:
        check_options(self)


def duplicates_mode(duplicates: str | None, drop_duplicates: bool) -> str:
    """The ``duplicates`` mode from it and the older ``drop_duplicates`` (an alias of first)."""
    if duplicates is None:
        return "first" if drop_duplicates else "keep"
    mode = ReadOptions(duplicates=duplicates).duplicates  # validated
    if drop_duplicates and mode != "first":
        raise SlamevalError(f"`drop_duplicates` keeps the first pose of a repeated stamp, `duplicates` {mode} "
                            "another: give one of them")
    return mode
