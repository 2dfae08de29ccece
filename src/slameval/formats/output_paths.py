"""Writing output files: one policy for every writer, and round-trip float precision.

The policy (:func:`check_paths` before a command reads anything, :func:`atomic_write` for each
file):

* an output never replaces an input: an output that is an input (the same file, through a
  symlink or a hard link too), or a file of an input folder (a ROS 2 bag), or two outputs on
  one file, is an error before any work;
* a regular file (or a missing one) is replaced atomically: the text is written to a file
  no one sees, in the same folder, then renamed over the name, so a reader never sees a
  partial file and a failure (an exception, SIGTERM, SIGKILL, a full disk) leaves the old one;
  through a symlink the link's target is replaced and the link kept;
* anything else that exists (a FIFO, a character device such as ``/dev/null``) is written as a
  stream, never replaced; ``-`` (and ``/dev/stdout``, ``/dev/fd/1``) is the standard output,
  for the outputs that allow it;
* a missing or unwritable folder is an error naming the folder.

The file no one sees is an anonymous ``O_TMPFILE`` where the filesystem has it (nothing is
left after SIGKILL); elsewhere a ``.slameval-<pid>-<random>.tmp`` beside the output, which
the next write into that folder removes once that process is gone.
"""

from __future__ import annotations

import os
import re
import stat
import sys
from collections.abc import Collection, Iterable

import numpy as np

from slameval.core.errors import SlamevalError
from slameval.core.timestamps import ns_to_seconds_text
from slameval.process_state import STATE

STDOUT = "-"
_STDOUT_NAMES = frozenset((STDOUT, "/dev/stdout", "/dev/fd/1", "/proc/self/fd/1"))
_STDERR_NAMES = frozenset(("/dev/stderr", "/dev/fd/2", "/proc/self/fd/2"))
# what an input is read from when it is the standard input: an output must not be its file
_STDIN_NAMES = frozenset((STDOUT, "/dev/stdin", "/dev/fd/0", "/proc/self/fd/0"))
TEMP_PREFIX = ".slameval-"
TEMP_SUFFIX = ".tmp"


def format_rows(
    values: np.ndarray, stamps_ns: np.ndarray | None, ns_integer: bool = False, sep: str = " "
) -> str:
    """Rows of ``repr`` floats (shortest exact round trip), led by the stamp when given."""
    rows = [sep.join(map(repr, r)) for r in values.tolist()]
    if stamps_ns is not None:
        stamp_text = [str(s) for s in stamps_ns.tolist()] if ns_integer else ns_to_seconds_text(stamps_ns)
        rows = [s + sep + r for s, r in zip(stamp_text, rows)]
    return "\n".join(rows) + ("\n" if rows else "")


def safe_filename(s: str) -> str:
    """``s`` as a file name part: runs of characters other than letters, digits, ``_.-`` become ``_``."""
    return re.sub(r"[^A-Za-z0-9_.\-]+", "_", s).strip("_") or "x"


# --------------------------------------------------------------------------- the checks


def is_stdout(path: str) -> bool:
    """``-``, ``/dev/stdout`` and the other names of file descriptor 1."""
    return path in _STDOUT_NAMES


def is_stream(path: str) -> bool:
    """Whether ``path`` is written as a stream (standard output or error, a FIFO, a device)
    rather than as a file replaced whole."""
    if path in _STDOUT_NAMES or path in _STDERR_NAMES:
        return True
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    return not stat.S_ISREG(mode) and not stat.S_ISDIR(mode)


def _named(what: str) -> str:
    return f"{what} " if what else ""


def check_output(path: str, what: str = "", new_folders: Collection[str] = ()) -> os.stat_result | None:
    """Refuse an output ``path`` (the output ``what``, e.g. a flag, names it in the error)
    that cannot be written: a folder, a missing or unwritable folder, an unwritable stream.
    Returns its ``os.stat`` (following symlinks), None when it does not exist yet. Folders in
    ``new_folders`` (absolute paths) are taken as existing: the command creates them first."""
    if not path:
        raise SlamevalError(f"{what} needs a file name" if what else "an output needs a file name")
    if path in _STDOUT_NAMES or path in _STDERR_NAMES:
        return None
    try:
        st: os.stat_result | None = os.stat(path)
    except (FileNotFoundError, NotADirectoryError):
        st = None
    except OSError as e:  # a symlink loop, a folder on the way that cannot be searched
        raise SlamevalError(f"{_named(what)}cannot write: {e.strerror}", path) from None
    if st is not None:
        if stat.S_ISDIR(st.st_mode):
            raise SlamevalError(f"{_named(what)}is a folder; give a file name", path)
        if not stat.S_ISREG(st.st_mode):
            if not os.access(path, os.W_OK):
                raise SlamevalError(f"{_named(what)}cannot write: permission denied", path)
            return st
    target = os.path.realpath(path) if os.path.islink(path) else path
    folder = os.path.dirname(target) or "."
    if new_folders and os.path.abspath(folder) in new_folders:
        return st
    where = f"({what} {path})" if what else f"(to write {path})"
    if not os.path.isdir(folder):
        raise SlamevalError(f"the folder does not exist {where}" if not os.path.lexists(folder)
                            else f"not a folder {where}", folder)
    if not os.access(folder, os.W_OK | os.X_OK):
        raise SlamevalError(f"the folder is not writable {where}", folder)
    return st


