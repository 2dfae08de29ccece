"""Estimate path patterns: ``{sequence}``, ``{algorithm}`` and ``{trial}`` placeholders
(format specs allowed) substituted, globbed, and each match's trial id read back."""

from __future__ import annotations

import glob
import os
import re

PLACEHOLDERS = ("sequence", "algorithm", "trial")
PLACEHOLDER_RE = re.compile(r"\{([^{}:]*)(?::([^{}]*))?\}")


def substitute(pattern: str, values: dict, glob_escape: bool = True) -> str:
    """``pattern`` with {sequence}/{algorithm}/{trial} (format specs allowed) replaced; a
    value None leaves a ``*`` (glob)."""

    def repl(m):
        v = values.get(m.group(1))
        if v is None:
            return "*"
        spec = m.group(2) or ""
        try:
            text = format(v, spec)
        except (ValueError, TypeError):
            text = str(v)
        return glob.escape(text) if glob_escape else text

    return PLACEHOLDER_RE.sub(repl, pattern)


def _trial_regex(pattern: str, values: dict) -> re.Pattern:
    """A regex matching files of ``pattern`` with a named group for the {trial} text."""
    out, pos, named = "", 0, False
    for m in PLACEHOLDER_RE.finditer(pattern):
        out += _glob_to_regex(pattern[pos:m.start()])
        if m.group(1) == "trial":
            out += "(?P=trial)" if named else "(?P<trial>[^/]*?)"
            named = True
        else:
            out += re.escape(str(values[m.group(1)]))
        pos = m.end()
    out += _glob_to_regex(pattern[pos:])
    return re.compile(out + r"\Z")


def _glob_to_regex(text: str) -> str:
    out = ""
    i = 0
    while i < len(text):
        c = text[i]
        if c == "*":
            out += "[^/]*"
        elif c == "?":
            out += "[^/]"
        elif c == "[":
            j = text.find("]", i + 1)
            if j < 0:
                out += re.escape(c)
            else:
                out += "[" + text[i + 1:j].replace("\\", "\\\\") + "]"
                i = j
        else:
            out += re.escape(c)
        i += 1
    return out


def natural_key(s: str):
    return [(0, int(t), "") if t.isdigit() else (1, 0, t) for t in re.split(r"(\d+)", s) if t]


def find_trials(estimate: str, values: dict) -> tuple[list[tuple[str, str]], str]:
    """[(trial id, path)] of the estimate pattern ``estimate`` with the sequence and algorithm
    ``values``, found by glob, and the glob used."""
    pat = substitute(estimate, {**values, "trial": None})
    matches = sorted(p for p in glob.glob(pat) if os.path.isfile(p) or os.path.isdir(p))
    if "{trial" in estimate:
        rx = _trial_regex(os.path.normpath(estimate), values)
        found = []
        for p in matches:
            m = rx.match(os.path.normpath(p))
            found.append((m.group("trial") if m else os.path.basename(p), p))
    elif len(matches) == 1 and not glob.has_magic(substitute(estimate, values)):
        found = [("0", matches[0])]
    else:
        stems = [os.path.splitext(os.path.basename(p))[0] for p in matches]
        if len(set(stems)) == len(stems):
            found = list(zip(stems, matches))
        else:
            common = os.path.commonpath(matches) if matches else ""
            found = [(os.path.relpath(p, common), p) for p in matches]
    found.sort(key=lambda tp: natural_key(tp[0]))
    return found, pat
