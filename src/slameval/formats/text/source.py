"""Where a text table's bytes come from: a regular file is opened where it is; a stream (a pipe,
a FIFO, ``/dev/stdin``, ``<(...)``, ``-`` for standard input) is read once, to its end, into
an unnamed temporary file that every reader then opens by :func:`local_path` (the readers open
a file more than once: the head for the format, the parse, the line numbers of an error). So a
stream is read once per process: its path then stands for what it gave (a FIFO written again
is not read again). And whether a file changed while it was read (:func:`identity`)."""

from __future__ import annotations

import os
import stat
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import IO

from slameval.core.errors import SlamevalError

FIRST_BYTES = 1 << 16  # the first look at a file: what binary detection sees

# the streams read so far: the path as given -> the path of the file holding their bytes
_spooled: dict[str, str] = {}
_keep: list[IO[bytes]] = []  # the temporary files (open: an unnamed one lives as long as its descriptor)


def binary_head(data: bytes) -> bool:
    """Whether the start of a file is binary data: a zero byte in its first 64 KiB, or no UTF-8."""
    return b"\x00" in data[:FIRST_BYTES] or looks_binary(data[:4096])


def looks_binary(head: bytes) -> bool:
    try:
        head.decode("utf-8")
    except UnicodeDecodeError as e:
        return e.start < len(head) - 4  # a multi-byte char cut at the end is fine
    return False


def local_path(path: str) -> str:
    """The path to open for ``path``: itself for a regular file or a folder (and for one that
    does not exist: its open says so); for a stream, a regular file with all the stream gave,
    read on first use. Binary data is refused at its first 64 KiB, not read to its end."""
    got = _spooled.get(path)
    if got is not None:
        return got
    if path != "-":
        try:
            mode = os.stat(path).st_mode
        except OSError:
            return path
        if stat.S_ISREG(mode) or stat.S_ISDIR(mode):
            return path
    _spooled[path] = got = _spool(path)
    return got


def _spool(path: str) -> str:
    import atexit
    import shutil
    import tempfile


    try:
        if path == "-":
            if sys.stdin is None:
                raise SlamevalError("no standard input to read", path)
            src: IO[bytes] = sys.stdin.buffer
        else:
            src = open(path, "rb")  # a FIFO: waits for its writer, as cat does
        try:
            first = src.read(FIRST_BYTES)
            if binary_head(first):
                raise SlamevalError("binary data, not a text trajectory file (wrong file or format?)", path)
            proc = os.path.isdir("/proc/self/fd")
            tmp: IO[bytes] = tempfile.TemporaryFile(prefix="slameval-") if proc else _named_temporary()
            _keep.append(tmp)
            atexit.register(tmp.close)  # (the command line's os._exit closes it too)
            tmp.write(first)
            shutil.copyfileobj(src, tmp, 1 << 20)
            tmp.flush()
        finally:
            if src is not getattr(sys.stdin, "buffer", None):
                src.close()
    except OSError as e:
        raise SlamevalError(f"cannot read: {e.strerror}", path) from None
    return f"/proc/self/fd/{tmp.fileno()}" if proc else tmp.name


def _named_temporary() -> IO[bytes]:
    """A named temporary file, removed at exit (where /proc/self/fd cannot reopen an unnamed one)."""
    import atexit
    import tempfile

    tmp = tempfile.NamedTemporaryFile(prefix="slameval-", delete=False)
    atexit.register(os.unlink, tmp.name)  # registered first: runs after the close
    return tmp


def identity(path: str) -> tuple[int, int, int, int] | None:
    """What changes when a file is written or replaced: its size, modification time, device and
    inode; None for a stream (its copy does not change) and where it cannot be seen (its
    readers then say why)."""
    try:
        st = os.stat(_spooled.get(path, path))
    except OSError:
        return None
    if not (stat.S_ISREG(st.st_mode) or stat.S_ISDIR(st.st_mode)) or path in _spooled:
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
