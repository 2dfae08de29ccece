"""Reading numeric text tables (TUM, KITTI, EuRoC CSV) fast, with exact line-located errors.

The fast path hands the whole file to numpy's C parser. When that fails or a value is not
finite, a slow diagnostic pass walks the lines to name the first bad one, so a good file costs
nothing extra and a bad one gets ``FILE:LINE: what is wrong``.
"""

from __future__ import annotations

import io
import os
from dataclasses import dataclass
from typing import NoReturn

import numpy as np

from ..errors import SlamevalError
from ..timestamps import parse_seconds_ns


@dataclass(frozen=True)
class Table:
    """The numeric rows of a text file: ``values`` (N, C) float64 and, when the first column
    is a timestamp, ``stamps_ns`` (N,) int64; ``header`` is the first comment or header line."""

    path: str
    values: np.ndarray
    stamps_ns: np.ndarray | None
    header: str
    delimiter: str | None

    def line_of(self, row: int) -> int:
        """1-based line number in the file of data row ``row``."""
        return _data_line_numbers(self.path)[row]


def read_bytes(path: str) -> bytes:
    """The file's bytes, or a SlamevalError saying why it cannot be read as a text table."""
    if os.path.isdir(path):
        raise SlamevalError("is a directory, not a trajectory file", path)
    try:
        with open(path, "rb") as f:
            data = f.read()
    except FileNotFoundError:
        raise SlamevalError("no such file", path) from None
    except OSError as e:
        raise SlamevalError(f"cannot read: {e.strerror}", path) from None
    if b"\x00" in data[:65536] or _looks_binary(data[:4096]):
        raise SlamevalError("binary data, not a text trajectory file (wrong file or format?)", path)
    return data


def _looks_binary(head: bytes) -> bool:
    try:
        head.decode("utf-8")
    except UnicodeDecodeError as e:
        return e.start < len(head) - 4  # a multi-byte char cut at the end is fine
    return False


def _is_comment_or_blank(line: bytes) -> bool:
    s = line.strip()
    return not s or s.startswith(b"#") or s.startswith(b"%")


def _split(line: bytes, delimiter: str | None) -> list[bytes]:
    if delimiter == ",":
        return [t.strip() for t in line.strip().rstrip(b",").split(b",")]
    return line.split()


def _data_line_numbers(path: str) -> list[int]:
    with open(path, "rb") as f:
        lines = f.read().splitlines()
    out: list[int] = []
    for i, line in enumerate(lines, start=1):
        if _is_comment_or_blank(line) or (not out and _is_header(line)):
            continue
        out.append(i)
    return out


def _is_header(line: bytes) -> bool:
    """A line of column names (``timestamp,x,y,z``): no token of it is a number."""
    for token in line.replace(b",", b" ").split():
        try:
            float(token)
            return False
        except ValueError:
            pass
    return True


def read_table(path: str, columns: tuple[int, ...], stamp_column: bool, what: str) -> Table:
    """Rows of one of the allowed column counts; the first column exact ns when ``stamp_column``.

    ``what`` names the format in error messages (``TUM``, ``KITTI``...).
    """
    data = read_bytes(path)
    head = scan_head(data)
    if head.first_data is None:
        raise SlamevalError(f"no data rows (empty or comments only): not a {what} file", path)
    delimiter = "," if b"," in head.first_data else None
    if len(_split(head.first_data, delimiter)) not in columns:
        _diagnose(path, data, columns, delimiter, what)
    options = dict(comments=("#", "%"), delimiter=delimiter, skiprows=head.skiprows, encoding="utf-8")
    try:
        values = np.loadtxt(io.BytesIO(data), dtype=np.float64, ndmin=2, **options)
    except ValueError:
        _diagnose(path, data, columns, delimiter, what)
    if values.shape[1] not in columns:
        _diagnose(path, data, columns, delimiter, what)
    finite = np.isfinite(values)
    if not finite.all():
        row = int(np.argmin(finite.all(axis=1)))
        raise SlamevalError(
            f"column {int(np.argmin(finite[row])) + 1} is not a finite number (NaN or inf)",
            path,
            _data_line_numbers(path)[row],
        )
    stamps = None
    if stamp_column:
        tokens = np.loadtxt(io.BytesIO(data), dtype="S40", usecols=0, ndmin=1, **options)
        stamps = stamps_from_tokens(np.atleast_1d(tokens), path)
    return Table(path, values, stamps, head.header, delimiter)


def stamps_from_tokens(tokens: np.ndarray, path: str) -> np.ndarray:
    """Timestamp tokens -> int64 ns: integer nanoseconds (EuRoC) or decimal seconds."""
    integral = np.char.isdigit(np.char.lstrip(tokens, b"-"))
    if integral.all() and tokens.size and len(tokens[0].lstrip(b"-")) >= 13:
        return tokens.astype(np.int64)
    ns, ok = parse_seconds_ns(tokens)
    if not ok.all():
        row = int(np.argmin(ok))
        line = _data_line_numbers(path)[row]
        raise SlamevalError(f"timestamp {tokens[row].decode(errors='replace')!r} is not a number", path, line)
    return ns


@dataclass(frozen=True)
class Head:
    """The start of a text file: its first comment or column-name line, the first data line,
    and how many raw lines precede the data when a column-name line must be skipped."""

    header: str
    first_data: bytes | None
    skiprows: int


def scan_head(data: bytes) -> Head:
    header = None
    for i, line in enumerate(_lines(data)):
        if _is_comment_or_blank(line):
            if header is None and line.strip():
                header = line
            continue
        if _is_header(line):
            return Head(_text(header or line), _next_data_line(data, i + 1), i + 1)
        return Head(_text(header), line, 0)
    return Head(_text(header), None, 0)


def _text(line: bytes | None) -> str:
    return "" if line is None else line.decode("utf-8", "replace").strip()


def _next_data_line(data: bytes, start: int) -> bytes | None:
    for i, line in enumerate(_lines(data)):
        if i >= start and not _is_comment_or_blank(line):
            return line
    return None


def _lines(data: bytes):
    """Lines of ``data`` lazily, without splitting the whole file."""
    start = 0
    while start < len(data):
        end = data.find(b"\n", start)
        end = len(data) if end < 0 else end
        yield data[start:end].rstrip(b"\r")
        start = end + 1


def _diagnose(
    path: str, data: bytes, columns: tuple[int, ...], delimiter: str | None, what: str
) -> NoReturn:
    """Walk the lines and raise for the first malformed one."""
    expected = " or ".join(str(c) for c in columns)
    ncols_first = None
    for i, line in enumerate(data.splitlines(), start=1):
        if _is_comment_or_blank(line) or (ncols_first is None and _is_header(line)):
            continue
        tokens = _split(line, delimiter)
        if len(tokens) not in columns or (ncols_first is not None and len(tokens) != ncols_first):
            raise SlamevalError(
                f"{len(tokens)} columns, a {what} row has {expected}"
                + (f" (earlier rows have {ncols_first})" if ncols_first and ncols_first != len(tokens) else "")
                + "; check the format (--ref-format / --est-format)",
                path,
                i,
            )
        ncols_first = ncols_first or len(tokens)
        for j, tok in enumerate(tokens, start=1):
            try:
                float(tok)
            except ValueError:
                shown = tok.decode("utf-8", "replace")[:40]
                raise SlamevalError(f"column {j}: {shown!r} is not a number", path, i) from None
    raise SlamevalError(f"cannot parse as a {what} file", path)
