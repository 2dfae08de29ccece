"""Reading a topic's messages from indexed, chunked MCAP files through the chunk and message
indexes of the summary section, gathered with numpy; the ``mcap`` package reads the same
messages 5 to 60 times slower (perf/bench_mcap.py, perf/RESULTS.md), so it is not used. The file
is read by offset, never mapped."""

from __future__ import annotations

import os
import struct
import zlib
from pathlib import Path
from typing import Any, BinaryIO, overload

import numpy as np

from slameval.formats.bag_messages import SerializedMessages

_MCAP_MAGIC = b"\x89MCAP0\r\n"


def read_mcap_topic(files: list[Path], topic: str) -> SerializedMessages | None:
    """The messages of ``topic`` from indexed, chunked MCAP files, found through the chunk and
    message indexes of the summary section and gathered with numpy; None when a file lacks
    those indexes (then rosbags scans it). Memory: the summary and one chunk at a time are
    read (by offset, not mapped: a mapped file shortened while it is read kills the process),
    one chunk is decompressed at a time, and only the topic's message bytes are kept."""
    parts: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
    base = 0
    for path in files:
        with open(path, "rb") as f:
            got = _mcap_file(ByOffset(f), topic)
        if got is None:
            return None
        for buf, st, ln, tm in got:
            parts.append((buf, st + base, ln, tm))
            base += buf.size
    if not parts:
        empty = np.zeros(0, np.int64)
        return SerializedMessages(np.zeros(0, np.uint8), empty, empty, empty)
    st, ln, tm = (np.concatenate([p[i] for p in parts]) for i in (1, 2, 3))
    order = np.argsort(tm, kind="stable")  # record-time order, ties in file order (as rosbags)
    return SerializedMessages(np.concatenate([p[0] for p in parts]), st[order], ln[order], tm[order])


class ByOffset:
    """A file's bytes by offset (``data[i]``, ``data[a:b]``, ``len``), each read when asked for
    (os.pread): a file shortened meanwhile gives short reads, which the checks of
    :func:`_mcap_file` decline, never a signal."""

    def __init__(self, f: BinaryIO):
        self.fd = f.fileno()
        self.size = os.fstat(self.fd).st_size

    def __len__(self) -> int:
        return self.size

    @overload
    def __getitem__(self, key: int) -> int: ...

    @overload
    def __getitem__(self, key: slice) -> bytes: ...

    def __getitem__(self, key: int | slice) -> int | bytes:
        if isinstance(key, slice):
            start, stop, _ = key.indices(self.size)
            return os.pread(self.fd, max(stop - start, 0), start)
        got = os.pread(self.fd, 1, key + self.size if key < 0 else key)
        if not got:
            raise IndexError(key)
        return got[0]

    def unpack(self, fmt: str, offset: int) -> tuple[Any, ...]:
        return struct.unpack(fmt, self[offset:offset + struct.calcsize(fmt)])


