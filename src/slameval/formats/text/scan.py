"""The shared scanner of numeric text tables: the head of a file (its header and first data
line), where the data starts, binary detection, field splitting, and the Table every reader
gives. What the loadtxt, numpy and pyarrow readers share, and nothing of any one of them."""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator
from typing import BinaryIO, NamedTuple

import numpy as np

from slameval.core.errors import SlamevalError
from slameval.formats.text.source import BINARY_HEAD, FIRST_BYTES, binary_head, local_path

# format detection and every reader's first look read at most this much of a file: the first
# data line must start and end within it
HEAD_BYTES = 1 << 20

# integer stamps with this many digits or more are nanoseconds (1e12 ns is 16 min; 1e12 s is
# 31,700 years), shorter ones seconds; EuRoC files pass 1: their integer stamps are always ns
NS_DIGITS = 13


# the column groups a format keeps, by the column counts it allows: {count: ((column, ...), ...)}
Layouts = dict[int, tuple[tuple[int, ...], ...]]


# plain classes, not dataclasses: these are internal records, and a dataclass costs ~0.5 ms of
# import time each (the console script imports this module on every start)
class Table:
    """The numeric rows of a text file, laid out as its format keeps them: ``groups`` holds
    one C-contiguous (N, k) float64 array per column group of the layout for its ``n_cols``
    (TUM: positions 1-3 and quaternion 4-7), ready to become a Trajectory's arrays. When the
    first column is a timestamp it is ``stamps_ns`` (N,) int64, exact. ``header`` is the first
    comment or header line."""

    __slots__ = ("path", "n_rows", "n_cols", "groups", "stamps_ns", "header", "delimiter")

    def __init__(self, path: str, n_rows: int, n_cols: int, groups: tuple[np.ndarray, ...],
                 stamps_ns: np.ndarray | None, header: str, delimiter: str | None):
        self.path, self.n_rows, self.n_cols, self.groups = path, n_rows, n_cols, groups
        self.stamps_ns, self.header, self.delimiter = stamps_ns, header, delimiter

    def line_of(self, row: int) -> int:
        """1-based line number in the file of data row ``row``."""
        return data_line_numbers(self.path)[row]


class Parsed:
    """What the numpy and loadtxt readers give: every column, (N, C) float64."""

    __slots__ = ("path", "values", "stamps_ns", "header", "delimiter")

    def __init__(self, path: str, values: np.ndarray, stamps_ns: np.ndarray | None, header: str,
                 delimiter: str | None):
        self.path, self.values, self.stamps_ns, self.header, self.delimiter = path, values, stamps_ns, header, delimiter


def read_bytes(path: str, head_only: bool = False) -> bytes:
    """The file's bytes, or a SlamevalError saying why it cannot be read as a text table:
    binary data is refused from its first 64 KiB, before the rest is read.

    ``head_only``: just the start, at least 64 KiB and as much more as it takes to hold the
    first data line, so that ``scan_head`` sees the same (format detection of large files),
    but never more than HEAD_BYTES: a file with no complete data line in them is refused."""
    if os.path.isdir(path):
        raise SlamevalError("is a directory, not a trajectory file", path)
    try:
        with open(local_path(path), "rb") as f:
            data = f.read(FIRST_BYTES)
            if binary_head(data):
                raise SlamevalError(BINARY_HEAD, path)
            if not head_only:
                f.seek(0)  # (a regular file: local_path copies a stream into one)
                return f.read()
            data = read_start(f, data)
            if len(data) >= HEAD_BYTES and data_start(data) is None and f.read(1):
                raise SlamevalError(f"no complete data line in the first {HEAD_BYTES >> 20} MiB: not a text "
                                    "trajectory file (or one whose first line is that long)", path)
            return data
    except FileNotFoundError:
        raise SlamevalError("no such file", path) from None
    except OSError as e:
        raise SlamevalError(f"cannot read: {e.strerror}", path) from None


def read_start(f: BinaryIO, data: bytes | None = None) -> bytes:
    """The start of ``f`` (``data``: what was read of it already): at least 64 KiB, and as much
    more as it takes to hold the first data line, up to HEAD_BYTES; binary data is not read
    beyond its first 64 KiB."""
    data = f.read(FIRST_BYTES) if data is None else data
    if binary_head(data):
        return data
    while FIRST_BYTES <= len(data) < HEAD_BYTES and data_start(data) is None:
        more = f.read(min(len(data), HEAD_BYTES - len(data)))
        if not more:
            break
        data += more
    return data


