"""Reading numeric text tables (TUM, KITTI, EuRoC CSV) fast, with exact line-located errors.

Three readers give the same numbers bit for bit: files of ``ARROW_MIN_BYTES`` or more go to
pyarrow's CSV reader first (:mod:`.text_arrow`: C++ on every core), the rest and whatever it
declines to the vectorised numpy parser below, and anything that one declines, and every
error, to ``np.loadtxt`` with a line-by-line diagnosis, so a bad file gets ``FILE:LINE: what
is wrong``.
"""

from __future__ import annotations

import io
import os
import sys
from typing import NamedTuple, NoReturn

import numpy as np

from slameval.core.errors import SlamevalError
from slameval.core.timestamps import parse_seconds_ns

# integer stamps with this many digits or more are nanoseconds (1e12 ns is 16 min; 1e12 s is
# 31,700 years), shorter ones seconds; EuRoC files pass 1: their integer stamps are always ns
NS_DIGITS = 13
# files this large go to pyarrow's CSV reader first: below, importing it (~35 ms) costs more than it saves
ARROW_MIN_BYTES = 4 << 20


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
        return _data_line_numbers(self.path)[row]


class _Parsed:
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
            data = _read_start(f) if head_only else f.read()
    except FileNotFoundError:
        raise SlamevalError("no such file", path) from None
    except OSError as e:
        raise SlamevalError(f"cannot read: {e.strerror}", path) from None
    if b"\x00" in data[:65536] or _looks_binary(data[:4096]):
        raise SlamevalError("binary data, not a text trajectory file (wrong file or format?)", path)
    return data


def _read_start(f, size: int = 1 << 16) -> bytes:
    data = f.read(size)
    while len(data) >= size and _data_start(data) is None:
        more = f.read(len(data))
        if not more:
            break
        data += more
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


def read_table(path: str, layouts: Layouts, stamp_column: bool, what: str, ns_digits: int = NS_DIGITS) -> Table:
    """Rows of one of the column counts of ``layouts``, in its column groups; the first column
    exact ns when ``stamp_column``. Every field is checked, also those of no group.

    ``what`` names the format in error messages (``TUM``, ``KITTI``...). Stamps that are all
    integers of at least ``ns_digits`` digits are nanoseconds (EuRoC: any integer), others
    decimal seconds.

    Files of ``ARROW_MIN_BYTES`` or more go to pyarrow's reader first, the rest and what it
    declines to the vectorised numpy reader (:func:`_read_fast`); anything that one does not
    handle, and every error, to numpy's ``loadtxt`` and the line-by-line diagnosis. All three
    give bit-identical numbers.
    """
    if _size(path) >= ARROW_MIN_BYTES:
        from slameval.formats.text_arrow import read_table_arrow

        table = read_table_arrow(path, layouts, stamp_column, ns_digits)
        if table is not None:
            return table
    columns = tuple(layouts)
    parsed = _read_fast(path, columns, stamp_column, ns_digits)
    if parsed is None:
        parsed = _read_table_loadtxt(path, columns, stamp_column, what, ns_digits)
    v = parsed.values
    groups = tuple(np.take(v, g, axis=1, out=np.empty((v.shape[0], len(g))), mode="clip") for g in layouts[v.shape[1]])
    return Table(path, v.shape[0], v.shape[1], groups, parsed.stamps_ns, parsed.header, parsed.delimiter)


def _size(path: str) -> int:
    try:
        return os.path.getsize(path)
    except OSError:
        return 0


def _read_table_loadtxt(
    path: str, columns: tuple[int, ...], stamp_column: bool, what: str, ns_digits: int = NS_DIGITS
) -> _Parsed:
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
        stamps = stamps_from_tokens(np.atleast_1d(tokens), path, ns_digits)
    return _Parsed(path, values, stamps, head.header, delimiter)


def stamps_from_tokens(tokens: np.ndarray, path: str, ns_digits: int = NS_DIGITS) -> np.ndarray:
    """Timestamp tokens -> int64 ns: integer nanoseconds (EuRoC) or decimal seconds."""
    integral = np.char.isdigit(np.char.lstrip(tokens, b"-"))
    if integral.all() and tokens.size and len(tokens[0].lstrip(b"-")) >= ns_digits:
        try:
            return tokens.astype(np.int64)
        except OverflowError:
            limit = np.iinfo(np.int64)
            row = next(i for i, t in enumerate(tokens.tolist()) if not limit.min <= int(t) <= limit.max)
            line = _data_line_numbers(path)[row]
            raise SlamevalError(f"timestamp {tokens[row].decode(errors='replace')!r} is beyond int64 "
                                "nanoseconds (+-9.2e18 ns, the year 2262)", path, line) from None
    ns, ok = parse_seconds_ns(tokens)
    if not ok.all():
        row = int(np.argmin(ok))
        line = _data_line_numbers(path)[row]
        raise SlamevalError(f"timestamp {tokens[row].decode(errors='replace')!r} is not a number of seconds "
                            "within +-9.2e9 s (int64 nanoseconds)", path, line)
    return ns


