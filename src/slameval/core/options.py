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
from dataclasses import MISSING, dataclass, field, fields, replace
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
    metavar: str | tuple[str, ...] | None = None
    flag: str | None = None
    group: str | None = None


def option(default: Any, help: str, **spec: Any) -> Any:
    """A dataclass field that is an option (see :class:`OptionSpec` for ``spec``)."""
    return field(default=default, metadata={"option": OptionSpec(help, **spec)})


def nested(cls: type, **defaults: Any) -> Any:
    """A dataclass field that holds the options of another class ``cls`` (the options
    compose: ApeOptions holds an AlignOptions), with ``defaults`` for some of its fields.

    Its fields are reached by path (``align.t_start``): the command line's flag is the path
    with dashes (``--align-t-start``) unless the field declares its own. A caller may give the
    field as a ``cls`` value, as a mapping of its fields (validated like the class, an error
    naming ``align.t_start``), or, for a class with a ``SHORTHAND`` field, as that field's
    value alone (``align="se3"``)."""
    return field(default_factory=lambda: cls(**defaults), metadata={"nested": cls})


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


class NestedField(NamedTuple):
    """A field of an options class that holds another options class's value."""

    name: str
    cls: type
    default: Any  # the value it holds by default (an instance of cls)


_NESTED: dict[type, tuple[NestedField, ...]] = {}


def nested_fields(cls: type) -> tuple[NestedField, ...]:
    """The fields of the options class ``cls`` made by :func:`nested`, in declaration order
    (computed once per class)."""
    found = _NESTED.get(cls)
    if found is None:
        found = _NESTED[cls] = tuple(NestedField(f.name, f.metadata["nested"], f.default_factory())
                                     for f in fields(cls) if "nested" in f.metadata
                                     and f.default_factory is not MISSING)
    return found


class OptionPath(NamedTuple):
    """One leaf option reached from an options class: its ``path`` (``align.t_start``), the
    field, and its default there (a nested field's default value may differ from the class's)."""

    path: str
    option: OptionField
    default: Any

    @property
    def flag(self) -> str:
        return self.option.spec.flag or "--" + self.path.replace(".", "-").replace("_", "-")


def option_paths(cls: type, prefix: str = "", defaults: Any = None) -> tuple[OptionPath, ...]:
    """Every leaf option of ``cls`` and of the classes it holds, by path, in declaration order
    (``defaults``: the instance whose values are the defaults; the class's own when None)."""
    out: list[OptionPath] = []
    nested_by_name = {n.name: n for n in nested_fields(cls)}
    options = {o.name: o for o in option_fields(cls)}
    for f in fields(cls):
        if f.name in options:
            opt = options[f.name]
            out.append(OptionPath(prefix + f.name, opt, opt.default if defaults is None else getattr(defaults, f.name)))
        elif f.name in nested_by_name:
            n = nested_by_name[f.name]
            out.extend(option_paths(n.cls, f"{prefix}{f.name}.", n.default if defaults is None
                                    else getattr(defaults, f.name)))
    return tuple(out)


def flat_names(cls: type) -> dict[str, tuple[str, str]]:
    """The options of the classes ``cls`` holds, by the names their command-line flags spell
    with underscores (``align_first`` -> ("align", "first"), ``robust`` -> ("align", "robust"),
    ``estimate_offset`` -> ("offset", "estimate")): the flat spelling a bench config or an
    earlier saved result may use. A nested field's own name (``align``, the shorthand's flag)
    is not among them."""
    out: dict[str, tuple[str, str]] = {}
    held = {n.name for n in nested_fields(cls)}
    for p in option_paths(cls):
        name, _, leaf = p.path.partition(".")
        flat = p.flag.removeprefix("--").replace("-", "_")
        if leaf and "." not in leaf and flat not in held:
            out[flat] = (name, leaf)
    return out