def _mcap_file(data: ByOffset, topic: str) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] | None:
    """[(message bytes, starts, lengths, log times), ...] per chunk holding ``topic``, from
    the MCAP file ``data``; None when the file is not indexed that way.

    Records: opcode u8, length u64, body. Footer (0x02): summary_start u64, ...; in the
    summary, Channel (0x04): id u16, schema u16, topic string, ...; ChunkIndex (0x08): start and
    end time, chunk offset, chunk length, {channel u16: message index offset u64}, ...; Chunk
    (0x06): times, uncompressed size u64, crc u32, compression string, records (u64 + bytes);
    MessageIndex (0x07): channel u16, [(log time u64, record offset u64)]; Message (0x05):
    channel u16, sequence u32, log time u64, publish time u64, data.
    """
    size = len(data)
    if size < 8 + 9 + 20 + 8 or data[:8] != _MCAP_MAGIC or data[size - 8:] != _MCAP_MAGIC:
        return None
    footer = size - 8 - 29
    if data[footer] != 0x02:
        return None
    summary_start, summary_offset_start = data.unpack("<QQ", footer + 9)
    if summary_start == 0:
        return None
    summary = data[summary_start:summary_offset_start or footer]  # read at once: many small records
    channels: set[int] = set()
    chunks: list[tuple[int, int, dict[int, int]]] = []
    pos = 0
    while pos < len(summary):
        op, ln = summary[pos], struct.unpack_from("<Q", summary, pos + 1)[0]
        body = pos + 9
        if op == 0x04:
            cid, _, tlen = struct.unpack_from("<HHI", summary, body)
            if summary[body + 8:body + 8 + tlen].decode() == topic:
                channels.add(cid)
        elif op == 0x08:
            c_start, c_len, mlen = struct.unpack_from("<QQI", summary, body + 16)
            chunks.append((c_start, c_len, dict(struct.iter_unpack("<HQ", summary[body + 36:body + 36 + mlen]))))
        pos = body + ln
    if not chunks and channels:
        return None  # messages outside chunks: not indexed this way
    out = []
    for c_start, c_len, entries in sorted(chunks):
        if not entries:
            return None  # a chunk without message indexes
        ours = sorted(channels & entries.keys())
        if not ours:
            continue
        record = memoryview(data[c_start:c_start + 9 + c_len])  # the chunk record, in one read
        if len(record) != 9 + c_len or record[0] != 0x06:
            return None
        usize, crc, clen = struct.unpack_from("<QII", record, 9 + 16)
        compression = bytes(record[9 + 32:9 + 32 + clen]).decode()
        (rlen,) = struct.unpack_from("<Q", record, 9 + 32 + clen)
        rstart = 9 + 40 + clen
        records = _decompress(record[rstart:rstart + rlen], compression, usize)
        if len(records) != usize or (crc and zlib.crc32(records) != crc):
            return None
        chunk = np.frombuffer(records, dtype=np.uint8)
        offs = []
        for cid in ours:
            mi = entries[cid]
            head = data[mi:mi + 15]  # opcode, record length, channel, byte length of the pairs
            if len(head) != 15 or head[0] != 0x07:
                return None
            (n_bytes,) = struct.unpack_from("<I", head, 11)
            pairs = np.frombuffer(data[mi + 15:mi + 15 + n_bytes], dtype="<u8").reshape(-1, 2)
            offs.append(pairs[:, 1].astype(np.int64))
        off = np.sort(np.concatenate(offs))
        if off.size == 0:
            continue
        if off[0] < 0 or off[-1] + 31 > chunk.size or (chunk[off] != 0x05).any():
            return None
        rec_len = _le(chunk, off + 1, 8)
        if not np.isin(_le(chunk, off + 9, 2), ours).all():
            return None
        if (off + 9 + rec_len > chunk.size).any() or (rec_len < 22).any():
            return None
        starts, lengths = off + 31, rec_len - 22
        packed = np.zeros(starts.size, dtype=np.int64)  # keep only the topic's bytes
        np.cumsum(lengths[:-1], out=packed[1:])
        if (lengths == lengths[0]).all():  # one message size: gather whole rows
            mine = np.lib.stride_tricks.sliding_window_view(chunk, int(lengths[0]))[starts].ravel()
        else:
            mine = chunk[np.repeat(starts - packed, lengths) + np.arange(int(lengths.sum()))]
        out.append((mine, packed, lengths, _le(chunk, off + 15, 8)))
    return out


def _le(buf: np.ndarray, pos: np.ndarray, nbytes: int) -> np.ndarray:
    """Little-endian unsigned integers of ``nbytes`` bytes at each ``pos`` (int64)."""
    out = np.zeros(pos.shape, dtype=np.int64)
    for j in range(nbytes):
        out |= buf[pos + j].astype(np.int64) << (8 * j)
    return out


def _decompress(data: memoryview, compression: str, size: int) -> bytes | memoryview:
    if compression == "":
        return data
    if compression == "zstd":
        try:
            from compression import zstd  # type: ignore[import-not-found]  # Python >= 3.14; mypy checks 3.10
        except ImportError:
            from backports import zstd
        return zstd.decompress(data)
    if compression == "lz4":
        from lz4.frame import decompress

        return decompress(data)
    raise ValueError(f"unknown MCAP chunk compression {compression!r}")
