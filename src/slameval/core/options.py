"""Typed options, each declared once.

An options class is a frozen dataclass whose fields are made by :func:`option`: the field's
name (what the Python API and the bench config call it, ``max_dt``), its type (the
annotation), its default, a help text and its bounds. The command line derives its flags
from the same fields (``--max-dt``), so nothing is declared twice. :func:`check_options`, run
by each class's ``__post_init__``, validates every field and normalises numbers (an int given
for a float becomes a float, a list given for a tuple a tuple).

A bad value is an :class:`OptionError` that names the field; the command line says the flag
instead. Domain messages that mention an option write its field name in backquotes
(```max_dt```) so that the command line can say the flag there too.
"""

from __future__ import annotations

import math
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from typing import TYPE_CHECKING, Any, NamedTuple, TypeVar

from slameval.core.errors import SlamevalError

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

T = TypeVar("T", bound="DataclassInstance")

# int64 nanoseconds hold about +-9.22e9 s: a time option beyond that cannot be represented
MAX_SECONDS = 9.2e9
MAX_LENGTH_M = 1e9  # the longest segment length an option takes (beyond, float32 distances are not exact)


@dataclass(frozen=True)
class OptionSpec:
    """What an option is besides its type and default: ``help`` (one line), ``choices``,
    inclusive ``minimum`` / ``maximum``, ``positive`` (> 0), ``unit`` (for messages),
    ``metavar`` and ``flag`` (the command line's name when it is not ``--field-name``),
    ``group`` (the help section it is listed in)."""

    help: str
    choices: tuple[str, ...] | None = None
    minimum: float | None = None
    maximum: float | None = None
    positive: bool = False
    unit: str = ""
    metavar: str | None = None
    flag: str | None = None
    group: str | None = None


def option(default: Any, help: str, **spec: Any) -> Any:
    """A dataclass field that is an option (see :class:`OptionSpec` for ``spec``)."""
    return field(default=default, metadata={"option": OptionSpec(help, **spec)})


class OptionError(SlamevalError):
    """An option's value is wrong: ``field`` names it, ``reason`` says what is wrong."""

    def __init__(self, field_name: str, reason: str):
        super().__init__(f"`{field_name}` {reason}")
        self.field = field_name
        self.reason = reason


class OptionField(NamedTuple):
    """One option of an options class: its name, type, default and spec."""

    name: str
    type: Any
    default: Any
    spec: OptionSpec

    @property
    def flag(self) -> str:
        return self.spec.flag or "--" + self.name.replace("_", "-")


# option_fields' cache, by class (functools.cache would type its argument as Hashable, which a
# class is not to mypy, and would not check the argument's type at all)
_FIELDS: dict[type, tuple[OptionField, ...]] = {}


def option_fields(cls: type) -> tuple[OptionField, ...]:
    """The options of the options class ``cls``, in declaration order (computed once per class)."""
    found = _FIELDS.get(cls)
    if found is None:
        found = _FIELDS[cls] = _option_fields(cls)
    return found


def _option_fields(cls: type) -> tuple[OptionField, ...]:
    hints = typing.get_type_hints(cls)
    return tuple(
        OptionField(f.name, hints[f.name], f.default, f.metadata["option"])
        for f in fields(cls) if "option" in f.metadata
    )


def _alternatives(annotation: Any) -> tuple[Any, ...]:
    """The members of a union annotation (``float | None`` -> (float, NoneType))."""
    if isinstance(annotation, types.UnionType) or typing.get_origin(annotation) is typing.Union:
        return typing.get_args(annotation)
    return (annotation,)


def base_type(annotation: Any) -> Any:
    """The type an option holds when it is not None: float, int, str, bool or tuple."""
    kinds = [a for a in _alternatives(annotation) if a is not type(None)]
    return typing.get_origin(kinds[0]) or kinds[0]


