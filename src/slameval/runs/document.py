"""Reading a YAML or TOML config with the line of each key, and reporting every problem found
in it at once (:class:`ConfigErrors`, one line each with the file and line).

A config is read from a stranger's hands as safely as a trajectory: before anything is built
from it, nesting deeper than :data:`MAX_DEPTH` levels, numbers of more than
:data:`MAX_DIGITS` digits and YAML aliases that would expand the document by more than
:data:`MAX_ALIAS_VALUES` values (a "billion laughs") are refused, with the line; once read,
every value is checked: no NaN or infinity, no control character (but tab and newline) and no
lone surrogate in a string, anywhere (with the key, and the line in YAML)."""

from __future__ import annotations

import math
import os
import re
import sys
from typing import Any

from slameval.core.errors import SlamevalError
from slameval.formats.text.source import read_document
from slameval.process_state import STATE

MAX_DEPTH = 64
"""Deepest nesting of mappings and lists a config may have (a real one has 4 or 5 levels)."""
MAX_DIGITS = 30
"""Most digits a number of a config may have (no option needs more than 20)."""
MAX_ALIAS_VALUES = 100_000
"""Most values YAML aliases (``*name``) may add to a config by repeating what an anchor names."""

# C0 and C1 control characters but tab, newline and carriage return; lone surrogates
_BAD_CHAR_RE = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\x7f-\x9f\ud800-\udfff]")


class ConfigErrors(SlamevalError):
    """Several configuration errors at once; ``str()`` gives one per line, each after the
    first led by ``slameval: error:`` as the command line prints the first."""

    def __init__(self, errors: list[SlamevalError]):
        errors = sorted(errors, key=lambda e: (e.path != errors[0].path, e.line is None, e.line or 0))
        super().__init__(errors[0].message, errors[0].path, errors[0].line)
        self.errors = errors

    def __str__(self) -> str:
        return "\nslameval: error: ".join(SlamevalError.__str__(e) for e in self.errors)


class Doc:
    """A parsed config: plain ``data`` and where each key path was written."""

    def __init__(self, data, path: str, lines: dict | None = None):
        self.data = data
        self.path = path
        self.lines = lines if lines is not None else {}
        self.errors: list[SlamevalError] = []

    def line(self, keypath: tuple) -> int | None:
        kp = tuple(keypath)
        while kp:
            if kp in self.lines:
                return self.lines[kp]
            kp = kp[:-1]
        return None

    def error(self, keypath: tuple, message: str) -> None:
        where = dotted(keypath)
        self.errors.append(SlamevalError(f"{where}: {message}" if where else message, self.path, self.line(keypath)))


def dotted(keypath: tuple) -> str:
    out = ""
    for k in keypath:
        out += f"[{k}]" if isinstance(k, int) else (("." if out else "") + str(k))
    return out


def read_doc(path: str) -> Doc:
    """Parse a YAML (.yaml, .yml) or TOML (.toml) config, keeping YAML line numbers. What makes
    the document unusable (syntax, nesting, sizes, NaN, ...) raises at once; duplicate YAML
    keys are in ``Doc.errors``, reported with the rest of the validation."""
    try:
        raw = read_document(path, "a benchmark config")
    except FileNotFoundError:
        raise SlamevalError("config file not found", path) from None
    except OSError as e:
        raise SlamevalError(f"cannot read the config: {e.strerror}", path) from None
    ext = os.path.splitext(path)[1].lower()
    if ext == ".toml":
        doc = _read_toml(raw, path)
    elif ext not in (".yaml", ".yml") and _looks_like_toml(raw):
        try:
            doc = _read_toml(raw, path)
        except SlamevalError:
            doc = _read_yaml(raw, path)
    else:
        doc = _read_yaml(raw, path)
    n_before = len(doc.errors)
    check_values(doc)
    if len(doc.errors) > n_before:
        raise ConfigErrors(doc.errors)
    return doc


def _looks_like_toml(raw: bytes) -> bool:
    text = raw.decode("utf-8", "replace").lstrip()
    return text.startswith("[") and "=" in text.splitlines()[0] + text


