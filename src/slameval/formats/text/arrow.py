"""Large numeric text tables through pyarrow's CSV reader: C++ on every core, without the GIL.

For the strict common case only: one delimiter (a space, or a comma), the same number of
fields on every line, no comment after the first data line, numbers as pyarrow and
``np.loadtxt`` both read them. Floats are rounded correctly by both, so the values are
bit-identical. Stamps go through Arrow's exact decimal type (nine decimals: nanoseconds), or
int64 for integer nanoseconds, so they are exact too. Anything else, and every error, returns
None: the numpy reader in :mod:`slameval.formats.text` then reads the file and names the bad line.

The file is read into two reused buffers in pieces of ``PIECE_BYTES`` cut at line ends;
each piece is parsed by one call on every core while a helper thread reads the next one and
checks and copies the table before into the column groups the format keeps
(:func:`_pipeline`): memory holds the output and a few pieces, never a whole Arrow table
beside it. The file is not mapped: a mapped file shortened while it is parsed kills the
process (SIGBUS) when its lost pages are touched, and nothing can prevent that; a file read
into buffers just ends sooner, and :func:`slameval.formats.text.read_table` sees that it
changed.
"""

from __future__ import annotations

import itertools
import os
import queue
import threading
from collections.abc import Callable, Iterator
from io import BufferedReader
from typing import TYPE_CHECKING, Any, Generic, TypeVar

import numpy as np

from slameval.formats.text.scan import Layouts, Table, data_start, read_start, scan_head, split
from slameval.formats.text.source import binary_head, local_path

if TYPE_CHECKING:
    import pyarrow as pa

# a piece of the file parsed by one call (on every core: it holds PIECE_BYTES / BLOCK_BYTES
# blocks); small enough that its buffers and tables are reused from malloc, warm
PIECE_BYTES = 4 << 20
BLOCK_BYTES = 1 << 20
_BOM = b"\xef\xbb\xbf"
_T = TypeVar("_T")
_Piece = tuple[bytearray, int]  # a buffer and the length of the piece it holds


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
        read_options=pc.ReadOptions(column_names=names, block_size=BLOCK_BYTES),
        parse_options=pc.ParseOptions(delimiter="," if comma else " ", quote_char=False),
        convert_options=pc.ConvertOptions(
            column_types=types, null_values=[], strings_can_be_null=False, quoted_strings_can_be_null=False
        ),
    )
    sample = head_bytes[start:]
    line_bytes = len(sample) / max(sample.count(b"\n"), 1)
    out = _Output(int((size - start) / line_bytes * 1.1) + 1024, layouts[ncols], stamp_column)

    def parse(got: _Piece) -> pa.Table:
        buf, n = got
        if not _plain(buf, n, integer_ns):
            raise _Decline
        return pc.read_csv(pa.BufferReader(pa.py_buffer(memoryview(buf)[:n])), **options)

    # Arrow's own Ctrl-C handling would cancel the parse and keep the signal from Python's
    # handler (the read then fell back to numpy and ran to its end, the signal lost): without
    # it, the signal reaches Python's handler and stops the read after the current piece.
    # Arrow's default (on) is restored after the read.
    pa.enable_signal_handlers(False)
    try:
        with open(real, "rb") as f:
            if not _pipeline(_Read(f, start, size), parse, lambda piece: out.take(piece, integer_ns)):
                return None
    except (pa.ArrowException, OSError, ValueError, _Decline):
        return None  # every Arrow error: numpy judges
    finally:
        pa.enable_signal_handlers(True)
    if out.rows == 0:
        return None
    groups, stamps = out.result()
    return Table(path, out.rows, ncols, groups, stamps, head.header, "," if comma else None)


def _plain(buf: bytearray, n: int, integer_ns: bool) -> bool:
    """Nothing in the piece ``buf[:n]`` that pyarrow would read where the numpy reader
    declines or fails: a byte-order mark (pyarrow drops it at the start of every buffer), a
    carriage return that is not part of a CRLF (pyarrow ends a line there), hexadecimal
    integers (pyarrow's int64 takes ``0x..``)."""
    if buf[: len(_BOM)] == _BOM:
        return False
    if buf.find(b"\r", 0, n) >= 0:
        text = buf[:n]
        if text.count(b"\r") != text.count(b"\r\n"):
            return False
    return not (integer_ns and (buf.find(b"x", 0, n) >= 0 or buf.find(b"X", 0, n) >= 0))


class _Decline(Exception):
    """What pyarrow's reader does not take as it is (a line longer than a piece, a piece that
    is not :func:`_plain`): the numpy reader judges the file."""


