"""Where a text table's bytes come from: a regular file is opened where it is; a stream (a pipe,
a FIFO, ``/dev/stdin``, ``<(...)``, ``-`` for standard input) is read once, to its end, into
an unnamed temporary file that every reader then opens by :func:`local_path` (the readers open
a file more than once: the head for the format, the parse, the line numbers of an error). So a
stream is read once per process: its path then stands for what it gave (a FIFO written again
is not read again). And whether a file changed while it was read (:func:`identity`)."""

from __future__ import annotations

import atexit
import os
import stat
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import IO

from slameval.core.errors import SlamevalError
from slameval.formats.output_paths import sweep
from slameval.process_state import STATE

FIRST_BYTES = 1 << 16  # the first look at a file: what binary detection sees
PIECE_BYTES = 1 << 22  # untrusted files are read in pieces of 4 MiB: bounded memory, signals heard between
# the largest input read: a trajectory (as a file or a stream) of at most 16 GiB (~200M TUM poses) and
# a document (a results, config or transform file) of at most 1 GiB; a stream that does not end
# (/dev/zero, /dev/urandom, an endless pipe) is refused there, not read until memory runs out
MAX_TRAJECTORY_BYTES = 16 << 30
MAX_DOCUMENT_BYTES = 1 << 30


def read_document(path: str, what: str, limit: int = MAX_DOCUMENT_BYTES) -> bytes:
    """The bytes of the (untrusted) document ``path`` — a results, config or transform file —
    read in pieces (Ctrl-C and SIGTERM are heard between them) and refused at a zero byte (no
    text has one) or beyond ``limit`` bytes (an endless stream ends there). ``what`` names it in
    the message. OSError
    is left to the caller (not found, a folder, no permission: it words those)."""
    out = bytearray()
    with open(path, "rb") as f:
        while piece := f.read(PIECE_BYTES):
            zero = piece.find(b"\x00")
            if zero >= 0:  # no text document holds one: /dev/zero, /dev/urandom, a binary file
                raise SlamevalError(f"binary data (a zero byte at byte {len(out) + zero}): not {what}", path)
            out += piece
            if len(out) > limit:
                raise SlamevalError(f"more than {limit >> 20} MiB: not {what} (a device, or a stream that does not "
                                    "end?)", path)
    return bytes(out)


BINARY_HEAD = "binary data, not a text trajectory file (wrong file or format?)"


def refuse_binary(path: str, real: str) -> None:
    """Refuse a text trajectory file (``real`` its local path) with a NUL byte anywhere, past its
    first FIRST_BYTES at the line it is on, reading it in pieces (bounded memory): one after a
    valid head (``truncate -s``)
    would otherwise be parsed, and diagnosed line by line, at the cost of the whole file."""
    with open(real, "rb") as f:
        offset = 0
        while piece := f.read(PIECE_BYTES if offset else FIRST_BYTES):  # the head first: a small read
            k = piece.find(b"\x00")
            if k >= 0 and offset + k < FIRST_BYTES:  # in the head: as binary_head says it
                raise SlamevalError(BINARY_HEAD, path)
            if k >= 0:
                raise SlamevalError(f"binary data (a zero byte at byte {offset + k}), not a text trajectory file "
                                    "(wrong file, or one cut short and padded?)", path, _line_at(real, offset + k))
            offset += len(piece)


def _line_at(real: str, offset: int) -> int:
    """The 1-based line of byte ``offset`` of the file ``real`` (counted in pieces)."""
    lines, done = 1, 0
    with open(real, "rb") as f:
        while done < offset and (piece := f.read(min(PIECE_BYTES, offset - done))):
            lines += piece.count(b"\n")
            done += len(piece)
    return lines


def binary_head(data: bytes) -> bool:
    """Whether the start of a file is binary data: a zero byte in its first 64 KiB, or no UTF-8."""
    return b"\x00" in data[:FIRST_BYTES] or looks_binary(data[:4096])


def looks_binary(head: bytes) -> bool:
    try:
        head.decode("utf-8")
    except UnicodeDecodeError as e:
        return e.start < len(head) - 4  # a multi-byte char cut at the end is fine
    return False


# the first bytes of the binary containers a stream may carry: a ROS 1 bag, an MCAP file
CONTAINER_MAGIC = {b"#ROSBAG V2.0\n": "bag", b"\x89MCAP": "mcap"}


def container_format(head: bytes) -> str | None:
    """'bag' or 'mcap' when ``head`` (a file's first bytes) starts as that container does."""
    return next((fmt for magic, fmt in CONTAINER_MAGIC.items() if head.startswith(magic)), None)


def container_of(path: str) -> str | None:
    """:func:`container_format` of the file (or stream) ``path``; None when it cannot be read."""
    try:
        with open(local_path(path), "rb") as f:
            return container_format(f.read(16))
    except OSError:
        return None


_FILE_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
               (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISSOCK, "a socket"))


