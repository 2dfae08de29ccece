"""Command-line flags made from the options classes (:mod:`slameval.core.options`): each
field becomes ``--field-name`` (or its declared flag) with the field's default, help, choices
and metavar, and the parsed namespace goes back into the class. Error messages that name a
field (```max_dt```) are given the flag instead (``--max-dt``)."""

from __future__ import annotations

import argparse
import re
from typing import TYPE_CHECKING, Any, TypeVar

from slameval.cli import StoreOnce
from slameval.core.options import (
    OptionField,
    OptionPath,
    base_type,
    build_options,
    nested_fields,
    option_fields,
    option_paths,
    tuple_items,
)

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

T = TypeVar("T", bound="DataclassInstance")

_FIELD_RE = re.compile(r"`([a-z_][a-z0-9_.]*)`")


def _default_text(default: Any) -> str:
    if isinstance(default, tuple) and all(isinstance(x, float) for x in default):
        return " ".join(f"{x:g}" for x in default)
    return f"{default:g}" if isinstance(default, float) else str(default)


def _is_on_by_default(opt: OptionField, default: Any) -> bool:
    return base_type(opt.type) is bool and default is True


def command_flag(p: OptionPath) -> str:
    """The flag :func:`add_options` makes for the option at ``p``: its declared flag or its
    path with dashes (``align.t_start`` -> ``--align-t-start``), as ``--no-NAME`` for a bool
    that is on by default (the switch turns it off)."""
    return "--no-" + p.flag.removeprefix("--") if _is_on_by_default(p.option, p.default) else p.flag


def add_options(parser: argparse._ActionsContainer, cls: type, groups: dict[str, Any] | None = None,
                repeat: tuple[str, ...] = (), only: tuple[str, ...] | None = None, prefix: str = "",
                defaults: Any = None, label: str = "") -> None:
    """Add a flag for every option of ``cls`` and of the options it holds (by path:
    :func:`~slameval.core.options.option_paths`) to ``parser`` (a parser or an argument
    group), or to ``groups[spec.group]`` for an option declared in a group that ``groups``
    holds. The namespace's attribute is the option's path (``align.t_start``). ``only``:
    the paths to add (all when None); ``prefix``: where ``cls`` sits (``"align."``), and
    ``defaults`` its value there (a nested default that differs from the class's);
    ``label``: whose options they are, said in their help (``the reference``).

    A bool option is a switch: ``--name`` (store true) when its default is False,
    ``--no-name`` (store false into the same field) when its default is True. The options
    named in ``repeat`` may be given several times: the namespace holds the list of the
    values given, or None when none was (the command then makes one options object per
    value, see :func:`options_from`)."""
    for p in option_paths(cls, prefix, defaults):
        if only is not None and p.path not in only:
            continue
        opt, spec = p.option, p.option.spec
        target = (groups or {}).get(spec.group or "", parser)
        help_text = f"{label}: {spec.help}" if label else spec.help
        kw: dict[str, Any] = {"dest": p.path, "default": p.default}
        kind = base_type(opt.type)
        if _is_on_by_default(opt, p.default):
            help_text = f"turn off what is on by default: {help_text}"
            kw["action"] = "store_false"
        elif kind is bool:
            kw["action"] = "store_true"
        else:
            if p.default is not None:
                help_text += f" (default {_default_text(p.default)})"
            if kind is tuple:
                items, size = tuple_items(opt.type)
                if items is float:  # numbers, also as one quoted list: --extrinsic "x y z qx qy qz qw"
                    kw.update(nargs="+", type=numbers, action=NumberList)
                else:
                    kw.update(nargs="+" if size is None else size, type=items)
            else:
                kw["type"] = kind
            if spec.choices is not None:
                kw["choices"] = spec.choices
            if spec.metavar is not None:
                kw["metavar"] = spec.metavar
            if p.path in repeat:
                help_text += "; may be repeated: one result per value"
                kw.update(action="append", default=None)
        kw["help"] = help_text.replace("%", "%%")
        target.add_argument(command_flag(p), **kw)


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


def options_from(cls: type[T], args: argparse.Namespace, prefix: str = "", **changes: Any) -> T:
    """The options ``cls`` as parsed into ``args`` by :func:`add_options` (``prefix``: where
    ``cls`` sits), with the fields named in ``changes`` given those values instead (one value
    of a repeated option); a nested options value is made from its own flags, and an error
    names the option by its path."""
    values: dict[str, Any] = {}
    for opt in option_fields(cls):
        values[opt.name] = changes[opt.name] if opt.name in changes else getattr(args, prefix + opt.name)
    for n in nested_fields(cls):
        values[n.name] = options_from(n.cls, args, f"{prefix}{n.name}.")
    return build_options(cls, values, prefix)


# the transform parameters (of transform_trajectory) and --drop-duplicates (an older spelling of
# --duplicates first) as the commands spell them
_OTHER_FLAGS = {"drop_duplicates": "--drop-duplicates", "left": "--transform-left", "right": "--transform-right"}
SINGLE_INPUT_COMMANDS = ("info", "convert")


def field_flags(command: str | None = None) -> dict[str, str]:
    """Every option's path -> its flag, over the sync, alignment, check, reading
    (:class:`~slameval.formats.options.ReadOptions`) and metric options, as ``command``
    spells them: a reading option set per input (``format``) is ``--format`` for the
    one-input commands, ``--ref-format / --est-format`` for the others."""
    # here, not at the top: only a message that names an option needs them (and numpy with them),
    # and every error of every command may be one (history and compare import no numpy)
    from slameval.cli.result_checks import ResultChecks
    from slameval.core.associate import SyncOptions
    from slameval.formats.options import PER_INPUT, ReadOptions
    from slameval.metrics.consistency import ConsistencyOptions
    from slameval.metrics.registry import METRICS

    classes = (SyncOptions, ResultChecks, ReadOptions, ConsistencyOptions, *(m.options for m in METRICS.values()))
    names = {p.path: command_flag(p) for cls in classes for p in option_paths(cls)}
    for role in ("ref", "est"):
        names.update({p.path: command_flag(p) for p in option_paths(ReadOptions, role + ".")})
    if command not in SINGLE_INPUT_COMMANDS:
        names.update({f: f"{names['ref.' + f]} / {names['est.' + f]}" for f in PER_INPUT})
    return {**names, **_OTHER_FLAGS}


def with_flags(message: str, command: str | None = None) -> str:
    """``message`` with each backquoted option field name said as the flag of ``command``."""
    if "`" not in message:
        return message
    names = field_flags(command)
    return _FIELD_RE.sub(lambda m: names.get(m.group(1), m.group(0)), message)