class Head(NamedTuple):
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


def _diagnose(path: str, data: bytes, columns: tuple[int, ...], delimiter: str | None, what: str) -> NoReturn:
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


# ---------------------------------------------------------------------------------------------
# The vectorised reader.
#
# The file is read in chunks of whole lines; each chunk is parsed by numpy operations on its
# bytes, in worker threads for big files (numpy releases the GIL). Per chunk:
#   1. separators (bytes <= 32, and ',' for CSV) give the fields; the structure is checked
#      (every line has the same number of fields, every ',' between two of them);
#   2. each field's mantissa (sign, digits, '.') is gathered as a 24-byte window ending at its
#      last byte, masked to its digits (the dot read as a 0), validated and turned into three
#      8-digit groups with SWAR arithmetic on uint64 words; the exponent after 'e' likewise;
#   3. its value is -+M * 10**E with M < 2**64 an exact integer, computed by one x87 extended
#      operation on exact operands (M, and 10**|E| for |E| <= 27) rounded to 64 bits, then to
#      53: that double rounding is exact unless the first result lies half-way between two
#      doubles, which its low 11 bits show, and then Python's float() decides, as it does for
#      whatever else the fast path does not cover. Every path rounds correctly, as np.loadtxt
#      does (it calls PyOS_string_to_double), so the numbers are bit-identical to loadtxt's;
#   4. the first column's exact nanoseconds come from the same M and E, in integers, with
#      parse_seconds_ns's rounding (the 10th decimal, half up).
# A chunk with anything else (comments, odd separators, malformed fields) is read by
# np.loadtxt; a file with an error is read again by _read_table_loadtxt, which names it.
# ---------------------------------------------------------------------------------------------

_CHUNK = 1 << 19  # bytes of text per chunk: its temporaries stay in the caches and are reused
_THREADS_FROM = 4 << 20  # files this large are parsed on worker threads
_PAD = 32  # zero bytes before and after a chunk, so that every window stays inside
_WIN = 24  # bytes of the mantissa window (sign, digits and dot)
_NMASK = (_WIN + 1) * (_WIN + 1) * 2  # mask rows by (mantissa length, digits after dot, sign)
_U64 = np.uint64
_ZEROS = _U64(0x3030303030303030)
_ADD76 = _U64(0x7676767676767676)
_HIGH = _U64(0x8080808080808080)
_LANES8 = _U64(0x00FF00FF00FF00FF)
_LANES16 = _U64(0x0000FFFF0000FFFF)
_MUL1, _MUL2, _MUL3 = _U64(10 * 256 + 1), _U64(100 * 65536 + 1), _U64(10000 * 2**32 + 1)
_SH8, _SH16, _SH32 = _U64(8), _U64(16), _U64(32)
_TWO53 = _U64(1 << 53)
_I64_MAX = (1 << 63) - 1
_NUMBER = None  # the regex of a decimal number that loadtxt and float() both take
_tables_cache: dict = {}


