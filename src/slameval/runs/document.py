"""Reading a YAML or TOML config with the line of each key, and reporting every problem found
in it at once (:class:`ConfigErrors`, one line each with the file and line)."""

from __future__ import annotations

import os
import re
import sys
from typing import Any

from slameval.core.errors import SlamevalError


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
    """Parse a YAML (.yaml, .yml) or TOML (.toml) config, keeping YAML line numbers."""
    try:
        with open(path, "rb") as f:
            raw = f.read()
    except FileNotFoundError:
        raise SlamevalError("config file not found", path) from None
    except OSError as e:
        raise SlamevalError(f"cannot read the config: {e.strerror}", path) from None
    ext = os.path.splitext(path)[1].lower()
    if ext == ".toml":
        return _read_toml(raw, path)
    if ext not in (".yaml", ".yml"):
        text = raw.decode("utf-8", "replace").lstrip()
        if text.startswith("[") and "=" in text.splitlines()[0] + text:
            try:
                return _read_toml(raw, path)
            except SlamevalError:
                pass
    return _read_yaml(raw, path)


def _read_toml(raw: bytes, path: str) -> Doc:
    if sys.version_info >= (3, 11):
        import tomllib
    else:
        try:
            import tomli as tomllib
        except ModuleNotFoundError:
            raise SlamevalError("reading TOML on Python 3.10 needs tomli: pip install 'slameval[runs]'", path) from None
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise SlamevalError("the config is not UTF-8 text", path) from None
    except tomllib.TOMLDecodeError as e:
        m = re.search(r"\(at line (\d+), column \d+\)", str(e))
        msg = re.sub(r"\s*\(at line \d+, column \d+\)", "", str(e))
        raise SlamevalError(f"invalid TOML: {msg}", path, int(m.group(1)) if m else None) from None
    return Doc(data, path)


def _read_yaml(raw: bytes, path: str) -> Doc:
    try:
        import yaml
    except ModuleNotFoundError:
        raise SlamevalError("reading YAML configs needs PyYAML: pip install 'slameval[runs]'", path) from None
    try:
        text = raw.decode("utf-8")
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except UnicodeDecodeError:
        raise SlamevalError("the config is not UTF-8 text", path) from None
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        problem = getattr(e, "problem", None) or str(e).splitlines()[0]
        raise SlamevalError(f"invalid YAML: {problem}", path, mark.line + 1 if mark else None) from None
    if node is None:
        return Doc({}, path)
    lines: dict = {}
    doc = Doc(None, path, lines)
    loader = yaml.SafeLoader("")
    doc.data = _construct(node, (), lines, loader, doc)  # duplicate keys: in doc.errors, reported with the rest
    return doc


def _construct(node: Any, keypath: tuple, lines: dict, loader: Any, doc: Doc) -> Any:
    import yaml

    if isinstance(node, yaml.MappingNode):
        out: dict[Any, Any] = {}
        for k, v in node.value:
            key = loader.construct_object(k, deep=True) if isinstance(k, yaml.ScalarNode) else str(k.value)
            key = key if isinstance(key, (str, int, float, bool)) else str(key)
            kp = keypath + (str(key),)
            lines[kp] = k.start_mark.line + 1
            if key in out:
                doc.error(kp, f"duplicate key {key!r}")
            out[key] = _construct(v, kp, lines, loader, doc)
        return out
    if isinstance(node, yaml.SequenceNode):
        items: list[Any] = []
        for i, item in enumerate(node.value):
            lines[keypath + (i,)] = item.start_mark.line + 1
            items.append(_construct(item, keypath + (i,), lines, loader, doc))
        return items
    return loader.construct_object(node, deep=True)
