"""Large numeric text tables through pyarrow's CSV reader: C++ on every core, without the GIL.

For the strict common case only: one delimiter (a space, or a comma), the same number of
fields on every line, no comment after the first data line, numbers as pyarrow and
``np.loadtxt`` both read them. Floats are rounded correctly by both, so the values are
bit-identical. Stamps go through Arrow's exact decimal type (nine decimals: nanoseconds), or
int64 for integer nanoseconds, so they are exact too. Anything else, and every error, returns
None: the numpy reader in :mod:`slameval.formats.text` then reads the file and names the bad line.

The file is read into three reused buffers in pieces of ``PIECE_BYTES`` cut at line ends;
each piece is parsed by one call on every core, the next one on a helper thread while this
one is checked and copied into the column groups the format keeps, then freed: memory holds
the output and two parsed pieces, never a whole Arrow table beside it. The file is not
mapped: a mapped file shortened while it is parsed kills the process (SIGBUS) when its lost
pages are touched, and nothing can prevent that; a file read into buffers just ends sooner,
and :func:`slameval.formats.text.read_table` sees that it changed.
"""

from __future__ import annotations

import itertools
import mmap
import os
import threading
from collections.abc import Callable, Generator, Iterator
from io import BufferedReader
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

from slameval.formats.text.scan import Layouts, Table, data_start, read_start, scan_head, split
from slameval.formats.text.source import binary_head, local_path

if TYPE_CHECKING:
    import pyarrow as pa

PIECE_BYTES = 16 << 20
_BOM = b"\xef\xbb\xbf"
_T = TypeVar("_T")


def read_table_arrow(path: str, layouts: Layouts, stamp_column: bool, ns_digits: int) -> Table | None:
    """The table as :func:`slameval.formats.text.read_table` gives it, or None when the numpy reader must read it."""
    try:
        import pyarrow as pa
        import pyarrow.csv as pc
    except ImportError:
        return None
    real = local_path(path)
    try:
        size = os.path.getsize(real)
        with open(real, "rb") as f:
            head_bytes = read_start(f)
    except OSError:
        return None
    if binary_head(head_bytes) or head_bytes.startswith(_BOM):
        return None
    head = scan_head(head_bytes)
    start = data_start(head_bytes)
    if head.first_data is None or start is None:
        return None
    first = head.first_data
    comma = b"," in first
    fields = split(first, "," if comma else None)
    ncols = len(fields)
    # only lines exactly like "f0 f1 ... fn": one separator byte between fields, none around
    if ncols not in layouts or first != (b"," if comma else b" ").join(fields):
        return None
    names = [f"c{i}" for i in range(ncols)]
    types = {name: pa.float64() for name in names}
    integer_ns = False
    if stamp_column:
        token = fields[0].lstrip(b"-")
        integer_ns = token.isdigit() and len(token) >= ns_digits
        types["c0"] = pa.int64() if integer_ns else pa.decimal128(19, 9)
    options = dict(
        # malloc's pool, not Arrow's own (mimalloc): memory freed by one piece serves the next
        # and then numpy's arrays, so less memory is touched for the first time (~20 ms at 80 MB)
        memory_pool=pa.system_memory_pool(),
        read_options=pc.ReadOptions(column_names=names, block_size=1 << 20),
        parse_options=pc.ParseOptions(delimiter="," if comma else " ", quote_char=False),
        convert_options=pc.ConvertOptions(
            column_types=types, null_values=[], strings_can_be_null=False, quoted_strings_can_be_null=False
        ),
    )
    sample = head_bytes[start:]
    line_bytes = len(sample) / max(sample.count(b"\n"), 1)
    out = _Output(int((size - start) / line_bytes * 1.1) + 1024, layouts[ncols], stamp_column)
    try:
        with open(real, "rb") as f:
            source = _Read(f, start, size)
            pieces = _ahead(lambda: next(source.pieces, None))  # the next piece read while one is parsed

            def parse() -> tuple[mmap.mmap, int, int, pa.Table] | None:
                got = next(pieces, None)
                if got is None:
                    return None
                buf, lo, hi = got
                return buf, lo, hi, pc.read_csv(pa.BufferReader(pa.py_buffer(memoryview(buf)[lo:hi])), **options)

            parsed = _ahead(parse)  # ... and parsed while the one before is checked and copied out
            try:
                for buf, lo, hi, piece in parsed:
                    if not _plain(buf, lo, hi, integer_ns) or not out.take(piece, integer_ns):
                        return None
                    del piece
            finally:
                parsed.close()  # waits for the parse (which may be inside next(pieces)) ...
                pieces.close()  # ... then for the read it started, before the file closes
    except (pa.ArrowException, OSError, ValueError, _LongLine):  # every Arrow error: numpy judges
        return None
    if out.rows == 0:
        return None
    groups, stamps = out.result()
    return Table(path, out.rows, ncols, groups, stamps, head.header, "," if comma else None)


def _plain(buf: mmap.mmap, lo: int, hi: int, integer_ns: bool) -> bool:
    """Nothing in the piece ``buf[lo:hi]`` that pyarrow would read where the numpy reader
    declines or fails: a byte-order mark (pyarrow drops it at the start of every buffer), a
    carriage return that is not part of a CRLF (pyarrow ends a line there), hexadecimal
    integers (pyarrow's int64 takes ``0x..``)."""
    if buf[lo : lo + len(_BOM)] == _BOM:
        return False
    if buf.find(b"\r", lo, hi) >= 0:
        text = buf[lo:hi]
        if text.count(b"\r") != text.count(b"\r\n"):
            return False
    return not (integer_ns and (buf.find(b"x", lo, hi) >= 0 or buf.find(b"X", lo, hi) >= 0))