def check_folder(path: str, what: str = "") -> str:
    """:func:`check_output` for an output ``path``; returns the folder it goes to."""
    check_output(path, what)
    target = os.path.realpath(path) if os.path.islink(path) else path
    return os.path.dirname(os.path.abspath(target))


def check_paths(inputs: Iterable[tuple[str, str | None]], outputs: Iterable[tuple[str, str | None]], *,
                stdout_ok: Collection[str] = (), new_folders: Collection[str] = ()) -> bool:
    """Check a command's outputs against its inputs and each other, before it reads anything.

    ``inputs`` and ``outputs`` are (name, path) pairs, the name being the flag or argument
    that gave the path (``EST``, ``--save-errors``); a None path is left out. An error
    (:class:`SlamevalError`, exit 2) names the output and its path when it

    * is an input (the same file through symlinks or hard links: same device and inode), or
      an existing file of an input folder (a ROS 2 bag);
    * is the file (or stream) of another output; character devices (``/dev/null``, a
      terminal) may take several;
    * is the standard output (``-``) and its name is not in ``stdout_ok``;
    * cannot be written (:func:`check_output`).

    Returns whether an output goes to the standard output (the command then prints its own
    text to stderr)."""
    existing = []
    for name, path in inputs:
        if not path:
            continue
        try:
            # the standard input (``-``, or one of its names) is whatever file descriptor 0 is
            existing.append((name, path, os.fstat(0) if path in _STDIN_NAMES else os.stat(path)))
        except OSError:
            pass  # a missing input is its reader's error (a closed stdin: nothing to overwrite)
    seen: dict[object, str] = {}
    to_stdout = False
    new_folders = {os.path.abspath(f) for f in new_folders}
    for what, path in outputs:
        if path is None:
            continue
        key: object
        if path in _STDOUT_NAMES:
            if what not in stdout_ok:
                raise SlamevalError(f"{what} cannot write to the standard output; give a file name", path)
            key, to_stdout = ("std", "the standard output"), True
        elif path in _STDERR_NAMES:
            key = ("std", "the standard error")
        else:
            st = check_output(path, what, new_folders)
            if st is None:
                key = os.path.realpath(path)
            else:
                key = (st.st_dev, st.st_ino)
                if stat.S_ISCHR(st.st_mode):
                    key = None  # a device (/dev/null, a terminal) is a stream: writing it replaces nothing
                else:
                    _refuse_input(what, path, st, existing)
            if key is None:
                continue
        if key in seen:
            both = f"{seen[key]} and {what}"
            if isinstance(key, tuple) and key[0] == "std":
                raise SlamevalError(f"{both} both write to {key[1]}; give one of them a file name", path)
            raise SlamevalError(f"{both} write the same file; give each its own path", path)
        seen[key] = what
    return to_stdout


def _refuse_input(what: str, path: str, st: os.stat_result,
                  inputs: list[tuple[str, str, os.stat_result]]) -> None:
    folder_st: os.stat_result | None = None
    for name, in_path, in_st in inputs:
        if (in_st.st_dev, in_st.st_ino) == (st.st_dev, st.st_ino):
            same = "" if in_path == path else f" ({in_path}, the same file)"
            raise SlamevalError(f"{what} is the input {name}{same}; an output never replaces an input", path)
        if stat.S_ISDIR(in_st.st_mode):
            if folder_st is None:
                folder_st = os.stat(os.path.dirname(os.path.realpath(path)))
            if (in_st.st_dev, in_st.st_ino) == (folder_st.st_dev, folder_st.st_ino):
                raise SlamevalError(f"{what} is a file of the input folder {name} ({in_path}); an output never "
                                    "replaces an input", path)


# --------------------------------------------------------------------------- writing


def atomic_write(path: str, text: str | bytes) -> None:
    """Write ``text`` to the output ``path`` by the policy of this module: a regular (or
    missing) file is replaced atomically, through a symlink its target; a FIFO or a device is
    written as a stream; ``-`` is the standard output. A failure to write is a
    :class:`SlamevalError`; an exception of any kind (KeyboardInterrupt, SIGTERM made an
    exception) leaves no temporary file and the old file in place."""
    if path in _STDOUT_NAMES or path in _STDERR_NAMES:
        _write_std(sys.stdout if path in _STDOUT_NAMES else sys.stderr, text)
        return
    st = check_output(path)
    data = text.encode("utf-8") if isinstance(text, str) else text
    try:
        if st is not None and not stat.S_ISREG(st.st_mode):
            fd = os.open(path, os.O_WRONLY | os.O_NOCTTY | getattr(os, "O_CLOEXEC", 0))
            try:
                _write_all(fd, data)
            finally:
                os.close(fd)
            return
        target = os.path.realpath(path) if os.path.islink(path) else path
        _replace(target, data, stat.S_IMODE(st.st_mode) if st is not None else None)
    except SlamevalError:
        raise
    except OSError as e:
        raise SlamevalError(f"cannot write: {e.strerror or e}", path) from None


