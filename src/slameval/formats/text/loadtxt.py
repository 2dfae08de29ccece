"""The reference reader of numeric text tables: ``np.loadtxt`` on the whole file, the stamps by
parse_seconds_ns, and for a bad file a line-by-line diagnosis that names the first bad line
(``FILE:LINE: what is wrong``). The faster readers decline to it, and hand it every error."""

from __future__ import annotations

import io
from typing import Any, NoReturn

import numpy as np

from slameval.core.errors import SlamevalError
from slameval.core.timestamps import parse_seconds_ns
from slameval.formats.text.scan import (
    NS_DIGITS,
    Parsed,
    data_line_numbers,
    is_comment_or_blank,
    is_number,
    read_bytes,
    scan_head,
    split,
    without_comment,
)


def read_table_loadtxt(
    path: str, columns: tuple[int, ...], stamp_column: bool, what: str, ns_digits: int = NS_DIGITS
) -> Parsed:
    data = read_bytes(path)
    if b"\r" in data and data.count(b"\r") != data.count(b"\r\n"):
        # a lone CR ends a line (old Mac files; splitlines numbers the lines so), which loadtxt
        # refuses as "an embedded newline": as LF, the lines and their numbers stay the same
        data = data.replace(b"\r\n", b"\n").replace(b"\r", b"\n")
    head = scan_head(data)
    if head.first_data is None:
        raise SlamevalError(f"no data rows (empty or comments only): not a {what} file", path)
    delimiter = "," if b"," in head.first_data else None
    if len(split(head.first_data, delimiter)) not in columns:
        _diagnose(path, data, columns, delimiter, what, head.skiprows)
    options: dict[str, Any] = dict(comments=("#", "%"), delimiter=delimiter, skiprows=head.skiprows, encoding="utf-8")
    try:
        values = np.loadtxt(io.BytesIO(data), dtype=np.float64, ndmin=2, **options)
    except ValueError:
        _diagnose(path, data, columns, delimiter, what, head.skiprows)
    if values.shape[1] not in columns:
        _diagnose(path, data, columns, delimiter, what, head.skiprows)
    finite = np.isfinite(values)
    if not finite.all():
        row = int(np.argmin(finite.all(axis=1)))
        raise SlamevalError(
            f"column {int(np.argmin(finite[row])) + 1} is not a finite number (NaN or inf)",
            path,
            data_line_numbers(path)[row],
        )
    stamps = None
    if stamp_column:
        try:
            tokens = np.loadtxt(io.BytesIO(data), dtype="S40", usecols=0, ndmin=1, **options)
        except ValueError:  # a stamp float() reads but bytes cannot hold (U+2028 before it): said at its line
            _diagnose(path, data, columns, delimiter, what, head.skiprows)
        stamps = stamps_from_tokens(np.atleast_1d(tokens), path, ns_digits)
    return Parsed(path, values, stamps, head.header, delimiter)


def stamps_from_tokens(tokens: np.ndarray, path: str, ns_digits: int = NS_DIGITS) -> np.ndarray:
    """Timestamp tokens -> int64 ns: integer nanoseconds (EuRoC) or decimal seconds."""
    integral = np.char.isdigit(np.char.lstrip(tokens, b"-"))
    if integral.all() and tokens.size and len(tokens[0].lstrip(b"-")) >= ns_digits:
        try:
            return tokens.astype(np.int64)
        except OverflowError:
            limit = np.iinfo(np.int64)
            row = next(i for i, t in enumerate(tokens.tolist()) if not limit.min <= int(t) <= limit.max)
            line = data_line_numbers(path)[row]
            raise SlamevalError(f"timestamp {tokens[row].decode(errors='replace')!r} is beyond int64 "
                                "nanoseconds (+-9.2e18 ns, the year 2262)", path, line) from None
    ns, ok = parse_seconds_ns(tokens)
    if not ok.all():
        row = int(np.argmin(ok))
        line = data_line_numbers(path)[row]
        raise SlamevalError(f"timestamp {tokens[row].decode(errors='replace')!r} is not a number of seconds "
                            "within +-9.2e9 s (int64 nanoseconds)", path, line)
    return ns


def _diagnose(path: str, data: bytes, columns: tuple[int, ...], delimiter: str | None, what: str,
              skiprows: int) -> NoReturn:
    """Walk the lines as loadtxt does (``skiprows`` first: comments and the column-name line)
    and raise for the first malformed one."""
    expected = " or ".join(str(c) for c in columns)
    ncols_first = None
    for i, line in enumerate(data.splitlines(), start=1):
        if i <= skiprows:
            continue
        if is_comment_or_blank(line):
            if delimiter == "," and line[:1].isspace():  # loadtxt strips no blanks around a delimiter
                raise SlamevalError("blanks alone on a line (or before a comment): in a comma-separated file "
                                    "that is a row of one empty field; remove them", path, i)
            continue
        line = without_comment(line)
        tokens = split(line, delimiter)
        if delimiter == ",":
            fields = [t.strip() for t in line.strip().split(b",")]
            if b"" in fields:  # split() drops trailing commas; loadtxt reads an empty field there
                j = fields.index(b"")
                why = "a comma at the end of the line" if j == len(fields) - 1 else "two commas in a row"
                raise SlamevalError(f"column {j + 1} is empty ({why}): a {what} row has {expected} numbers", path, i)
        if len(tokens) not in columns or (ncols_first is not None and len(tokens) != ncols_first):
            raise SlamevalError(
                f"{len(tokens)} columns, a {what} row has {expected}"
                + (f" (earlier rows have {ncols_first})" if ncols_first and ncols_first != len(tokens) else "")
                + "; check the format (`format`)",
                path,
                i,
            )
        ncols_first = ncols_first or len(tokens)
        for j, tok in enumerate(tokens, start=1):
            if not is_number(tok):
                shown = tok.decode("utf-8", "replace")[:40]
                raise SlamevalError(f"column {j}: {shown!r} is not a number", path, i)
    raise SlamevalError(f"cannot parse as a {what} file", path)
