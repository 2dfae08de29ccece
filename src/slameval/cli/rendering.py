"""The text the metric commands print: headings, labels, the alignment and coverage lines,
warnings and the statistics table."""

from __future__ import annotations

from typing import Any

import numpy as np

from slameval.core.alignment import Alignment
from slameval.formats import default_label
from slameval.output.markup import plain_text


def row_label(info: dict, suffix: str = "") -> str:
    """An estimate's name in a text table: its ``label`` (the path without one), then
    ``suffix`` (rpe's ``delta 100 m`` when several deltas were asked for); as
    :func:`~slameval.output.markup.plain_text`."""
    label = str(info.get("label", info["path"]))
    return plain_text(f"{label} {suffix}" if suffix else label)


def estimate_heading(info: dict, suffix: str = "") -> str:
    """The start of an estimate's line in a text output: where it was read (``PATH`` or
    ``PATH:TOPIC``), after its label when --label named it, then ``suffix``; as
    :func:`~slameval.output.markup.plain_text`."""
    source = f"{info['path']}:{info['topic']}" if info.get("topic") else str(info["path"])
    label = info.get("label")
    named = source if label is None or label in (source, default_label(info)) else f"{label} ({source})"
    return plain_text(f"{named} {suffix}" if suffix else named)


def describe_alignment(a: Alignment) -> str:
    """One line: the alignment's method, how many poses it used, R, t and s."""
    if a.method == "none":
        return "alignment: none (poses compared as given)"
    r = np.array2string(a.rotation, precision=6, suppress_small=True, separator=" ").replace("\n", "")
    t = np.array2string(a.translation, precision=6, suppress_small=True, separator=" ")
    return f"alignment: {a.method} ({a.title}) from {a.n_used} poses: R {r}  t {t} m  s {a.scale:.9g}"


def describe_coverage(res: Any) -> str:
    """``; coverage 94.1 % of the reference's time, 2 gaps`` for a result with a coverage."""
    c = getattr(res, "coverage", None)
    if c is None or c.percent is None:
        return ""
    gaps = len(c.gaps)
    return f"; coverage {c.percent:.1f} % of the reference's time, {gaps} gap{'' if gaps == 1 else 's'}"


def warning_lines(res: Any) -> list[str]:
    """An indented ``warning: ...`` line per warning of ``res``."""
    return [f"  warning: {plain_text(w.message)}" for w in getattr(res, "warnings", ())]


def stats_table(rows: list[tuple[str, dict]], unit: str) -> str:
    """Rows of (label, stats dict) as an aligned text table."""
    keys = ("rmse", "mean", "median", "std", "min", "max")
    label_w = max([len("estimate")] + [len(r[0]) for r in rows])
    head = f"{'estimate':<{label_w}}  " + "  ".join(f"{k:>10}" for k in keys) + f"  {'n':>7}"
    lines = [head]
    for label, st in rows:
        lines.append(
            f"{label:<{label_w}}  " + "  ".join(f"{st[k]:>10.6g}" for k in keys) + f"  {st['n']:>7d}"
        )
    return "\n".join(lines) + f"\n(values in {unit})"


def ordinal(n: int) -> str:
    """``n`` as an ordinal: 1st, 2nd, 3rd, 4th, 11th, 12th, 13th, 21st..."""
    suffix = "th" if 10 <= n % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(n % 10, "th")
    return f"{n}{suffix}"


def time_offset_line(res: Any) -> str | None:
    """The line of a result's estimated time offset (ape, rpe), None without one."""
    t = res.time_offset
    if t is None:
        return None
    joint = res.extrinsic is not None and res.extrinsic.offset_s is not None
    how = ("added to the estimate's stamps" if t.applied else "refined jointly with the extrinsic (below)" if joint
           else "not applied (see the warning)")
    return f"time offset: estimated {t.estimated_s:+.5f} s (95 % {t.ci95_s[0]:+.5f} .. {t.ci95_s[1]:+.5f}), {how}"