class _Read:
    """The file from ``start`` read (``readinto``) in pieces of about PIECE_BYTES that end at
    line ends: ``pieces`` gives (buffer, n), the piece being ``buffer[:n]``. Two buffers are
    filled in turn: piece k + 1 is read while k is parsed (:func:`_pipeline`), and k + 2 only
    once it is. They are malloc's memory, which the parsed tables and the output arrays then
    reuse; small, so that little memory is touched for the first time (a fresh page costs more
    than reading into a warm one). A file shortened while it is read just ends sooner."""

    def __init__(self, f: BufferedReader, start: int, size: int):
        f.seek(start)
        cap = min(PIECE_BYTES, size - start) + (1 << 16)
        self.pieces = self._pieces(f, cap, [bytearray(cap) for _ in range(2)])

    @staticmethod
    def _pieces(f: BufferedReader, cap: int, bufs: list[bytearray]) -> Iterator[_Piece]:
        carry = bytearray()
        for k in itertools.count():
            buf = bufs[k % len(bufs)]
            buf[: len(carry)] = carry
            n = len(carry)
            with memoryview(buf) as view:
                while n < cap and (got := f.readinto(view[n:])):
                    n += got
            if n < cap:  # the end of the file
                if n:
                    yield buf, n
                return
            cut = buf.rfind(b"\n", 0, n) + 1
            if cut == 0:
                raise _Decline  # a line longer than a piece
            carry = buf[cut:n]
            yield buf, cut


def _pipeline(source: _Read, parse: Callable[[_Piece], _T], take: Callable[[_T], bool]) -> bool:
    """Every piece of ``source`` parsed and taken in order; False as soon as ``take`` gives False.

    Three pieces at once: piece k is parsed by the caller's thread (on every core: Arrow's
    threads, without the GIL), while a helper thread reads k + 1 and takes k - 1. The parse
    stays in the caller's thread: pyarrow's cancellation by SIGINT and SIGTERM works there
    only, and reading with Arrow's threads from another Python thread now and then aborts the
    process at its exit ("terminate called without an active exception", 6 in 100 runs).

    An error of the helper raises here, in the caller's thread; whatever ends the loop (a
    KeyboardInterrupt too), the helper is done with its pieces and stopped before this
    returns, and its waits are Events (robust where an interrupted ``join`` is not), so that
    the cleanup replaces no error on its way."""
    helper = _Worker()
    reading: _Job[_Piece | None] | None = None
    taking: _Job[bool] | None = None
    try:
        helper.start()
        reading = helper.submit(next, source.pieces, None)
        while (piece := reading.result()) is not None:
            reading = helper.submit(next, source.pieces, None)  # into the other buffer
            table = parse(piece)
            del piece
            if taking is not None and not taking.result():
                return False
            taking = helper.submit(take, table)
            del table
        return taking is None or taking.result()
    finally:
        for job in (reading, taking):
            if job is not None:
                job.done.wait()
        helper.close()


class _Job(Generic[_T]):
    """One call made on a :class:`_Worker`: ``done`` is set when it returned or raised."""

    __slots__ = ("done", "_value", "_error")

    def __init__(self) -> None:
        self.done = threading.Event()
        self._value: _T | None = None
        self._error: BaseException | None = None

    def result(self) -> _T:
        self.done.wait()
        error, self._error = self._error, None
        if error is not None:
            try:
                raise error
            finally:
                error = None  # no cycle through the traceback keeping the reader's state alive
        value, self._value = self._value, None
        return value  # type: ignore[return-value]


class _Worker:
    """A helper thread making the calls given to it, one after the other."""

    def __init__(self) -> None:
        self._calls: queue.SimpleQueue[tuple[_Job[Any], Callable[..., Any], tuple[Any, ...]] | None] = \
            queue.SimpleQueue()
        self._thread = threading.Thread(target=self._run, name="slameval-read", daemon=True)
        self._running = threading.Event()

    def start(self) -> None:
        self._thread.start()

    def submit(self, call: Callable[..., _T], *args: Any) -> _Job[_T]:
        job: _Job[_T] = _Job()
        self._calls.put((job, call, args))
        return job

    def _run(self) -> None:
        self._running.set()
        while (item := self._calls.get()) is not None:
            job, call, args = item
            try:
                job._value = call(*args)
            except BaseException as e:  # noqa: BLE001 - handed to the caller's thread by result()
                job._error = e
            finally:
                del item, call, args
                job.done.set()
                del job

    def close(self) -> None:
        """Stop the thread once its calls are made, and wait for it (when it started: one whose
        start was interrupted ends by itself)."""
        self._calls.put(None)
        if self._running.is_set():
            self._thread.join()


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