class _LongLine(Exception):
    """A line longer than a piece: the numpy reader judges such a file."""


class _Read:
    """The file from ``start`` read (``readinto``) in pieces of about PIECE_BYTES that end at
    line ends: ``pieces`` gives (buffer, 0, n). Three buffers are filled in turn: while piece
    k is checked and copied out, k + 1 is parsed and k + 2 read, so a piece's buffer is written
    again only once its table (which holds copies) is gone. A file shortened while it is read
    just ends sooner."""

    def __init__(self, f: BufferedReader, start: int, size: int):
        f.seek(start)
        cap = min(PIECE_BYTES, size - start) + (1 << 16)
        self.pieces = self._pieces(f, cap, [_buffer(cap) for _ in range(3)])

    @staticmethod
    def _pieces(f: BufferedReader, cap: int, bufs: list[mmap.mmap]) -> Iterator[tuple[mmap.mmap, int, int]]:
        carry = b""
        for k in itertools.count():
            buf = bufs[k % len(bufs)]
            buf[: len(carry)] = carry
            n = len(carry)
            with memoryview(buf) as view:
                while n < cap and (got := f.readinto(view[n:])):
                    n += got
            if n < cap:  # the end of the file
                if n:
                    yield buf, 0, n
                return
            cut = buf.rfind(b"\n", 0, n) + 1
            if cut == 0:
                raise _LongLine
            carry = buf[cut:n]
            yield buf, 0, cut


def _buffer(size: int) -> mmap.mmap:
    """Anonymous memory: untouched pages cost nothing, and it searches like bytes (memchr)."""
    buf = mmap.mmap(-1, size)
    if hasattr(buf, "madvise") and hasattr(mmap, "MADV_HUGEPAGE"):
        buf.madvise(mmap.MADV_HUGEPAGE)  # 2 MB pages: 512 times fewer first-touch faults
    return buf


def _ahead(job: Callable[[], _T | None]) -> Generator[_T, None, None]:
    """The results of ``job()`` called again and again until it gives None, each call made on a
    helper thread while the caller works on the result before: reading, parsing and copying
    overlap (they release the GIL), so Arrow's threads are never idle waiting for the rest.
    Closing the generator early waits for that thread."""
    ahead = _Ahead(job)
    try:
        while (got := ahead.result()) is not None:
            ahead = _Ahead(job)
            yield got
            del got
    finally:
        ahead.wait()


class _Ahead:
    """One ``job()`` on a helper thread."""

    def __init__(self, job: Callable[[], object]):
        self._out: list = []
        self._thread = threading.Thread(target=self._run, args=(job,), daemon=True)
        self._thread.start()

    def _run(self, job: Callable[[], object]) -> None:
        try:
            self._out.append((True, job()))
        except BaseException as e:  # handed to the caller's thread by result()
            self._out.append((False, e))

    def wait(self) -> None:
        self._thread.join()

    def result(self) -> Any:
        self.wait()
        ok, value = self._out.pop()
        if ok:
            return value
        try:
            raise value
        finally:
            value = None  # no cycle through the traceback keeping the reader's state alive


class _Output:
    """The column groups and stamps, sized from the file (rows never written are pages never
    touched: no memory), grown in the rare case the estimate falls short."""

    def __init__(self, capacity: int, layout: tuple[tuple[int, ...], ...], stamp_column: bool):
        self.layout = layout
        self.groups = [np.empty((capacity, len(g))) for g in layout]
        self.stamps = np.empty(capacity, dtype=np.int64) if stamp_column else None
        self.first_value = 1 if stamp_column else 0
        self.rows = 0
        self.capacity = capacity

    def _grow(self, need: int) -> None:
        self.capacity = max(2 * self.capacity, need)
        self.groups = [_grown(g, self.rows, self.capacity) for g in self.groups]
        if self.stamps is not None:
            self.stamps = _grown(self.stamps, self.rows, self.capacity)

    def take(self, piece: pa.Table, integer_ns: bool) -> bool:
        """Copy a parsed piece in; False when it holds what the numpy reader must judge."""
        ncols = piece.num_columns
        if any(piece.column(i).null_count for i in range(ncols)):
            return False
        if self.rows + piece.num_rows > self.capacity:
            self._grow(self.rows + piece.num_rows)
        for batch in piece.to_batches():
            k = batch.num_rows
            if k == 0:
                continue
            rows = slice(self.rows, self.rows + k)
            for j in range(self.first_value, ncols):
                col = batch.column(j).to_numpy(zero_copy_only=True)
                if not np.isfinite(col).all():
                    return False  # the numpy reader names the line
                for group, g in zip(self.groups, self.layout):
                    if j in g:
                        group[rows, g.index(j)] = col
            if self.stamps is not None:
                col = batch.column(0)
                if integer_ns:
                    self.stamps[rows] = col.to_numpy(zero_copy_only=True)
                else:  # decimal128 with 9 decimals: the unscaled 128-bit integer is the ns count
                    words = np.frombuffer(col.buffers()[1], dtype=np.int64, count=2 * (col.offset + k))
                    lo, hi = words[2 * col.offset :: 2], words[2 * col.offset + 1 :: 2]
                    if (hi != (lo >> 63)).any():  # beyond int64 nanoseconds
                        return False
                    self.stamps[rows] = lo
            self.rows += k
        return True

    def result(self) -> tuple[tuple[np.ndarray, ...], np.ndarray | None]:
        n = self.rows
        return tuple(g[:n] for g in self.groups), None if self.stamps is None else self.stamps[:n]


def _grown(a: np.ndarray, rows: int, capacity: int) -> np.ndarray:
    b = np.empty((capacity,) + a.shape[1:], dtype=a.dtype)
    b[:rows] = a[:rows]
    return b
