"""Command-line flags made from the options classes (:mod:`slameval.core.options`): each
field becomes ``--field-name`` (or its declared flag) with the field's default, help, choices
and metavar, and the parsed namespace goes back into the class. Error messages that name a
field (```max_dt```) are given the flag instead (``--max-dt``)."""

from __future__ import annotations

import argparse
import re
from typing import Any, TypeVar

from slameval.cli import StoreOnce
from slameval.core.options import OptionField, base_type, option_fields

T = TypeVar("T")

_FIELD_RE = re.compile(r"`([a-z_][a-z0-9_]*)`")


def _default_text(default: Any) -> str:
    if isinstance(default, tuple):
        return " ".join(f"{x:g}" for x in default)
    return f"{default:g}" if isinstance(default, float) else str(default)


def _is_on_by_default(opt: OptionField) -> bool:
    return base_type(opt.type) is bool and opt.default is True


def command_flag(opt: OptionField) -> str:
    """The flag :func:`add_options` makes for ``opt``: its declared flag, or ``--no-NAME`` for
    a bool that is on by default (the switch turns it off)."""
    return "--no-" + opt.flag.removeprefix("--") if _is_on_by_default(opt) else opt.flag


def add_options(parser: argparse._ActionsContainer, cls: type, groups: dict[str, Any] | None = None,
                repeat: tuple[str, ...] = ()) -> None:
    """Add a flag for every option of ``cls`` to ``parser`` (a parser or an argument group), or
    to ``groups[spec.group]`` for an option declared in a group that ``groups`` holds.

    A bool option is a switch: ``--name`` (store true) when its default is False,
    ``--no-name`` (store false into the same field) when its default is True. The options
    named in ``repeat`` may be given several times: the namespace holds the list of the
    values given, or None when none was (the command then makes one options object per
    value, see :func:`options_from`)."""
    for opt in option_fields(cls):
        spec = opt.spec
        target = (groups or {}).get(spec.group or "", parser)
        help_text = spec.help
        kw: dict[str, Any] = {"dest": opt.name, "default": opt.default}
        kind = base_type(opt.type)
        if _is_on_by_default(opt):
            help_text = f"turn off what is on by default: {help_text}"
            kw["action"] = "store_false"
        elif kind is bool:
            kw["action"] = "store_true"
        else:
            if opt.default is not None:
                help_text += f" (default {_default_text(opt.default)})"
            if kind is tuple:
                kw.update(nargs="+", type=numbers, action=NumberList)
            else:
                kw["type"] = kind
            if spec.choices is not None:
                kw["choices"] = spec.choices
            if spec.metavar is not None:
                kw["metavar"] = spec.metavar
            if opt.name in repeat:
                help_text += "; may be repeated: one result per value"
                kw.update(action="append", default=None)
        kw["help"] = help_text.replace("%", "%%")
        target.add_argument(command_flag(opt), **kw)


def numbers(value: str) -> list[float]:
    """One argument of a list option: a number, or several separated by spaces or commas (a
    quoted "x y z")."""
    try:
        found = [float(x) for x in value.replace(",", " ").split()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{value!r} is not a list of numbers") from None
    if not found:
        raise argparse.ArgumentTypeError("an empty argument is not a number")
    return found


class NumberList(StoreOnce):
    """A list option's arguments (each a number or a quoted list of them, see :func:`numbers`)
    stored as one flat list, given once."""

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any,
                 option_string: str | None = None) -> None:
        super().__call__(parser, namespace, [x for v in values for x in v], option_string)


def options_from(cls: type[T], args: argparse.Namespace, **changes: Any) -> T:
    """The options ``cls`` as parsed into ``args`` by :func:`add_options`, with the fields
    named in ``changes`` given those values instead (one value of a repeated option)."""
    return cls(**{opt.name: changes[opt.name] if opt.name in changes else getattr(args, opt.name)
                  for opt in option_fields(cls)})



# the reading parameters (of read_trajectory, transform_trajectory) as the commands spell them:
# per role for the REF EST commands, plain for the one-input commands (info, convert)
_READ_FLAGS = {"drop_duplicates": "--drop-duplicates", "use_record_time": "--use-record-time",
               "left": "--transform-left", "right": "--transform-right"}
_ROLE_FLAGS = {"fmt": "--ref-format / --est-format", "topic": "--ref-topic / --est-topic",
               "frames": "--ref-frames / --est-frames", "times_path": "--ref-times / --est-times"}
_SINGLE_FLAGS = {"fmt": "--format", "topic": "--topic", "frames": "--frames", "times_path": "--times"}
SINGLE_INPUT_COMMANDS = ("info", "convert")


def field_flags(command: str | None = None) -> dict[str, str]:
    """Every option field's name -> its flag, over the sync, alignment, check, reading
    (:class:`~slameval.formats.options.ReadOptions`) and metric options and the reading
    parameters (as ``command`` spells them)."""
    from slameval.core.alignment import AlignOptions
    from slameval.core.associate import SyncOptions
    from slameval.formats.options import ReadOptions
    from slameval.metrics.checks import ResultChecks
    from slameval.metrics.registry import METRICS

    classes = (SyncOptions, AlignOptions, ResultChecks, ReadOptions, *(m.options for m in METRICS.values()))
    names = {opt.name: command_flag(opt) for cls in classes for opt in option_fields(cls)}
    return {**names, **_READ_FLAGS, **(_SINGLE_FLAGS if command in SINGLE_INPUT_COMMANDS else _ROLE_FLAGS)}


def with_flags(message: str, command: str | None = None) -> str:
    """``message`` with each backquoted option field name said as the flag of ``command``."""
    if "`" not in message:
        return message
    names = field_flags(command)
    return _FIELD_RE.sub(lambda m: names.get(m.group(1), m.group(0)), message)