def nest_flat(cls: type, values: Mapping[str, Any]) -> dict[str, Any]:
    """``values`` (a mapping of the options of ``cls``) with the flat spellings of
    :func:`flat_names` moved into their nested mappings and a nested shorthand (``align:
    "se3"``) as its mapping (``{"method": "se3"}``): the form :func:`options_dict` gives."""
    flat = flat_names(cls)
    held = {n.name: getattr(n.cls, "SHORTHAND", None) for n in nested_fields(cls)}
    out: dict[str, Any] = {}
    for key, value in values.items():
        if key in held and held[key] is not None and isinstance(value, str):
            value = {held[key]: value}
        if key in held and isinstance(value, Mapping):
            out[key] = {**out.get(key, {}), **value}
        elif key in flat:
            name, leaf = flat[key]
            out.setdefault(name, {})[leaf] = value
        else:
            out[key] = value
    return out


def _alternatives(annotation: Any) -> tuple[Any, ...]:
    """The members of a union annotation (``float | None`` -> (float, NoneType))."""
    if isinstance(annotation, types.UnionType) or typing.get_origin(annotation) is typing.Union:
        return typing.get_args(annotation)
    return (annotation,)


def base_type(annotation: Any) -> Any:
    """The type an option holds when it is not None: float, int, str, bool or tuple."""
    kinds = [a for a in _alternatives(annotation) if a is not type(None)]
    return typing.get_origin(kinds[0]) or kinds[0]


def tuple_items(annotation: Any) -> tuple[type, int | None]:
    """The item type of a tuple option (``tuple[float, ...]`` -> (float, None), ``tuple[str,
    str]`` -> (str, 2))."""
    kinds = [a for a in _alternatives(annotation) if a is not type(None)]
    args = typing.get_args(kinds[0])
    if len(args) == 2 and args[1] is Ellipsis:
        return args[0], None
    return args[0], len(args)


def check_value(opt: OptionField, value: Any) -> Any:
    """``value`` checked against ``opt`` and normalised; raises :class:`OptionError`."""
    spec = opt.spec
    if value is None:
        if type(None) in _alternatives(opt.type):
            return None
        raise OptionError(opt.name, "must be given (not null)")
    kind = base_type(opt.type)
    if kind is tuple:
        items, size = tuple_items(opt.type)
        what = "numbers" if items is float else "strings"
        if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)) or not value:
            raise OptionError(opt.name, f"must be a non-empty list of {what}, got {_got(value)}")
        if size is not None and len(value) != size:
            raise OptionError(opt.name, f"must be a list of {size} {what}, got {_got(value)}")
        if items is str:
            if not all(isinstance(x, str) and x for x in value):
                raise OptionError(opt.name, f"must be a list of non-empty strings, got {_got(value)}")
            return tuple(value)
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
    (for the ``__post_init__`` of a frozen options class); a nested field given as a mapping
    (or a shorthand) becomes its class's value."""
    for opt in option_fields(type(obj)):
        value = getattr(obj, opt.name)
        checked = check_value(opt, value)
        if checked is not value:
            object.__setattr__(obj, opt.name, checked)
    for n in nested_fields(type(obj)):
        value = getattr(obj, n.name)
        if not isinstance(value, n.cls):
            object.__setattr__(obj, n.name, nested_value(n, value))


def check_companions(o: object, companions: tuple[tuple[str, str, str], ...], path: str = "") -> None:
    """Raise :class:`SlamevalError` naming both fields (by their ``path``: where ``o`` sits)
    when a field of ``o`` differs from its default while its companion is off (False or None):
    ``companions`` holds (field, companion, what the field is); an option that only acts with
    another one is an error without it, not silently ignored."""
    defaults = {f.name: f.default for f in option_fields(type(o))}
    for name, companion, what in companions:
        if getattr(o, name) != defaults[name] and getattr(o, companion) in (False, None):
            raise SlamevalError(f"`{path}{name}` is {what}, which is off: give `{path}{companion}` too, or leave "
                                f"`{path}{name}` out")


