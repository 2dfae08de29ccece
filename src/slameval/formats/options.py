"""The reading options of every trajectory reader, declared once: ``read_trajectory`` takes them,
the command line makes its input flags from these fields (per role for the REF EST commands:
``--ref-format``, ``--est-topic``; plain for the one-input commands: ``--format``) and the bench
config's keys are the field names."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from slameval.core.errors import SlamevalError
from slameval.core.options import OptionError, check_options, option

TEXT_FORMATS = ("tum", "kitti", "euroc")
BAG_FORMATS = ("bag", "bag2", "mcap")
FORMATS = TEXT_FORMATS + BAG_FORMATS

# what becomes of poses that repeat a stamp: all kept in file order (evo), the first (the old
# drop_duplicates), the last (the TUM benchmark scripts, whose dict keeps the last line of a stamp)
DUPLICATES = ("keep", "first", "last")

# the fields a command sets per input (--ref-format, --est-format; --format for one input); the
# others are set once for every input of a command
PER_INPUT = ("format", "times", "topic", "frames")


@dataclass(frozen=True)
class ReadOptions:
    """How a trajectory file is read: its ``format`` (detected when None), a KITTI ``times``
    file, for bags and MCAP the ``topic`` (or the TF ``frames`` parent, child) and whether
    poses are stamped by record time, what becomes of poses that repeat a stamp, and whether
    the file's covariances are read. ``ReadOptions("kitti")`` is short for the format alone."""

    SHORTHAND: ClassVar[str] = "format"

    format: str | None = option(None, "input format (default: detected)", choices=FORMATS, group="input")
    times: str | None = option(None, "KITTI times file of the input", metavar="FILE", group="input")
    topic: str | None = option(None, "bag/MCAP: the topic to read (PoseStamped, PoseWithCovarianceStamped, Odometry, "
                               "TransformStamped, or /tf:PARENT.CHILD)", metavar="TOPIC", group="input")
    frames: tuple[str, str] | None = option(None, "bag/MCAP: the TF frames", metavar=("PARENT", "CHILD"),
                                            group="input")
    use_record_time: bool = option(False, "bag/MCAP: stamp poses by record time instead of message header stamps",
                                   group="input")
    duplicates: str = option("keep", "poses repeating a timestamp: keep all (evo), the first, or the last (the TUM "
                                     "benchmark scripts)", choices=DUPLICATES, group="input")
    ignore_covariances: bool = option(False, "read the poses without the covariances the file carries (no NEES)",
                                      group="input")

    def __post_init__(self) -> None:
        check_options(self)
        if self.topic is not None and not self.topic:
            raise OptionError("topic", "is empty; name one of the bag's topics (slameval info FILE --topics lists "
                                       "them)")


def duplicates_mode(duplicates: str | None, drop_duplicates: bool) -> str:
    """The ``duplicates`` mode from it and the older ``drop_duplicates`` (an alias of first)."""
    if duplicates is None:
        return "first" if drop_duplicates else "keep"
    mode = ReadOptions(duplicates=duplicates).duplicates  # validated
    if drop_duplicates and mode != "first":
        raise SlamevalError(f"`drop_duplicates` keeps the first pose of a repeated stamp, `duplicates` {mode} "
                            "another: give one of them")
    return mode
