"""Command-line flags made from the options classes (:mod:`slameval.core.options`): each
field becomes ``--field-name`` (or its declared flag) with the field's default, help, choices
and metavar, and the parsed namespace goes back into the class. Error messages that name a
field (```max_dt```) are given the flag instead (``--max-dt``)."""

from __future__ import annotations

import argparse
import re
from typing import Any, TypeVar

from slameval.core.options import base_type, flags, option_fields

T = TypeVar("T")

_FIELD_RE = re.compile(r"`([a-z_][a-z0-9_]*)`")


def _default_text(default: Any) -> str:
    if isinstance(default, tuple):
        return " ".join(f"{x:g}" for x in default)
    return f"{default:g}" if isinstance(default, float) else str(default)


def add_options(parser: argparse.ArgumentParser, cls: type, groups: dict[str, Any] | None = None) -> None:
    """Add a flag for every option of ``cls`` to ``parser``, or to ``groups[spec.group]``
    for an option declared in a group that ``groups`` holds."""
    for opt in option_fields(cls):
        spec = opt.spec
        target = (groups or {}).get(spec.group or "", parser)
        help_text = spec.help
        if opt.default not in (None, False):
            help_text += f" (default {_default_text(opt.default)})"
        kw: dict[str, Any] = {"dest": opt.name, "default": opt.default, "help": help_text.replace("%", "%%")}
        kind = base_type(opt.type)
        if kind is bool:
            kw["action"] = "store_true"
        else:
            if kind is tuple:
                kw.update(nargs="+", type=float)
            else:
                kw["type"] = kind
            if spec.choices is not None:
                kw["choices"] = spec.choices
            if spec.metavar is not None:
                kw["metavar"] = spec.metavar
        target.add_argument(opt.flag, **kw)


def options_from(cls: type[T], args: argparse.Namespace) -> T:
    """The options ``cls`` as parsed into ``args`` by :func:`add_options`."""
    return cls(**{opt.name: getattr(args, opt.name) for opt in option_fields(cls)})


# the reading parameters (of read_trajectory, transform_trajectory) as the commands spell them:
# per role for the REF EST commands, plain for the one-input commands (info, convert)
_READ_FLAGS = {"drop_duplicates": "--drop-duplicates", "use_record_time": "--use-record-time",
               "left": "--transform-left", "right": "--transform-right"}
_ROLE_FLAGS = {"fmt": "--ref-format / --est-format", "topic": "--ref-topic / --est-topic",
               "frames": "--ref-frames / --est-frames", "times_path": "--ref-times / --est-times"}
_SINGLE_FLAGS = {"fmt": "--format", "topic": "--topic", "frames": "--frames", "times_path": "--times"}
SINGLE_INPUT_COMMANDS = ("info", "convert")


def field_flags(command: str | None = None) -> dict[str, str]:
    """Every option field's name -> its flag, over the sync, alignment and metric options and
    the reading parameters (as ``command`` spells them)."""
    from slameval.core.alignment import AlignOptions
    from slameval.core.associate import SyncOptions
    from slameval.metrics.checks import ResultChecks
    from slameval.metrics.registry import METRICS

    names = dict(flags(SyncOptions, AlignOptions, ResultChecks, *(m.options for m in METRICS.values())))
    return {**names, **_READ_FLAGS, **(_SINGLE_FLAGS if command in SINGLE_INPUT_COMMANDS else _ROLE_FLAGS)}


def with_flags(message: str, command: str | None = None) -> str:
    """``message`` with each backquoted option field name said as the flag of ``command``."""
    if "`" not in message:
        return message
    names = field_flags(command)
    return _FIELD_RE.sub(lambda m: names.get(m.group(1), m.group(0)), message)