def _write_std(stream, text: str | bytes) -> None:
    """Write all of ``text`` to the standard ``stream``, through its bytes buffer piece by
    piece: a buffered write that a closed pipe cuts short returns the bytes written and drops
    the error (the rest would be lost silently, and the command would say it wrote it all); the
    next piece then raises BrokenPipeError, the quiet end of ``| head``."""
    data = text.encode(getattr(stream, "encoding", None) or "utf-8", getattr(stream, "errors", None) or "strict") \
        if isinstance(text, str) else text
    stream.flush()
    buffer = stream.buffer
    view = memoryview(data)
    while view:
        view = view[buffer.write(view):]
    stream.flush()


def _write_all(fd: int, data: bytes) -> None:
    """Write all of ``data`` to ``fd`` (a pipe may take less per call)."""
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]


def _replace(target: str, data: bytes, mode: int | None) -> None:
    """Replace the regular file ``target`` (or create it) with ``data``, atomically; ``mode``:
    the permissions of the file replaced (a new file gets 0o666 less the umask)."""
    folder = os.path.dirname(target) or "."
    sweep(folder)
    if STATE.temporary.anonymous:
        try:
            fd = os.open(folder, os.O_TMPFILE | os.O_WRONLY | os.O_CLOEXEC, 0o666)
        except OSError:
            pass  # this filesystem has no O_TMPFILE (EOPNOTSUPP; EISDIR on old kernels): a named one
        else:
            try:
                _write_all(fd, data)
                if mode is not None:
                    os.fchmod(fd, mode)
                if _publish(fd, target, folder, mode is None):
                    return
                STATE.temporary.anonymous = False  # no /proc, or linkat refused: named temporary files from now on
            finally:
                os.close(fd)
    fd, tmp = _named_temp(folder)
    try:
        try:
            _write_all(fd, data)
            if mode is not None:
                os.fchmod(fd, mode)
        finally:
            os.close(fd)
        os.replace(tmp, target)
    except BaseException:
        _unlink_quietly(tmp)
        raise


def _publish(fd: int, target: str, folder: str, new: bool) -> bool:
    """Give the anonymous file ``fd`` the name ``target``: linked there directly when there
    was no file, else linked to a temporary name renamed over it. False when links from
    /proc/self/fd do not work here."""
    source = f"/proc/self/fd/{fd}"
    # os.link calls link(2), which does not follow /proc's link, unless a dir fd is given:
    # then linkat(2) with AT_SYMLINK_FOLLOW (the fd is ignored for an absolute source)
    if new:
        try:
            os.link(source, target, src_dir_fd=fd)
            return True
        except FileExistsError:
            pass  # made meanwhile: replace it
        except OSError:
            return False
    while True:
        tmp = _temp_name(folder)
        try:
            os.link(source, tmp, src_dir_fd=fd)
            break
        except FileExistsError:
            continue
        except OSError:
            return False
    try:
        os.replace(tmp, target)
    except BaseException:
        # only our own link: same inode as fd
        try:
            if os.path.samestat(os.lstat(tmp), os.fstat(fd)):
                os.unlink(tmp)
        except OSError:
            pass
        raise
    return True


def _temp_name(folder: str) -> str:
    return os.path.join(folder, f"{TEMP_PREFIX}{os.getpid()}-{os.urandom(4).hex()}{TEMP_SUFFIX}")


def _named_temp(folder: str) -> tuple[int, str]:
    while True:
        tmp = _temp_name(folder)
        try:
            return os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0), 0o666), tmp
        except FileExistsError:
            continue


def _unlink_quietly(path: str) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError):
        return True  # someone else's process; a name that is not a pid: leave it
    return True


def sweep(folder: str, prefix: str = TEMP_PREFIX, suffixes: tuple[str, ...] = (TEMP_SUFFIX,)) -> list[str]:
    """Remove the temporary files ``<prefix><pid>-*<suffix>`` in ``folder`` (by default the
    outputs' ``.slameval-<pid>-*.tmp``) left by processes that are gone (killed while writing);
    once per folder, prefix and process. Returns their paths."""
    key = (os.path.abspath(folder), prefix)
    if key in STATE.temporary.swept or os.name != "posix":
        return []
    STATE.temporary.swept.add(key)
    removed = []
    try:
        entries = os.scandir(folder)
    except OSError:
        return []
    me = os.getpid()
    with entries:
        for entry in entries:
            name = entry.name
            if not (name.startswith(prefix) and name.endswith(suffixes)):
                continue
            pid_text = name[len(prefix):].split("-", 1)[0]
            if not pid_text.isdigit() or int(pid_text) in (0, me) or _alive(int(pid_text)):
                continue
            try:
                os.unlink(entry.path)
                removed.append(entry.path)
            except OSError:
                pass
    return removed
