"""The vectorised numpy reader: the file in chunks of whole lines, each parsed by
:mod:`.fastfloat` (in worker threads for big files: numpy releases the GIL), or by np.loadtxt
when it declines; a file with an error is read again by the loadtxt path, which names it."""

from __future__ import annotations

import io
import os
import warnings
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, BinaryIO

import numpy as np

from slameval.formats.text.fastfloat import PAD, Chunk, fast_values, stamps_of_tokens
from slameval.formats.text.scan import NS_DIGITS, Parsed, data_start, scan_head, split
from slameval.formats.text.source import binary_head, local_path

if TYPE_CHECKING:
    from concurrent.futures import Future, ThreadPoolExecutor


_CHUNK = 1 << 19  # bytes of text per chunk: its temporaries stay in the caches and are reused
_THREADS_FROM = 4 << 20  # files this large are parsed on worker threads


class _Bail(Exception):
    """The fast reader cannot give the loadtxt path's result for this file."""


# a chunk the fast parser declined, and its rows of the output: np.loadtxt reads it
_Declined = tuple[bytes, np.ndarray]


def read_fast(path: str, columns: tuple[int, ...], stamp_column: bool, ns_digits: int = NS_DIGITS) -> Parsed | None:
    """The table, or None when the loadtxt path must read this file (as for every error)."""
    try:
        f = open(local_path(path), "rb")
    except OSError:
        return None
    try:
        with f:
            return _read_chunks(f, path, columns, stamp_column, ns_digits)
    except (_Bail, OSError, ValueError, OverflowError, MemoryError):
        return None


def _read_chunks(f: BinaryIO, path: str, columns: tuple[int, ...], stamp_column: bool, ns_digits: int) -> Parsed | None:
    first = f.read(_CHUNK)
    if binary_head(first):
        return None
    more = len(first) == _CHUNK
    scan = first if more else first + b"\n"
    head = scan_head(scan)
    start = data_start(scan)
    if head.first_data is None or start is None:
        return None
    comma = b"," in head.first_data
    ncols = len(split(head.first_data, "," if comma else None))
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
    return Parsed(path, values, stamps, head.header, "," if comma else None)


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

    def slot(self, lines: int, wait: Callable[[], None]) -> np.ndarray:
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


def _parse_all(f: BinaryIO, text: bytes, more: bool, ncols: int, comma: bool, stamps: bool,
               pool: ThreadPoolExecutor | None, workers: int, rows: _Rows) -> list[Chunk]:
    """Parse ``text`` and the rest of ``f`` chunk by chunk; the rows go to ``rows``, the chunks
    (with their stamps) are returned in order."""
    pad = bytes(PAD)
    pending: list[tuple[Future[Chunk | _Declined], int]] = []
    out: list[Chunk] = []

    def collect(res: Chunk | _Declined, index: int) -> None:
        if isinstance(res, tuple):  # declined by the fast parser: np.loadtxt reads it
            buf, view = res
            res = _chunk_loadtxt(buf, ncols, comma, stamps)
            if res.values.shape[0] > view.shape[0]:
                raise _Bail
            view[: res.values.shape[0]] = res.values
        n = res.values.shape[0]
        rows.spans[index] = (rows.spans[index][0], n)
        del res.values  # the rows are in ``rows``: the chunk's copy goes
        if n:
            out.append(res)

    def drain() -> None:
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


def _chunk_loadtxt(buf: bytes, ncols: int, comma: bool, stamps: bool) -> Chunk:
    """A chunk that the fast parser declined, read as the loadtxt path reads whole files."""
    text = buf[PAD:-PAD]
    options: dict[str, Any] = dict(comments=("#", "%"), delimiter="," if comma else None, encoding="utf-8")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # comments only: no data
        values = np.loadtxt(io.BytesIO(text), dtype=np.float64, ndmin=2, **options)
        if values.size == 0:
            return Chunk(np.zeros((0, ncols)))
        if values.shape[1] != ncols or not np.isfinite(values).all():
            raise _Bail
        chunk = Chunk(values)
        if stamps:
            tokens = np.loadtxt(io.BytesIO(text), dtype="S40", usecols=0, ndmin=1, **options)
            stamps_of_tokens(chunk, np.atleast_1d(tokens))
    return chunk


def _join_stamps(chunks: list[Chunk], ns_digits: int) -> np.ndarray:
    """The stamp column as stamps_from_tokens makes it from the whole file's fields."""
    if all(c.integral for c in chunks) and chunks[0].first_len >= ns_digits:
        if any(c.ints is None for c in chunks):
            raise _Bail
        return np.concatenate([c.ints for c in chunks])
    if not all(c.ns_ok for c in chunks):
        raise _Bail  # the loadtxt path names the bad stamp
    return np.concatenate([c.ns for c in chunks])


def _chunk_fast(buf: bytes, ncols: int, comma: bool, stamps: bool, view: np.ndarray) -> Chunk | _Declined:
    """Parse one padded chunk into ``view`` (its rows of the output); (buf, view) when
    np.loadtxt must read it instead."""
    try:
        with np.errstate(all="ignore"):  # garbage in lanes that are then overwritten
            res = fast_values(buf, ncols, comma, stamps)
        if res is None or res.values.shape[0] > view.shape[0]:
            return buf, view
        view[: res.values.shape[0]] = res.values
    except Exception:  # noqa: BLE001 - whatever happened, np.loadtxt reads this chunk
        return buf, view
    return res