def nested_value(n: NestedField, value: Any) -> Any:
    """``value`` given for the nested field ``n`` as its class's value: a mapping of its
    fields, or the value of the class's ``SHORTHAND`` field, over the field's defaults; errors
    name the field's path."""
    shorthand = getattr(n.cls, "SHORTHAND", None)
    if shorthand is not None and isinstance(value, str):
        value = {shorthand: value}
    if isinstance(value, Mapping):  # over the field's own defaults (rel's align is posyaw)
        return _merged(n.name, n.default, value)
    alone = f", or its `{n.name}.{shorthand}` alone" if shorthand else ""
    raise OptionError(n.name, f"must be a {n.cls.__name__} or a mapping of its fields{alone}, got {_got(value)}")


def build_options(cls: type[T], values: Mapping[str, Any], path: str = "") -> T:
    """``cls(**values)``, validated; an unknown name or a bad value is an :class:`OptionError`
    naming the field by its path (``path`` is where ``cls`` sits, ``"align."``)."""
    names = [f.name for f in fields(cls) if "option" in f.metadata or "nested" in f.metadata]
    unknown = [k for k in values if k not in names]
    if unknown:
        raise OptionError(path + str(unknown[0]), f"is not an option; the options there: {', '.join(names)}")
    try:
        return cls(**values)
    except OptionError as e:
        if not path or e.field.startswith(path):
            raise
        raise OptionError(path + e.field, e.reason) from None


def with_fields(options: T, changes: Mapping[str, Any], what: str, elsewhere: Mapping[str, type] = {}) -> T:
    """``options`` with the fields in ``changes`` replaced (validated again); a nested field
    given as a mapping changes those of its fields (``align={"first": 10}``). An unknown name
    is an error that says where it belongs: a field of a nested class (``first`` is
    ``align.first``), of a class passed as its own argument (``elsewhere``: ``{"sync":
    SyncOptions}``), or else the names ``what`` (a function's name) takes."""
    if not changes:
        return options
    cls = type(options)
    names = [o.name for o in option_fields(cls)]
    held = {n.name: n for n in nested_fields(cls)}
    for key in changes:
        if key not in names and key not in held:
            raise SlamevalError(_misplaced(key, what, cls, names, held, elsewhere))
    merged = {k: _merged(k, getattr(options, k), v) if k in held and isinstance(v, Mapping) else v
              for k, v in changes.items()}
    return replace(options, **merged)


def _merged(name: str, current: Any, changes: Mapping[str, Any]) -> Any:
    """The nested value ``current`` with the fields in ``changes`` replaced."""
    return build_options(type(current), {**{f.name: getattr(current, f.name) for f in fields(current)}, **changes},
                         name + ".")


def _misplaced(key: str, what: str, cls: type, names: list[str], held: Mapping[str, NestedField],
               elsewhere: Mapping[str, type]) -> str:
    flat = flat_names(cls)
    path = next(((n.name, key) for n in held.values() if key in {o.name for o in option_fields(n.cls)}),
                flat.get(key))
    if path is not None:
        name, leaf = path
        return (f"{what} has no option {key!r}: it is `{name}.{leaf}`, a field of {held[name].cls.__name__}; "
                f"pass {name}={{{leaf!r}: ...}}")
    for arg, other in elsewhere.items():
        if key in [o.name for o in option_fields(other)]:
            return f"{what} has no option {key!r}: it is a {other.__name__} field; pass {arg}={{{key!r}: ...}}"
    return f"{what} has no option {key!r}; its options: {', '.join([*names, *held])}"


def options_dict(options: object) -> dict[str, Any]:
    """The options as JSON values (tuples as lists, nested options as mappings), in
    declaration order."""
    out: dict[str, Any] = {}
    held = {n.name for n in nested_fields(type(options))}
    for f in fields(options):  # type: ignore[arg-type]
        if "option" in f.metadata:
            out[f.name] = _jsonable(getattr(options, f.name))
        elif f.name in held:
            out[f.name] = options_dict(getattr(options, f.name))
    return out


def _jsonable(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value
