"""Large numeric text tables through pyarrow's CSV reader: C++ on every core, without the GIL.

For the strict common case only: one delimiter (a space, or a comma), the same number of
fields on every line, no comment after the first data line, numbers as pyarrow and
``np.loadtxt`` both read them. Floats are rounded correctly by both, so the values are
bit-identical. Stamps go through Arrow's exact decimal type (nine decimals: nanoseconds), or
int64 for integer nanoseconds, so they are exact too. Anything else, and every error, returns
None: the numpy reader in :mod:`.text` then reads the file and names the bad line.

The file is read in pieces of ``PIECE_BYTES`` (cut at line ends), each parsed by one call on
every core and copied at once into the column groups the format keeps, then freed: memory
holds the output and one piece, never a whole Arrow table beside it.
"""

from __future__ import annotations

import mmap
import os
import threading

import numpy as np

from .text import Layouts, Table, _data_start, _looks_binary, _read_start, _split, scan_head

PIECE_BYTES = 16 << 20
_BOM = b"\xef\xbb\xbf"


def read_table_arrow(path: str, layouts: Layouts, stamp_column: bool, ns_digits: int) -> Table | None:
    """The table as :func:`.text.read_table` gives it, or None when the numpy reader must read it."""
    try:
        import pyarrow as pa
        import pyarrow.csv as pc
    except ImportError:
        return None
    try:
        size = os.path.getsize(path)
        with open(path, "rb") as f:
            head_bytes = _read_start(f)
    except OSError:
        return None
    if b"\x00" in head_bytes[:65536] or _looks_binary(head_bytes[:4096]) or head_bytes.startswith(_BOM):
        return None
    head = scan_head(head_bytes)
    start = _data_start(head_bytes)
    if head.first_data is None or start is None:
        return None
    first = head.first_data
    comma = b"," in first
    fields = _split(first, "," if comma else None)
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
        with open(path, "rb") as f:
            mapped = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
    except (OSError, ValueError):
        return None
    # parsed straight from the page cache: no fresh buffers to fill (the file's pages are
    # shared), and each piece's pages leave this process once read
    def parse(lo: int, hi: int):
        return pc.read_csv(pa.BufferReader(pa.py_buffer(memoryview(mapped)[lo:hi])), **options)

    try:
        done = 0
        for lo, hi, piece in _parsed_ahead(parse, _pieces(mapped, start, size)):
            # checked once Arrow's threads have brought the pages in: a plain memchr then
            if not _plain(mapped, lo, hi, integer_ns) or not out.take(piece, integer_ns):
                return None
            del piece
            done = _release(mapped, done, hi)
    except (pa.ArrowInvalid, pa.ArrowNotImplementedError, OSError):
        return None
    finally:
        try:
            mapped.close()
        except BufferError:  # Arrow's threads still hold a piece: unmapped once they let go
            pass
    if out.rows == 0:
        return None
    groups, stamps = out.result()
    return Table(path, out.rows, ncols, groups, stamps, head.header, "," if comma else None)


def _plain(mapped: mmap.mmap, lo: int, hi: int, integer_ns: bool) -> bool:
    """Nothing in bytes ``lo:hi`` that pyarrow would read where the numpy reader declines or
    fails: a byte-order mark (pyarrow drops it at the start of every buffer), a carriage
    return that is not part of a CRLF (pyarrow ends a line there), hexadecimal integers
    (pyarrow's int64 takes ``0x..``)."""
    if mapped[lo : lo + len(_BOM)] == _BOM:
        return False
    if mapped.find(b"\r", lo, hi) >= 0:
        text = mapped[lo:hi]
        if text.count(b"\r") != text.count(b"\r\n"):
            return False
    return not (integer_ns and (mapped.find(b"x", lo, hi) >= 0 or mapped.find(b"X", lo, hi) >= 0))


def _release(mapped: mmap.mmap, done: int, end: int) -> int:
    """Drop the mapped pages of bytes ``done:end`` from this process's memory (they stay in
    the page cache), so its peak holds one piece of the file, not all of it. Returns the new
    ``done``, page-aligned."""
    end -= end % mmap.PAGESIZE
    if end > done and hasattr(mapped, "madvise") and hasattr(mmap, "MADV_DONTNEED"):
        mapped.madvise(mmap.MADV_DONTNEED, done, end - done)
        return end
    return done


def _parsed_ahead(parse, ranges):
    """(lo, hi, parse(lo, hi)) for each byte range in order; the next range is parsed on a
    helper thread while the caller copies this one out, so Arrow's threads are not idle then
    (~10 ms at 80 MB). Closing the generator early waits for that thread."""
    ahead = _Ahead(parse, next(ranges, None))
    try:
        while ahead.range is not None:
            table = ahead.result()
            current, ahead = ahead, _Ahead(parse, next(ranges, None))
            yield (*current.range, table)
            del table
    finally:
        ahead.wait()


class _Ahead:
    """``parse(lo, hi)`` of one byte range on a helper thread; ``range`` None: nothing."""

    def __init__(self, parse, byte_range: tuple[int, int] | None):
        self.range = byte_range
        self._out: list = []
        self._thread = None
        if byte_range is not None:
            self._thread = threading.Thread(target=self._run, args=(parse, *byte_range), daemon=True)
            self._thread.start()

    def _run(self, parse, lo: int, hi: int) -> None:
        try:
            self._out.append((True, parse(lo, hi)))
        except BaseException as e:  # handed to the caller's thread by result()
            self._out.append((False, e))

    def wait(self) -> None:
        if self._thread is not None:
            self._thread.join()

    def result(self):
        self.wait()
        ok, value = self._out.pop()
        if not ok:
            raise value
        return value


def _pieces(mapped: mmap.mmap, start: int, size: int):
    """(lo, hi) byte ranges of about PIECE_BYTES from ``start``, each ending at a line end."""
    lo = start
    while lo < size:
        cut = mapped.find(b"\n", min(lo + PIECE_BYTES, size) - 1)
        hi = size if cut < 0 else cut + 1
        yield lo, hi
        lo = hi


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

    def take(self, piece, integer_ns: bool) -> bool:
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