def check_value(opt: OptionField, value: Any) -> Any:
    """``value`` checked against ``opt`` and normalised; raises :class:`OptionError`."""
    spec = opt.spec
    if value is None:
        if type(None) in _alternatives(opt.type):
            return None
        raise OptionError(opt.name, "must be given (not null)")
    kind = base_type(opt.type)
    if kind is tuple:
        if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)) or not value:
            raise OptionError(opt.name, f"must be a non-empty list of numbers, got {_got(value)}")
        return tuple(_number(opt, x, float) for x in value)
    if kind is bool:
        if not isinstance(value, bool):
            raise OptionError(opt.name, f"must be true or false, got {_got(value)}")
        return value
    if kind is str:
        if not isinstance(value, str):
            raise OptionError(opt.name, f"must be a string, got {_got(value)}")
        if spec.choices is not None and value not in spec.choices:
            raise OptionError(opt.name, f"must be one of {', '.join(spec.choices)}, got {_got(value)}")
        return value
    return _number(opt, value, kind)


def _number(opt: OptionField, value: Any, kind: type) -> Any:
    spec = opt.spec
    unit = f" {spec.unit}" if spec.unit else ""
    in_unit = f" ({spec.unit})" if spec.unit else ""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        what = "a whole number" if kind is int else "a number"
        raise OptionError(opt.name, f"must be {what}{in_unit}, got {_got(value)}")
    if kind is int and not isinstance(value, int):
        if not (math.isfinite(value) and value == int(value)):
            raise OptionError(opt.name, f"must be a whole number, got {_got(value)}")
        value = int(value)
    given = value
    if kind is float:
        try:
            value = float(value)
        except OverflowError:  # an int beyond float64
            value = math.inf
        if not math.isfinite(value):
            raise OptionError(opt.name, f"must be a finite number{in_unit}, got {_got(given)}")
    if spec.positive and not value > 0:
        raise OptionError(opt.name, f"must be positive, got {_got(given)}")
    if spec.minimum is not None and value < spec.minimum:
        raise OptionError(opt.name, f"must be at least {_bound(spec.minimum, kind)}{unit}, got {_got(given)}")
    if spec.maximum is not None and value > spec.maximum:
        raise OptionError(opt.name, f"must be at most {_bound(spec.maximum, kind)}{unit}, got {_got(given)}")
    return value


def _got(value: Any, limit: int = 40) -> str:
    """``value`` as a message shows it: its repr, cut short (a huge int has no repr past
    Python's digit limit, a long list or string would fill the screen)."""
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 128:
        return f"a number of about {int(value.bit_length() * 0.30103) + 1} digits"
    try:
        text = repr(value)
    except ValueError:  # a huge int inside a list
        return f"a {type(value).__name__}"
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _bound(bound: float, kind: type) -> str:
    """A bound as a message shows it: a whole number in full for an int option (2**62, not
    4.61169e+18), else in %g."""
    if isinstance(bound, int):
        return str(bound)
    if kind is int and bound.is_integer():
        return str(int(bound))
    return f"{bound:g}"


def check_options(obj: object) -> None:
    """Validate and normalise every option field of the dataclass instance ``obj`` in place
    (for the ``__post_init__`` of a frozen options class)."""
    for opt in option_fields(type(obj)):
        value = getattr(obj, opt.name)
        checked = check_value(opt, value)
        if checked is not value:
            object.__setattr__(obj, opt.name, checked)


def with_fields(options: T, changes: Mapping[str, Any], what: str) -> T:
    """``options`` with the fields in ``changes`` replaced (validated again); an unknown name
    is an error that lists the names ``what`` (a function's name) takes."""
    if not changes:
        return options
    names = [o.name for o in option_fields(type(options))]
    unknown = [k for k in changes if k not in names]
    if unknown:
        raise SlamevalError(f"{what} has no option {unknown[0]!r}; its options: {', '.join(names)}")
    return replace(options, **changes)


def options_dict(options: object) -> dict[str, Any]:
    """The options as JSON values (tuples as lists), in declaration order."""
    return {o.name: _jsonable(getattr(options, o.name)) for o in option_fields(type(options))}


def _jsonable(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value