def _tables() -> dict:
    """Masks and powers of ten, built on first use (nothing at import)."""
    if _tables_cache:
        return _tables_cache
    t: dict = {}
    pos = np.arange(_WIN)
    lm = np.arange(_WIN + 1)[:, None, None, None]  # mantissa length
    code = np.arange(_WIN + 1)[None, :, None, None]  # digits after the dot; _WIN: no dot
    sign = np.arange(2)[None, None, :, None]
    keep = (pos >= _WIN - lm) & ~((sign == 1) & (pos == _WIN - lm)) & (pos != _WIN - 1 - code)
    masks = np.where(keep, 0xFF, 0).astype(np.uint8).reshape(_NMASK, _WIN)
    masks = np.concatenate([masks, np.zeros((1, _WIN), np.uint8)])  # row _NMASK: nothing
    t["masks"] = np.ascontiguousarray(masks).view("<u8").astype(np.uint64)
    pos8 = np.arange(8)
    le = np.arange(9)[:, None, None]  # exponent length after the 'e' (sign and digits)
    esign = np.arange(2)[None, :, None]
    ekeep = (pos8 >= 8 - le) & ~((esign == 1) & (pos8 == 8 - le))
    emasks = np.where(ekeep, 0xFF, 0).astype(np.uint8).reshape(-1, 8)
    t["emasks"] = np.ascontiguousarray(emasks).view("<u8").reshape(-1).astype(np.uint64)
    t["p10f"] = 10.0 ** np.arange(_WIN + 2)
    t["p10f_signed"] = (t["p10f"][:23, None] * np.array([1.0, -1.0])[None, :]).reshape(-1)
    t["p10u"] = np.array([10**k for k in range(20)], dtype=np.uint64)
    t["p9u"] = np.array([9 * 10**k % 2**64 for k in range(_WIN + 1)], dtype=np.uint64)
    t["ns_limit"] = np.array([_I64_MAX // 10**k for k in range(19)], dtype=np.uint64)
    t["group"] = np.array([1e16, 1e8, 1.0])
    t["group_u"] = np.array([10**16, 10**8, 1], dtype=np.uint64)
    ld = np.longdouble
    p10l = ld(10) ** np.arange(28).astype(ld)  # exact up to 10**27 with a 64-bit mantissa
    t["p10l_signed"] = (p10l[:, None] * np.array([1, -1]).astype(ld)[None, :]).reshape(-1)
    probe = np.array([1.5, 3.0], dtype=ld)
    # x87 extended precision stored in 16 bytes: the first 8 are the 64-bit mantissa
    t["x87"] = bool(
        np.finfo(ld).nmant == 63
        and ld().itemsize == 16
        and sys.byteorder == "little"
        and probe.view(np.uint64)[::2].tolist() == [0xC000000000000000, 0xC000000000000000]
    )
    _tables_cache.update(t)
    return _tables_cache


class _Bail(Exception):
    """The fast reader cannot give the loadtxt path's result for this file."""


class _Chunk:
    """One chunk's rows, and its first column as stamps when asked for (a plain class: a
    dataclass costs import time)."""

    __slots__ = ("values", "ns", "ns_ok", "ints", "integral", "first_len")

    def __init__(self, values: np.ndarray | None):
        self.values = values
        self.ns: np.ndarray | None = None  # first column as decimal seconds -> ns
        self.ns_ok = True  # every one of them ok for parse_seconds_ns
        self.ints: np.ndarray | None = None  # first column as integers, when all are
        self.integral = False  # every first-column field is [-]digits
        self.first_len = 0  # length of the first field without its leading '-'


def _read_fast(path: str, columns: tuple[int, ...], stamp_column: bool, ns_digits: int = NS_DIGITS) -> _Parsed | None:
    """The table, or None when the loadtxt path must read this file (as for every error)."""
    try:
        f = open(path, "rb")
    except OSError:
        return None
    try:
        with f:
            return _read_chunks(f, path, columns, stamp_column, ns_digits)
    except (_Bail, OSError, ValueError, OverflowError, MemoryError):
        return None


def _data_start(data: bytes) -> int | None:
    """Offset in ``data`` of the line scan_head takes for the first data line (after leading
    comments, blank lines and one column-name line), or None when it is not all there."""
    start = 0
    seen_header = False
    while start < len(data):
        end = data.find(b"\n", start)
        if end < 0:
            return None
        line = data[start:end].rstrip(b"\r")
        if _is_comment_or_blank(line) or (not seen_header and _is_header(line)):
            seen_header = seen_header or not _is_comment_or_blank(line)
            start = end + 1
            continue
        return start
    return None


def _read_chunks(f, path: str, columns: tuple[int, ...], stamp_column: bool, ns_digits: int) -> _Parsed | None:
    first = f.read(_CHUNK)
    if b"\x00" in first[:65536] or _looks_binary(first[:4096]):
        return None
    more = len(first) == _CHUNK
    scan = first if more else first + b"\n"
    head = scan_head(scan)
    start = _data_start(scan)
    if head.first_data is None or start is None:
        return None
    comma = b"," in head.first_data
    ncols = len(_split(head.first_data, "," if comma else None))
    if ncols not in columns:
        return None
    size = os.fstat(f.fileno()).st_size
    rows = _Rows(ncols, size, first[start:])
    workers = min(_cores(), 4) if size > _THREADS_FROM else 1
    pool = None
    if workers > 1:
        from concurrent.futures import ThreadPoolExecutor

        pool = ThreadPoolExecutor(workers)
    try:
        chunks = _parse_all(f, first[start:], more, ncols, comma, stamp_column, pool, workers, rows)
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
    values = rows.values()
    if values.shape[0] == 0:
        return None
    stamps = _join_stamps(chunks, ns_digits) if stamp_column else None
    return _Parsed(path, values, stamps, head.header, "," if comma else None)


def _cores() -> int:
    """CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


class _Rows:
    """The output rows in one array sized from the file size (pages of rows never written are
    never touched, so they cost no memory). Each chunk is given the rows of its lines and its
    worker writes them there; a chunk with fewer rows than lines (blank or comment lines)
    leaves a gap, closed at the end."""

    def __init__(self, ncols: int, size: int, sample: bytes):
        lines = max(sample.count(b"\n"), 1)
        guess = int(size / max(len(sample) / lines, 1.0) * 1.2) + 1024
        self.out = np.empty((guess, ncols))
        self.lines = 0  # lines handed out
        self.spans: list[tuple[int, int]] = []  # (offset, rows written) per chunk, in order

    def slot(self, lines: int, wait) -> np.ndarray:
        if self.lines + lines > self.out.shape[0]:
            wait()  # no worker may still be writing into the old array
            grown = np.empty((max(2 * self.out.shape[0], self.lines + lines), self.out.shape[1]))
            grown[: self.lines] = self.out[: self.lines]
            self.out = grown
        view = self.out[self.lines : self.lines + lines]
        self.spans.append((self.lines, 0))
        self.lines += lines
        return view

    def values(self) -> np.ndarray:
        n = 0
        for offset, rows in self.spans:
            if offset != n and rows:
                self.out[n : n + rows] = self.out[offset : offset + rows]
            n += rows
        return self.out[:n]


def _parse_all(f, text, more, ncols, comma, stamps, pool, workers, rows: _Rows) -> list[_Chunk]:
    """Parse ``text`` and the rest of ``f`` chunk by chunk; the rows go to ``rows``, the chunks
    (with their stamps) are returned in order."""
    pad = bytes(_PAD)
    pending: list = []
    out: list[_Chunk] = []

    def collect(res, index):
        if isinstance(res, tuple):  # declined by the fast parser: np.loadtxt reads it
            buf, view = res
            res = _chunk_loadtxt(buf, ncols, comma, stamps)
            if res.values.shape[0] > view.shape[0]:
                raise _Bail
            view[: res.values.shape[0]] = res.values
        n = res.values.shape[0]
        rows.spans[index] = (rows.spans[index][0], n)
        res.values = None
        if n:
            out.append(res)

    def drain():
        while pending:
            fut, index = pending.pop(0)
            collect(fut.result(), index)

    carry = text
    while True:
        block = f.read(_CHUNK) if more else b""
        more = more and len(block) > 0
        if more:
            cut = block.rfind(b"\n") + 1
            if cut == 0:  # a line longer than a chunk
                carry += block
                continue
            buf = b"".join((pad, carry, memoryview(block)[:cut], pad))
            carry = block[cut:]
        else:
            rest = carry + block
            if not rest.strip():
                break
            buf = b"".join((pad, rest, b"" if rest.endswith(b"\n") else b"\n", pad))
        nlines = int(np.count_nonzero(np.frombuffer(buf, dtype=np.uint8) == 10))
        view = rows.slot(nlines, drain)
        index = len(rows.spans) - 1
        if pool is None:
            collect(_chunk_fast(buf, ncols, comma, stamps, view), index)
        else:
            pending.append((pool.submit(_chunk_fast, buf, ncols, comma, stamps, view), index))
            while len(pending) > 2 * workers:
                fut, i = pending.pop(0)
                collect(fut.result(), i)
        if not more:
            break
    drain()
    return out


def _chunk_loadtxt(buf: bytes, ncols: int, comma: bool, stamps: bool) -> _Chunk:
    """A chunk that the fast parser declined, read as the loadtxt path reads whole files."""
    import warnings

    text = buf[_PAD:-_PAD]
    options = dict(comments=("#", "%"), delimiter="," if comma else None, encoding="utf-8")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # comments only: no data
        values = np.loadtxt(io.BytesIO(text), dtype=np.float64, ndmin=2, **options)
        if values.size == 0:
            return _Chunk(np.zeros((0, ncols)))
        if values.shape[1] != ncols or not np.isfinite(values).all():
            raise _Bail
        chunk = _Chunk(values)
        if stamps:
            tokens = np.loadtxt(io.BytesIO(text), dtype="S40", usecols=0, ndmin=1, **options)
            _stamps_of_tokens(chunk, np.atleast_1d(tokens))
    return chunk


def _stamps_of_tokens(chunk: _Chunk, tokens: np.ndarray) -> None:
    """The stamp fields of ``chunk`` from their text, as stamps_from_tokens treats them."""
    chunk.integral = bool(np.char.isdigit(np.char.lstrip(tokens, b"-")).all())
    chunk.first_len = len(tokens[0].lstrip(b"-"))
    chunk.ints = None
    if chunk.integral:
        try:
            chunk.ints = tokens.astype(np.int64)
        except (ValueError, OverflowError):
            pass
    chunk.ns, ok = parse_seconds_ns(tokens)
    chunk.ns_ok = bool(ok.all())


def _join_stamps(chunks: list[_Chunk], ns_digits: int) -> np.ndarray:
    """The stamp column as stamps_from_tokens makes it from the whole file's fields."""
    if all(c.integral for c in chunks) and chunks[0].first_len >= ns_digits:
        if any(c.ints is None for c in chunks):
            raise _Bail
        return np.concatenate([c.ints for c in chunks])
    if not all(c.ns_ok for c in chunks):
        raise _Bail  # the loadtxt path names the bad stamp
    return np.concatenate([c.ns for c in chunks])


def _chunk_fast(buf: bytes, ncols: int, comma: bool, stamps: bool, view: np.ndarray):
    """Parse one padded chunk into ``view`` (its rows of the output); (buf, view) when
    np.loadtxt must read it instead."""
    try:
        with np.errstate(all="ignore"):  # garbage in lanes that are then overwritten
            res = _fast_values(buf, ncols, comma, stamps)
        if res is None or res.values.shape[0] > view.shape[0]:
            return buf, view
        view[: res.values.shape[0]] = res.values
    except Exception:  # noqa: BLE001 - whatever happened, np.loadtxt reads this chunk
        return buf, view
    return res


def _tokens(b: np.ndarray, lo: int, hi: int, ncols: int, comma: bool):
    """(start, end) byte offsets of every field in row-major order, or None."""
    region = b[lo:hi]
    sep = region <= 32
    if comma:
        sep |= region == 44
    seps = np.flatnonzero(sep)
    seps += lo
    sb = b.take(seps)
    if seps.size % ncols == 0:
        grid = sb.reshape(-1, ncols)
        if (grid[:, -1] == 10).all() and (ncols == 1 or (grid[:, :-1] == (44 if comma else 32)).all()):
            starts = np.empty_like(seps)
            starts[0] = lo
            np.add(seps[:-1], 1, out=starts[1:])
            if (seps > starts).all():
                return starts, seps
    return _tokens_general(b, lo, seps, sb, ncols, comma)


def _tokens_general(b, lo, seps, sb, ncols, comma):
    """Fields when separators are not one byte each (CRLF, tabs, runs of blanks, blank lines)."""
    allowed = (sb == 32) | (sb == 9) | (sb == 10) | (sb == 13)
    if comma:
        allowed |= sb == 44
    if not allowed.all():
        return None
    cr = np.flatnonzero(sb == 13)
    if cr.size and not (b.take(seps.take(cr) + 1) == 10).all():
        return None  # a lone CR ends a line for loadtxt
    nl = sb == 10
    starts_all = np.empty_like(seps)
    starts_all[0] = lo
    np.add(seps[:-1], 1, out=starts_all[1:])
    tok = np.flatnonzero(seps > starts_all)
    if tok.size == 0 or tok.size % ncols:
        return None
    line_of_sep = np.cumsum(nl) - nl
    count = np.bincount(line_of_sep.take(tok), minlength=int(nl.sum()))
    if not ((count == ncols) | (count == 0)).all():
        return None
    if comma:
        if (count == 0).any():
            return None  # a blank line in a CSV: loadtxt decides
        com = np.zeros(seps.size + 1, dtype=np.int64)
        np.cumsum(sb == 44, out=com[1:])
        per_line = np.diff(np.concatenate([[0], com[1:][nl]]))
        grid = tok.reshape(-1, ncols)
        if not (per_line == ncols - 1).all() or not (com[grid[:, 1:]] - com[grid[:, :-1]] >= 1).all():
            return None  # every ',' between two fields of a line, one each
    return starts_all.take(tok), seps.take(tok)


def _fast_values(buf: bytes, ncols: int, comma: bool, stamps: bool) -> _Chunk | None:
    t = _tables()
    b = np.frombuffer(buf, dtype=np.uint8)
    lo, hi = _PAD, len(buf) - _PAD
    found = _tokens(b, lo, hi, ncols, comma)
    if found is None:
        return None
    s, e = found
    ntok = s.size
    first = b.take(s)
    neg = first == 45
    signed = neg | (first == 43)
    # exponent markers and dots, matched to their fields
    mend = e  # end of the mantissa
    exp = expdig = None
    if b"e" in buf or b"E" in buf:
        xs = _sparse_positions(b, lo, hi, (101, 69) if b"E" in buf else (101,))
        if xs.size == ntok and ((xs > s) & (xs < e)).all():  # one in every field
            found = _exponents(buf, b, xs, e, t)
            if found is None:
                return None
            mend = xs
            exp, expdig = found
        else:
            xt = np.searchsorted(e, xs, side="right")
            if xs.size > 1 and not (np.diff(xt) > 0).all():
                return None  # two in a field
            found = _exponents(buf, b, xs, e.take(xt), t)
            if found is None:
                return None
            mend = e.copy()
            mend[xt] = xs
            exp = np.zeros(ntok, dtype=np.int64)
            expdig = np.zeros(ntok, dtype=np.int64)
            exp[xt], expdig[xt] = found
    dots = np.flatnonzero(b[lo:hi] == 46)
    dots += lo
    if dots.size == ntok and ((dots >= s) & (dots < mend)).all():
        dot, has_dot = dots, None  # one in every field
    else:
        dt = np.searchsorted(e, dots, side="right")
        if dots.size > 1 and not (np.diff(dt) > 0).all():
            return None  # two in a field
        if not (dots < mend.take(dt)).all():
            return None  # in an exponent
        dot = mend.copy()
        dot[dt] = dots
        has_dot = np.zeros(ntok, dtype=bool)
        has_dot[dt] = True
    lm = mend - s  # mantissa length
    frac = mend - dot  # digits after the dot, + 1
    frac -= 1
    if has_dot is None:
        code = frac
    else:
        np.maximum(frac, 0, out=frac)
        code = np.where(has_dot, frac, _WIN)
    nint = dot - s  # digits before the dot (or all digits)
    nint -= signed
    ndig = nint + frac
    if ndig.min() < 1:
        return None  # no digits: not a number
    # fields beyond the window or with a long integer part go to float() below
    py = None
    long_m = lm > _WIN
    long_i = nint > 12 if has_dot is None else (nint > 12) & has_dot
    if long_m.any() or long_i.any():
        py = long_m | long_i
    index = np.minimum(lm, _WIN)
    index *= _WIN + 1
    index += np.minimum(code, _WIN)
    index *= 2
    index += signed
    if py is not None:
        index[py] = _NMASK
    # the window of each mantissa, masked to its digits, as three 8-digit groups
    win = np.ndarray((b.size - _WIN + 1,), dtype="V24", buffer=buf, strides=(1,))
    x = win[mend - _WIN].view("<u8").reshape(ntok, 3)
    if x.dtype != np.uint64:
        x = x.astype(np.uint64)
    x ^= _ZEROS
    x &= np.take(t["masks"], index, axis=0)
    if _bad_digits(x):
        return None
    groups = _swar(x)
    n = groups @ t["group_u"]  # wraps modulo 2**64
    # With the dot read as a 0 digit, N = I * 10**(f + 1) + F for M = I * 10**f + F, so
    # M = N - 9 I 10**f (mod 2**64, exact when M < 2**64). The integer part I is the digit
    # before the dot when there is one; otherwise N / 10**(f + 1) in float64, exact for
    # I < 10**12 (its fraction F / 10**(f + 1) < 0.1 stays clear of the rounding).
    one = nint == 1
    if has_dot is not None:
        one &= has_dot
    whole = b.take(dot - 1) ^ np.uint8(48)
    whole = whole.astype(np.uint64)
    whole *= one
    several = nint > 1
    if has_dot is not None:
        several &= has_dot
    if several.any():
        idx = np.flatnonzero(several)
        w = _group_floats(groups.take(idx, axis=0)) / t["p10f"].take(frac.take(idx) + 1)
        w -= 0.05
        whole[idx] = np.rint(w).astype(np.uint64)
    m = n - whole * t["p9u"].take(frac)
    if ndig.max() >= 20:  # leading zeros may keep M below 2**64: check, or Python's float()
        big = np.flatnonzero(ndig >= 20)
        fb, wb = frac.take(big), whole.take(big).astype(np.float64)
        mf = _group_floats(groups.take(big, axis=0)) - 9.0 * wb * t["p10f"].take(fb)
        over = mf >= 1.8e19
        if over.any():
            py = np.zeros(ntok, dtype=bool) if py is None else py
            py[big[over]] = True
    power = -frac if exp is None else exp - frac
    values = _to_float(m, power, neg, t)
    slow = np.isnan(values)
    if py is not None:
        slow |= py
    slow_idx = np.flatnonzero(slow)
    if slow_idx.size and not _python_floats(buf, s, e, slow_idx, values):
        return None
    chunk = _Chunk(values.reshape(-1, ncols))
    if stamps:
        col = slice(None, None, ncols)
        if (py is not None and py[col].any()) or (expdig is not None and expdig[col].max() > 4):
            if (e[col] - s[col]).max() > 40:
                return None
            tokens = np.array([buf[i:j] for i, j in zip(s[col].tolist(), e[col].tolist())], dtype="S40")
            _stamps_of_tokens(chunk, tokens)
        else:
            integral = first[col] != 43
            if has_dot is not None:
                integral &= ~has_dot[col]
            else:
                integral[:] = False
            if expdig is not None:
                integral &= expdig[col] == 0
            _fast_stamps(chunk, m[col], power[col], neg[col], integral, t)
            chunk.first_len = int(lm[0] - neg[0])
    return chunk


def _python_floats(buf: bytes, s, e, idx, values) -> bool:
    """Fields the fast paths do not cover, by Python's float() (correctly rounded, as
    loadtxt); False when one is not a plain decimal number (loadtxt must judge it)."""
    global _NUMBER
    if _NUMBER is None:
        import re

        _NUMBER = re.compile(rb"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
    for i, a, z in zip(idx.tolist(), s.take(idx).tolist(), e.take(idx).tolist()):
        tok = buf[a:z]
        if not _NUMBER.fullmatch(tok):
            return False
        v = float(tok)
        if v != v or v in (np.inf, -np.inf):
            return False  # not finite: an error of the loadtxt path
        values[i] = v
    return True


def _fast_stamps(chunk: _Chunk, m, power, neg, integral, t: dict) -> None:
    """Exact ns of the first column from its exact M and power of ten, as parse_seconds_ns
    computes them (digits past 1 ns dropped, the 10th decimal rounded half up); and the
    integers themselves when all are integers."""
    k = power + 9
    up = k >= 0
    ns = np.zeros(m.size, dtype=np.uint64)
    ok = True
    if up.any():
        ku = k[up]
        mu = m[up]
        kc = np.minimum(ku, 18)
        ok = bool(((mu <= t["ns_limit"].take(kc)) & ((ku <= 18) | (mu == 0))).all())
        ns[up] = mu * t["p10u"].take(kc)
    down = ~up
    if down.any():
        j = -k[down] - 1
        q = m[down] // t["p10u"].take(np.minimum(j, 19))
        q[j > 19] = 0
        ns[down] = q // _U64(10) + (q % _U64(10) >= _U64(5))
    out = ns.astype(np.int64)
    chunk.ns, chunk.ns_ok = np.where(neg, -out, out), ok
    chunk.integral = bool(integral.all())
    if chunk.integral and (m <= _U64(_I64_MAX)).all():
        ints = m.astype(np.int64)
        chunk.ints = np.where(neg, -ints, ints)


def _group_floats(groups: np.ndarray) -> np.ndarray:
    """The digit groups (g0, g1, g2) as g0 1e16 + g1 1e8 + g2 in float64 (not a matmul: BLAS
    would start threads of its own)."""
    gf = groups.astype(np.float64)
    nf = gf[:, 0] * 1e16
    nf += gf[:, 1] * 1e8
    nf += gf[:, 2]
    return nf


def _bad_digits(x: np.ndarray) -> bool:
    """Whether a masked byte (digit ^ '0') is not 0..9."""
    bad = x + _ADD76
    bad |= x
    return bool(np.bitwise_or.reduce(bad, axis=None) & _HIGH)


def _swar(x: np.ndarray) -> np.ndarray:
    """Eight digit values per uint64 (the first in the lowest byte) -> their 8-digit number,
    in place: pairs, then quadruples, then the eight (Lemire's method)."""
    x *= _MUL1
    x >>= _SH8
    x &= _LANES8
    x *= _MUL2
    x >>= _SH16
    x &= _LANES16
    x *= _MUL3
    x >>= _SH32
    return x


def _exponents(buf: bytes, b: np.ndarray, xs: np.ndarray, ends: np.ndarray, t: dict):
    """(exponent, digit count) of each marker ``xs`` in fields ending at ``ends``, or None."""
    if xs.size == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    le = ends - xs - 1
    if le.min() < 1 or le.max() > 8:
        return None
    c = b.take(xs + 1)
    esign = (c == 45) | (c == 43)
    if (le - esign).min() < 1:
        return None
    win = np.ndarray((b.size - 7,), dtype="V8", buffer=buf, strides=(1,))
    x = win[ends - 8].view("<u8").astype(np.uint64)
    x ^= _ZEROS
    x &= t["emasks"].take(le * 2 + esign)
    if _bad_digits(x):
        return None
    v = _swar(x).astype(np.int64)
    return np.where(c == 45, -v, v), le - esign


def _to_float(m: np.ndarray, power: np.ndarray, neg: np.ndarray, t: dict) -> np.ndarray:
    """Correctly rounded float64 of -+M * 10**power (M < 2**64); NaN where the fast paths do
    not decide (Python's float() does then)."""
    lo, hi = int(power.min()), int(power.max())
    p = power if lo >= -22 and hi <= 22 else np.clip(power, -22, 22)
    wide = m >= _TWO53
    if p is not power:
        wide |= p != power
    nwide = int(np.count_nonzero(wide))
    if t["x87"] and nwide * 2 > m.size:
        return _x87(m, power, neg, t)
    # Clinger's fast path: M < 2**53 and 10**|p| exact, so one correctly rounded operation
    values = _scaled(m.astype(np.float64), p, neg, hi, t["p10f_signed"])
    if nwide:
        idx = np.flatnonzero(wide)
        values[idx] = _x87(m.take(idx), power.take(idx), neg.take(idx), t)
    return values


def _scaled(x: np.ndarray, p: np.ndarray, neg: np.ndarray, hi: int, p10_signed: np.ndarray) -> np.ndarray:
    """x * 10**p with the sign: one exact-operand multiplication or division per value
    (``p10_signed[2 |p| + neg]`` is +-10**|p|; ``hi`` = max(p))."""
    if hi <= 0:
        x /= p10_signed.take(p * -2 + neg)
        return x
    k = np.abs(p) * 2 + neg
    return np.where(p < 0, x / p10_signed.take(k), x * p10_signed.take(k))


def _x87(m: np.ndarray, power: np.ndarray, neg: np.ndarray, t: dict) -> np.ndarray:
    """-+M * 10**power by one x87 extended operation on exact operands (M in 64 bits, 10**|p|
    for |p| <= 27), rounded to 64 bits and then to 53: that is the correctly rounded value
    unless the first result is half-way between two doubles, which its 11 low bits show
    (10000000000). NaN there, beyond |p| <= 27, and everywhere without x87."""
    if not t["x87"]:
        return np.full(m.size, np.nan)
    lo, hi = int(power.min()), int(power.max())
    p = power if lo >= -27 and hi <= 27 else np.clip(power, -27, 27)
    x = _scaled(m.astype(np.longdouble), p, neg, hi, t["p10l_signed"])
    values = x.astype(np.float64)
    bad = x.view(np.uint64)[::2] & _U64(0x7FF) == _U64(0x400)
    if p is not power:
        bad |= p != power
    if bad.any():
        values[bad] = np.nan
    return values


def _sparse_positions(b: np.ndarray, lo: int, hi: int, codes: tuple[int, ...]) -> np.ndarray:
    """Offsets (from the start of ``b``) of the bytes in ``codes`` within ``b[lo:hi]``, quick
    when they are few: the 8-byte words holding one are found first (``b`` is padded)."""
    n8 = (hi - lo + 7) // 8 * 8
    region = b[lo : lo + n8]
    hit = region == codes[0]
    for c in codes[1:]:
        hit |= region == c
    if np.count_nonzero(hit) * 64 > hit.size:
        pos = np.flatnonzero(hit)
    else:
        words = hit.view(np.uint64)
        nz = np.flatnonzero(words != 0)
        k = np.flatnonzero(words.take(nz).view(np.uint8))
        pos = nz.take(k >> 3) * 8 + (k & 7)
    pos += lo
    return pos