def check_values(doc: Doc) -> None:
    """Every value of ``doc.data`` checked, without recursion: nesting at most
    :data:`MAX_DEPTH` deep, numbers finite and of at most :data:`MAX_DIGITS` digits, strings
    (keys too) without control characters but tab and newline. Problems go to ``doc.errors``."""
    stack: list[tuple[Any, tuple]] = [(doc.data, ())]
    limit = 10 ** MAX_DIGITS
    too_deep = False
    while stack:
        value, kp = stack.pop()
        if len(kp) >= MAX_DEPTH:
            if not too_deep:
                doc.errors.append(SlamevalError(f"{dotted(kp[:3])}...: nested deeper than {MAX_DEPTH} levels",
                                                doc.path, doc.line(kp)))
            too_deep = True
            continue
        if isinstance(value, (dict, list)):
            items = value.items() if isinstance(value, dict) else enumerate(value)
            for k, v in reversed(list(items)):
                if isinstance(k, str) and _BAD_CHAR_RE.search(k):
                    doc.error(kp + (k,), f"the key {_shown(k)} {_bad_char(k)}")
                stack.append((v, kp + (k if isinstance(k, int) and isinstance(value, list) else str(k),)))
        elif isinstance(value, bool):
            continue
        elif isinstance(value, float) and not math.isfinite(value):
            doc.error(kp, f"must be a finite number, got {value}")
        elif isinstance(value, int) and not -limit < value < limit:
            doc.error(kp, f"a number of more than {MAX_DIGITS} digits")
        elif isinstance(value, str) and _BAD_CHAR_RE.search(value):
            doc.error(kp, f"the text {_shown(value)} {_bad_char(value)}")


def _bad_char(s: str) -> str:
    m = _BAD_CHAR_RE.search(s)
    assert m is not None
    c = ord(m.group())
    what = "a lone surrogate" if 0xD800 <= c <= 0xDFFF else "a control character"
    return f"holds {what} (U+{c:04X}); of the control characters only tab and line breaks are allowed"


def _shown(s: str, n: int = 40) -> str:
    """``s`` quoted, escapes for what is not printable ASCII, cut after ``n`` characters."""
    return ascii(s[:n] + ("..." if len(s) > n else ""))


# --------------------------------------------------------------------------------------
# TOML


def _utf8(raw: bytes, path: str) -> str:
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        raise SlamevalError("the config is not UTF-8 text", path) from None