def special_file_kind(path: str) -> str | None:
    """What ``path`` is when it exists but is not a regular file (through symlinks): "a
    directory", "a character device" (``/dev/null``, ``/dev/zero``), "a block device", "a FIFO
    (named pipe)", "a socket"; None for a regular file or a path that does not exist."""
    try:
        mode = os.stat(path).st_mode
    except (OSError, ValueError):
        return None
    return next((kind for test, kind in _FILE_KINDS if test(mode)), None)


def local_path(path: str) -> str:
    """The path to open for ``path``: itself for a regular file or a folder (and for one that
    does not exist: its open says so); for a stream, a regular file with all the stream gave,
    read on first use (named with the container's extension when it is a bag or MCAP file, for
    the bag readers). Other binary data is refused at its first 64 KiB, not read to its end."""
    got = STATE.spooled.paths.get(path)
    if got is not None:
        return got
    if path != "-":
        try:
            mode = os.stat(path).st_mode
        except OSError:
            return path
        if stat.S_ISREG(mode) or stat.S_ISDIR(mode):
            return path
    STATE.spooled.paths[path] = got = _spool(path)
    return got


def _spool(path: str) -> str:
    import tempfile  # ~5 ms (shutil, random): only when a stream is read


    try:
        if path == "-":
            if sys.stdin is None:
                raise SlamevalError("no standard input to read", path)
            src: IO[bytes] = sys.stdin.buffer
        else:
            src = open(path, "rb")  # a FIFO: waits for its writer, as cat does
        try:
            first = src.read(FIRST_BYTES)
            container = container_format(first)
            if container is None and binary_head(first):
                raise SlamevalError(BINARY_HEAD, path)
            proc = os.path.isdir("/proc/self/fd") and container is None
            tmp: IO[bytes] = (tempfile.TemporaryFile(prefix="slameval-") if proc
                              else _named_temporary("" if container is None else "." + container))
            if not STATE.spooled.files:  # one cleanup for them all, at exit (the command line's at its end)
                atexit.register(STATE.spooled.remove)
            STATE.spooled.files.append(tmp)
            tmp.write(first)
            copied = len(first)
            while piece := src.read(PIECE_BYTES):  # in pieces: a signal is heard, a zero byte refused at once
                if container is None and (k := piece.find(b"\x00")) >= 0:
                    raise SlamevalError(f"binary data (a zero byte at byte {copied + k}), not a text trajectory "
                                        "stream", path)
                copied += len(piece)
                if copied > MAX_TRAJECTORY_BYTES:
                    raise SlamevalError(f"the stream gave more than {MAX_TRAJECTORY_BYTES >> 30} GiB: not a "
                                        "trajectory (a device, or a stream that does not end?)", path)
                tmp.write(piece)
            tmp.flush()
        finally:
            if src is not getattr(sys.stdin, "buffer", None):
                src.close()
    except OSError as e:
        raise SlamevalError(f"cannot read: {e.strerror}", path) from None
    return f"/proc/self/fd/{tmp.fileno()}" if proc else tmp.name


SPOOL_PREFIX = "slameval-"  # a stream's named copy: slameval-<pid>-<random><suffix> in the temporary folder
SPOOL_SUFFIXES = (".bag", ".mcap", ".tmp")


def _named_temporary(suffix: str = "") -> IO[bytes]:
    """A named temporary file, removed by ``STATE.spooled.remove`` (a bag reader needs the name's
    extension, or /proc/self/fd cannot reopen an unnamed one). Its name holds this process's id,
    so that the next process that spools removes it when this one was killed (SIGKILL leaves it)."""
    import tempfile


    folder = tempfile.gettempdir()
    sweep(folder, SPOOL_PREFIX, SPOOL_SUFFIXES)
    return tempfile.NamedTemporaryFile(prefix=f"{SPOOL_PREFIX}{os.getpid()}-", suffix=suffix or ".tmp",
                                       dir=folder, delete=False)


def identity(path: str) -> tuple[int, int, int, int] | None:
    """What changes when a file is written or replaced: its size, modification time, device and
    inode; None for a stream (its copy does not change) and where it cannot be seen (its
    readers then say why)."""
    try:
        st = os.stat(STATE.spooled.paths.get(path, path))
    except OSError:
        return None
    if not (stat.S_ISREG(st.st_mode) or stat.S_ISDIR(st.st_mode)) or path in STATE.spooled.paths:
        return None
    return st.st_size, st.st_mtime_ns, st.st_dev, st.st_ino


@contextmanager
def unchanged(path: str) -> Iterator[None]:
    """The reading of ``path`` in the block: an error, ``FILE: changed while reading``, when
    its :func:`identity` after differs from before (whatever the block gave or raised: an
    error from a file cut short is that error)."""
    before = identity(path)
    try:
        yield
    except SlamevalError:
        if before is not None and identity(path) != before:
            raise _changed(path) from None
        raise
    if before is not None and identity(path) != before:
        raise _changed(path)


def _changed(path: str) -> SlamevalError:
    return SlamevalError("changed while reading (is it still being written?); read it again once it is "
                         "complete", path)