def is_comment_or_blank(line: bytes) -> bool:
    s = line.strip()
    return not s or s.startswith(b"#") or s.startswith(b"%")


def without_comment(line: bytes) -> bytes:
    """``line`` before a ``#`` or ``%`` in it: a comment after the numbers of a row, which every
    reader drops (as np.loadtxt does), on the first data row as on the others."""
    for mark in (b"#", b"%"):
        cut = line.find(mark)
        if cut >= 0:
            line = line[:cut]
    return line


def split(line: bytes, delimiter: str | None) -> list[bytes]:
    if delimiter == ",":
        return [t.strip() for t in line.strip().rstrip(b",").split(b",")]
    return line.split()


def data_line_numbers(path: str) -> list[int]:
    """The 1-based line number of every data row (a lone CR ends a line, as LF and CRLF do)."""
    with open(local_path(path), "rb") as f:
        return [i for i, _ in data_lines(f.read().splitlines())]


def data_lines(lines: Iterable[bytes]) -> Iterator[tuple[int, bytes]]:
    """(1-based line number, line) of the data lines of ``lines``: neither comments nor blank,
    nor the one column-name line that may come before them (what ``scan_head``'s skiprows skips)."""
    first = True
    for i, line in enumerate(lines, start=1):
        if is_comment_or_blank(line):
            continue
        if first:
            first = False
            if is_header(line):
                continue
        yield i, line


def is_header(line: bytes) -> bool:
    """A line of column names (``timestamp,x,y,z``): no token of it is a number."""
    return not any(is_number(token) for token in line.replace(b",", b" ").split())


def is_number(token: bytes) -> bool:
    """Whether ``np.loadtxt`` reads ``token`` as a float: what float() takes but for underscores
    (float() reads ``1_0`` as 10, loadtxt refuses it)."""
    if b"_" in token:
        return False
    try:
        float(token)
    except ValueError:
        return False
    return True


class Head(NamedTuple):
    """The start of a text file: its first comment or column-name line, the first data line
    (without a comment after its numbers), and how many raw lines precede the data when a
    column-name line must be skipped."""

    header: str
    first_data: bytes | None
    skiprows: int


def scan_head(data: bytes) -> Head:
    header = None
    for i, line in enumerate(_lines(data)):
        if is_comment_or_blank(line):
            if header is None and line.strip():
                header = line
            continue
        if is_header(line):
            return Head(_text(header or line), _next_data_line(data, i + 1), i + 1)
        return Head(_text(header), without_comment(line), 0)
    return Head(_text(header), None, 0)


def _text(line: bytes | None) -> str:
    return "" if line is None else line.decode("utf-8", "replace").strip()


def _next_data_line(data: bytes, start: int) -> bytes | None:
    for i, line in enumerate(_lines(data)):
        if i >= start and not is_comment_or_blank(line):
            return without_comment(line)
    return None


def _lines(data: bytes) -> Iterator[bytes]:
    """Lines of ``data`` lazily, without splitting the whole file; LF, CRLF and a lone CR end a
    line (as ``bytes.splitlines``, which numbers the lines of errors)."""
    for start, end, _ in _line_spans(data):
        yield data[start:end]


def _line_spans(data: bytes) -> Iterator[tuple[int, int, int]]:
    """(start, end, start of the next line) of each line of ``data``, lazily; the last line may
    have no line end (end == its next start == len)."""
    start, lf = 0, data.find(b"\n")
    while start < len(data):
        if 0 <= lf < start:
            lf = data.find(b"\n", start)  # each LF is searched for once: no LF left is -1 for good
        cr = data.find(b"\r", start, len(data) if lf < 0 else lf)
        if cr >= 0:
            end, after = cr, cr + 2 if cr + 1 == lf else cr + 1
        else:
            end = after = len(data) if lf < 0 else lf
            after += lf >= 0
        yield start, end, after
        start = after


def data_start(data: bytes) -> int | None:
    """Offset in ``data`` of the line scan_head takes for the first data line (after leading
    comments, blank lines and one column-name line), or None when it is not all there."""
    seen_header = False
    for start, end, after in _line_spans(data):
        if after == len(data) and (end == after or after - end == 1 and data[end] == 13):
            return None  # no line end, or a CR at the end that may be half of a CRLF
        line = data[start:end]
        if is_comment_or_blank(line) or (not seen_header and is_header(line)):
            seen_header = seen_header or not is_comment_or_blank(line)
            continue
        return start
    return None
