"""The number cells of the report pages and the JSON they show: a number's display text (6
significant digits) and exact value, the ``<td>`` that carries both with its JSON path
(``data-path``, ``data-value``), and the ``--json`` object made plain (numpy values as Python
ones, non-finite floats as None) and flattened to (path, value)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from slameval.output.markup import esc

CURVE_POINTS = 5_000  # per estimate and line of a curve panel (error components, trajectory page)

MAX_LIST_NUMBERS = 64  # longer number lists of the JSON are not spread over the numbers table


def num_text(v: Any) -> str:
    """Display text of a number: 6 significant digits (ints whole)."""
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v)).lower()
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if v is None:
        return "—"
    f = float(v)
    if not math.isfinite(f):
        return str(f)
    return f"{f:.6g}"


def _exact_text(v: Any) -> str:
    if isinstance(v, (int, np.integer)) and not isinstance(v, bool):
        return str(int(v))
    return repr(float(v))


def cell(value: Any, path: str | None = None, cls: str = "num") -> str:
    if value is None:
        return '<td class="none">—</td>'
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        return f"<td>{esc(value)}</td>"
    attrs = f' class="{cls}"'
    if path is not None:
        attrs += f' data-path="{esc(path)}" data-value="{esc(_exact_text(value))}" title="{esc(_exact_text(value))}"'
    return f"<td{attrs}>{esc(num_text(value))}</td>"


def result_prefix(i: int, n: int) -> str:
    return f"results[{i}]." if n > 1 else ""


def to_jsonable(o: Any) -> Any:
    if isinstance(o, dict):
        return {str(k): to_jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [to_jsonable(v) for v in o]
    if isinstance(o, np.ndarray):
        return to_jsonable(o.tolist())
    if isinstance(o, np.generic):
        return to_jsonable(o.item())
    if isinstance(o, float) and not math.isfinite(o):
        return None
    return o


def flatten_json(o: Any, path: str = "") -> list[tuple[str, object]]:
    """(JSON path, number) for every number of ``o``; long lists of numbers stay whole."""
    out: list[tuple[str, object]] = []
    if isinstance(o, dict):
        for k, v in o.items():
            out += flatten_json(v, f"{path}.{k}" if path else str(k))
    elif isinstance(o, list):
        if len(o) > MAX_LIST_NUMBERS and all(isinstance(x, (int, float)) for x in o):
            out.append((path, f"[{len(o)} numbers]"))
        else:
            for i, v in enumerate(o):
                out += flatten_json(v, f"{path}[{i}]")
    elif isinstance(o, bool) or o is None or isinstance(o, str):
        out.append((path, o))
    elif isinstance(o, (int, float)):
        out.append((path, o))
    return out
