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
from contextlib import contextmanager, suppress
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


def local_path(path: str) -> str:
    """The path to open for ``path``: itself for a regular file or a folder (and for one that
    does not exist: its open says so); for a stream, a regular file with all the stream gave,
    read on first use (named with the container's extension when it is a bag or MCAP file, for
    the bag readers). Other binary data is refused at its first 64 KiB, not read to its end."""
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
            container = container_format(first)
            if container is None and binary_head(first):
                raise SlamevalError("binary data, not a text trajectory file (wrong file or format?)", path)
            proc = os.path.isdir("/proc/self/fd") and container is None
            tmp: IO[bytes] = (tempfile.TemporaryFile(prefix="slameval-") if proc
                              else _named_temporary("" if container is None else "." + container))
            if not _keep:  # one cleanup for them all, at exit (the command line's os._exit skips it)
                atexit.register(remove_spooled)
            _keep.append(tmp)
            tmp.write(first)
            shutil.copyfileobj(src, tmp, 1 << 20)
            tmp.flush()
        finally:
            if src is not getattr(sys.stdin, "buffer", None):
                src.close()
    except OSError as e:
        raise SlamevalError(f"cannot read: {e.strerror}", path) from None
    return f"/proc/self/fd/{tmp.fileno()}" if proc else tmp.name


def remove_spooled() -> None:
    """Close and remove the temporary files streams were read into (the command line calls it
    when a command ends, as its fast exit skips ``atexit``, where it is registered too; a later
    read of the same stream would find it read already)."""
    for tmp in _keep:
        tmp.close()
        if isinstance(tmp.name, str):  # a named one (an unnamed one's name is its descriptor)
            with suppress(FileNotFoundError):
                os.unlink(tmp.name)
    _keep.clear()
    _spooled.clear()


SPOOL_PREFIX = "slameval-"  # a stream's named copy: slameval-<pid>-<random><suffix> in the temporary folder
SPOOL_SUFFIXES = (".bag", ".mcap", ".tmp")


def _named_temporary(suffix: str = "") -> IO[bytes]:
    """A named temporary file, removed by :func:`remove_spooled` (a bag reader needs the name's
    extension, or /proc/self/fd cannot reopen an unnamed one). Its name holds this process's id,
    so that the next process that spools removes it when this one was killed (SIGKILL leaves it)."""
    import tempfile

    from slameval.formats.write import sweep

    folder = tempfile.gettempdir()
    sweep(folder, SPOOL_PREFIX, SPOOL_SUFFIXES)
    return tempfile.NamedTemporaryFile(prefix=f"{SPOOL_PREFIX}{os.getpid()}-", suffix=suffix or ".tmp",
                                       dir=folder, delete=False)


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