def _read_toml(raw: bytes, path: str) -> Doc:
    if sys.version_info >= (3, 11):
        import tomllib
    else:
        try:
            import tomli as tomllib
        except ModuleNotFoundError:
            raise SlamevalError("reading TOML on Python 3.10 needs tomli: pip install 'slameval[runs]'", path) from None
    text = _utf8(raw, path)
    _scan_toml(text, path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        m = re.search(r"\(at line (\d+), column \d+\)", str(e))
        msg = re.sub(r"\s*\(at line \d+, column \d+\)", "", str(e))
        raise SlamevalError(f"invalid TOML: {msg}", path, int(m.group(1)) if m else None) from None
    except RecursionError:  # _scan_toml should have said where
        raise SlamevalError(f"invalid TOML: nested deeper than {MAX_DEPTH} levels", path) from None
    except ValueError as e:  # a number tomllib cannot convert
        raise SlamevalError(f"invalid TOML: {e}", path) from None
    return Doc(data, path)


# strings and comments of TOML: what the scan below must not look into
_TOML_SKIP_RE = re.compile(
    r'"""(?:\\.|[^\\])*?"""'  # multi-line basic string
    r"|'''.*?'''"  # multi-line literal string
    r'|"(?:\\.|[^"\\\n])*"'  # basic string
    r"|'[^'\n]*'"  # literal string
    r"|#[^\n]*",  # comment
    re.S,
)
_TOML_CODE_RE = re.compile(r"[\[{]|[\]}]|\n|[0-9A-Za-z_+\-.:]+")


def _scan_toml(text: str, path: str) -> None:
    """Refuse, before parsing (the parser recurses, converts any number and slows down on long
    dotted keys), arrays and inline tables nested deeper than :data:`MAX_DEPTH`, keys of more
    parts and numbers of more than :data:`MAX_DIGITS` digits, with the line."""
    line = 1
    depth = 0
    pos = 0
    dots = [0]  # of the keys of the current line
    for m in _TOML_SKIP_RE.finditer(text):
        line, depth = _scan_code(text[pos:m.start()], line, depth, path, dots)
        line += m.group().count("\n")
        pos = m.end()
    _scan_code(text[pos:], line, depth, path, dots)


def _scan_code(code: str, line: int, depth: int, path: str, dots: list[int]) -> tuple[int, int]:
    for m in _TOML_CODE_RE.finditer(code):
        t = m.group()
        if t == "\n":
            line += 1
            dots[0] = 0
        elif t in "[{":
            depth += 1
            if depth > MAX_DEPTH:
                raise SlamevalError(f"invalid TOML: nested deeper than {MAX_DEPTH} levels", path, line)
        elif t in "]}":
            depth = max(depth - 1, 0)
        elif t[0] in "0123456789+-":
            if _digits(t) > MAX_DIGITS:
                raise SlamevalError(f"invalid TOML: a number of more than {MAX_DIGITS} digits", path, line)
        else:  # a key, maybe dotted
            dots[0] += t.count(".")
            if dots[0] >= MAX_DEPTH:
                raise SlamevalError(f"invalid TOML: a key of more than {MAX_DEPTH} parts", path, line)
    return line, depth


def _digits(number: str) -> int:
    """How many digits the number literal ``number`` has (hexadecimal ones included)."""
    body = number.lower()
    if body.lstrip("+-")[:2] in ("0x", "0o", "0b"):
        return sum(c in "0123456789abcdef" for c in body.lstrip("+-")[2:])
    return sum(c.isdigit() for c in body)


# --------------------------------------------------------------------------------------
# YAML


def _read_yaml(raw: bytes, path: str) -> Doc:
    try:
        import yaml
    except ModuleNotFoundError:
        raise SlamevalError("reading YAML configs needs PyYAML: pip install 'slameval[runs]'", path) from None
    text = _utf8(raw, path)
    loader = _loader_class()(text, path)
    try:
        node = loader.get_single_node()
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        problem = getattr(e, "problem", None) or str(e).splitlines()[0]
        raise SlamevalError(f"invalid YAML: {problem}", path, mark.line + 1 if mark else None) from None
    finally:
        loader.dispose()
    if node is None:
        return Doc({}, path)
    lines: dict = {}
    doc = Doc(None, path, lines)
    doc.data = _construct(node, (), lines, yaml.SafeLoader(""), doc)
    # duplicate keys: in doc.errors, reported with the rest; values that could not be built: now
    if any(isinstance(e, _Unreadable) for e in doc.errors):
        raise ConfigErrors(doc.errors)
    return doc


class _Unreadable(SlamevalError):
    """A YAML value that could not be built (an unknown tag, a bad date, a huge number)."""


def _loader_class() -> type:
    """A SafeLoader whose composer bounds the nesting (:data:`MAX_DEPTH`) and what aliases add
    (:data:`MAX_ALIAS_VALUES`, recursive aliases refused) as it composes the node graph, so a
    bomb is refused before anything is expanded. Made once, at the first YAML config (kept in
    ``STATE.yaml_loader``)."""
    if STATE.yaml_loader is not None:
        return STATE.yaml_loader
    import yaml

    class BoundedLoader(yaml.SafeLoader):
        def __init__(self, stream: str, path: str):
            super().__init__(stream)
            self.path = path
            self.depth = 0
            self.added = 0  # values the aliases add
            self.shape: dict[int, tuple[int, int]] = {}  # id(node) -> (values, levels)

        def refuse(self, message: str, mark: Any) -> None:
            raise SlamevalError(message, self.path, mark.line + 1 if mark is not None else None)

        def compose_node(self, parent: Any, index: Any) -> Any:
            if self.check_event(yaml.AliasEvent):
                event = self.peek_event()
                target = self.anchors.get(event.anchor)
                if target is not None:
                    if id(target) not in self.shape:
                        self.refuse(f"the alias *{event.anchor} is inside its own anchor (a recursive alias)",
                                    event.start_mark)
                    size, levels = self.shape[id(target)]
                    if self.depth + levels > MAX_DEPTH:
                        self.refuse(f"nested deeper than {MAX_DEPTH} levels (through the alias *{event.anchor})",
                                    event.start_mark)
                    self.added += size
                    if self.added > MAX_ALIAS_VALUES:
                        self.refuse(f"the aliases expand the config by more than {MAX_ALIAS_VALUES} values "
                                    f"(at *{event.anchor}); write the values out or share less", event.start_mark)
                return super().compose_node(parent, index)
            event = self.peek_event()
            self.depth += 1
            if self.depth > MAX_DEPTH:
                self.refuse(f"nested deeper than {MAX_DEPTH} levels", event.start_mark)
            node = super().compose_node(parent, index)
            self.depth -= 1
            if isinstance(node, yaml.MappingNode):
                children = [n for pair in node.value for n in pair]
            elif isinstance(node, yaml.SequenceNode):
                children = node.value
            else:
                children = []
            shapes = [self.shape[id(c)] for c in children]
            self.shape[id(node)] = (1 + sum(s for s, _ in shapes), 1 + max((lv for _, lv in shapes), default=0))
            return node

    STATE.yaml_loader = BoundedLoader
    return BoundedLoader


_NUMBER_TAGS = ("tag:yaml.org,2002:int", "tag:yaml.org,2002:float")
_MERGE_TAG = "tag:yaml.org,2002:merge"


def _construct(node: Any, keypath: tuple, lines: dict, loader: Any, doc: Doc) -> Any:
    import yaml

    if isinstance(node, yaml.MappingNode):
        out: dict[Any, Any] = {}
        own = sum(1 for k, _ in node.value if k.tag != _MERGE_TAG)
        try:
            loader.flatten_mapping(node)  # <<: *defaults
        except yaml.YAMLError as e:
            mark = getattr(e, "problem_mark", None)
            doc.errors.append(_Unreadable(f"{dotted(keypath) or 'the config'}: {getattr(e, 'problem', e)}",
                                          doc.path, mark.line + 1 if mark else None))
            return out
        merged = len(node.value) - own  # the pairs <<: brought come first; the mapping's own ones win
        seen = set()
        for i, (k, v) in enumerate(node.value):
            if isinstance(k, yaml.ScalarNode):
                key = _scalar(k, keypath, loader, doc, k.start_mark.line + 1)
            else:
                key = f"<a {'mapping' if isinstance(k, yaml.MappingNode) else 'list'} as a key>"
            key = key if isinstance(key, (str, int, float, bool)) else str(key)
            kp = keypath + (str(key),)
            if i >= merged or kp not in lines:
                lines[kp] = k.start_mark.line + 1
            if i >= merged:
                if key in seen:
                    doc.error(kp, f"duplicate key {key!r}")
                seen.add(key)
            out[key] = _construct(v, kp, lines, loader, doc)
        return out
    if isinstance(node, yaml.SequenceNode):
        items: list[Any] = []
        for i, item in enumerate(node.value):
            lines[keypath + (i,)] = item.start_mark.line + 1
            items.append(_construct(item, keypath + (i,), lines, loader, doc))
        return items
    return _scalar(node, keypath, loader, doc, node.start_mark.line + 1)


def _scalar(node: Any, keypath: tuple, loader: Any, doc: Doc, line: int) -> Any:
    """The value of the scalar ``node``; None when it cannot be built (the error is in ``doc``)."""
    import yaml

    where = dotted(keypath)
    lead = f"{where}: " if where else ""
    if node.tag in _NUMBER_TAGS and _digits(node.value) > MAX_DIGITS:
        doc.errors.append(_Unreadable(f"{lead}a number of more than {MAX_DIGITS} digits", doc.path, line))
        return None
    try:
        return loader.construct_object(node, deep=True)
    except yaml.YAMLError as e:
        problem = getattr(e, "problem", None) or str(e).splitlines()[0]
    except (ValueError, OverflowError) as e:
        problem = str(e)
    if problem.startswith("could not determine a constructor for the tag"):
        problem = f"unknown tag {node.tag}"
    doc.errors.append(_Unreadable(f"{lead}cannot read {_shown(node.value)}: {problem}", doc.path, line))
    return None
