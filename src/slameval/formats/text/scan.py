"""The shared scanner of numeric text tables: the head of a file (its header and first data
line), where the data starts, binary detection, field splitting, and the Table every reader
gives. What the loadtxt, numpy and pyarrow readers share, and nothing of any one of them."""

from __future__ import annotations

import os
from collections.abc import Iterator
from typing import BinaryIO, NamedTuple

import numpy as np

from slameval.core.errors import SlamevalError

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
    """The file's bytes, or a SlamevalError saying why it cannot be read as a text table.

    ``head_only``: just the start, at least 64 KiB and as much more as it takes to hold the
    first data line, so that ``scan_head`` sees the same (format detection of large files)."""
    if os.path.isdir(path):
        raise SlamevalError("is a directory, not a trajectory file", path)
    try:
        with open(path, "rb") as f:
            data = read_start(f) if head_only else f.read()
    except FileNotFoundError:
        raise SlamevalError("no such file", path) from None
    except OSError as e:
        raise SlamevalError(f"cannot read: {e.strerror}", path) from None
    if b"\x00" in data[:65536] or looks_binary(data[:4096]):
        raise SlamevalError("binary data, not a text trajectory file (wrong file or format?)", path)
    return data


def read_start(f: BinaryIO, size: int = 1 << 16) -> bytes:
    data = f.read(size)
    while len(data) >= size and data_start(data) is None:
        more = f.read(len(data))
        if not more:
            break
        data += more
    return data


def looks_binary(head: bytes) -> bool:
    try:
        head.decode("utf-8")
    except UnicodeDecodeError as e:
        return e.start < len(head) - 4  # a multi-byte char cut at the end is fine
    return False


def is_comment_or_blank(line: bytes) -> bool:
    s = line.strip()
    return not s or s.startswith(b"#") or s.startswith(b"%")


def split(line: bytes, delimiter: str | None) -> list[bytes]:
    if delimiter == ",":
        return [t.strip() for t in line.strip().rstrip(b",").split(b",")]
    return line.split()


def data_line_numbers(path: str) -> list[int]:
    with open(path, "rb") as f:
        lines = f.read().splitlines()
    out: list[int] = []
    for i, line in enumerate(lines, start=1):
        if is_comment_or_blank(line) or (not out and is_header(line)):
            continue
        out.append(i)
    return out


def is_header(line: bytes) -> bool:
    """A line of column names (``timestamp,x,y,z``): no token of it is a number."""
    for token in line.replace(b",", b" ").split():
        try:
            float(token)
            return False
        except ValueError:
            pass
    return True


class Head(NamedTuple):
    """The start of a text file: its first comment or column-name line, the first data line,
    and how many raw lines precede the data when a column-name line must be skipped."""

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
        return Head(_text(header), line, 0)
    return Head(_text(header), None, 0)


def _text(line: bytes | None) -> str:
    return "" if line is None else line.decode("utf-8", "replace").strip()


def _next_data_line(data: bytes, start: int) -> bytes | None:
    for i, line in enumerate(_lines(data)):
        if i >= start and not is_comment_or_blank(line):
            return line
    return None


def _lines(data: bytes) -> Iterator[bytes]:
    """Lines of ``data`` lazily, without splitting the whole file."""
    start = 0
    while start < len(data):
        end = data.find(b"\n", start)
        end = len(data) if end < 0 else end
        yield data[start:end].rstrip(b"\r")
        start = end + 1


def data_start(data: bytes) -> int | None:
    """Offset in ``data`` of the line scan_head takes for the first data line (after leading
    comments, blank lines and one column-name line), or None when it is not all there."""
    start = 0
    seen_header = False
    while start < len(data):
        end = data.find(b"\n", start)
        if end < 0:
            return None
        line = data[start:end].rstrip(b"\r")
        if is_comment_or_blank(line) or (not seen_header and is_header(line)):
            seen_header = seen_header or not is_comment_or_blank(line)
            start = end + 1
            continue
        return start
    return None
