"""Process-level start-up settings of the command line: what the console script sets for its
own process before a command runs (never the library on its own): one OpenBLAS thread,
the garbage collector's threshold, the standard streams, the signals; and its immediate
exit. Each speed setting is kept for its measured gain (said beside it),
at least 5 % of a command.

Signals (:func:`handle_signals`): SIGINT, SIGTERM and SIGHUP end a command with exit status
128 + N and one line on stderr (``slameval: error: interrupted``, ``... terminated by
SIGTERM``), never a traceback and never swallowed. Until a command runs (the imports, the
parser) and once it has returned, there is nothing to clean up and the process exits at
once; while it runs, the signal is raised in the main thread (KeyboardInterrupt for SIGINT,
:class:`Terminated` for the others) so that every ``finally`` and ``except BaseException``
(temporary files, the history database, the worker processes) cleans up. A second signal
during that cleanup exits at once. Whatever exception the first one turns into on its way
(an import inside numpy reports it as an ImportError), and even if some code catches it and
carries on, the command's status is the signal's.

The standard output (:func:`settle_streams`): a closed or failing one (``>&-``, ``>
/dev/full``) is :class:`OutputError`, which the command line reports as ``slameval: error:
cannot write the output: ...`` with exit 2; a closed pipe (``| head``) stays a quiet end.
"""

from __future__ import annotations

import errno
import gc
import os
import signal
import sys
from typing import Any, NoReturn

SIGINT: int = signal.SIGINT
SIGTERM: int = signal.SIGTERM
SIGHUP: int | None = getattr(signal, "SIGHUP", None)
_NAMES = {SIGINT: "SIGINT", SIGTERM: "SIGTERM", SIGHUP: "SIGHUP"}


def settle_process() -> None:
    """Before numpy is imported (``import slameval`` is lazy):

    OpenBLAS gets one thread unless the user chose otherwise: the threads it starts when numpy
    is imported spin for ~0.1 s waiting for work, taking a core from the file parse, and no
    command does matrix work large enough to gain from them.

    The cyclic garbage collector is off for the one-shot commands: they end before their
    cycles matter, and would spend their time re-scanning the objects of numpy's and our
    imports; ``bench``, which runs for long, keeps it (after 100,000 new objects, not 700).

    The signals end the command with one line (:func:`handle_signals`); the standard streams are checked
    (:func:`settle_streams`)."""
    handle_signals()
    # measured (perf/ data, ape --align se3, best of 15 interleaved): 1.33x faster at 2k poses, 1.35x at 100k
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    # measured (perf/ data, ape 2k poses, 12 interleaved runs under load): off 1.13x faster wall than
    # a threshold of 100,000 (best 238 against 283 ms); the threshold 1.05x less CPU than the default
    if sys.argv[1:2] == ["bench"]:
        gc.set_threshold(100_000)
    else:
        gc.disable()
    settle_streams()


# --------------------------------------------------------------------------------------
# signals


class Terminated(BaseException):
    """SIGTERM or SIGHUP, raised in the main thread while a command runs (as SIGINT is a
    KeyboardInterrupt), so that its cleanup runs; not an Exception, so nothing that handles
    errors takes it for one."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum

    def __str__(self) -> str:
        return f"terminated by {signal_name(self.signum)}"


_installed = False
_raising = False  # while a command runs: the signal is raised; else the process exits at once
_received = 0  # the first of SIGINT / SIGTERM / SIGHUP this process got (0: none)


def signal_name(signum: int) -> str:
    return _NAMES.get(signum) or f"signal {signum}"


def signal_line(signum: int) -> str:
    """The one line a command ended by ``signum`` prints."""
    return "slameval: error: " + ("interrupted" if signum == SIGINT else f"terminated by {signal_name(signum)}")


def received() -> int:
    """The signal that ended (or is ending) this command, 0 when none came; always 0 unless
    :func:`handle_signals` installed the handlers (the console script, not the library)."""
    return _received


def handle_signals() -> None:
    """Install the handlers of SIGINT, SIGTERM and SIGHUP, leaving alone a signal the parent
    process set to be ignored (``nohup``; SIGINT of a background job). Once per process, from
    the main thread; the handlers start in the exit-at-once mode (:func:`arm` raises)."""
    global _installed
    if _installed:
        return
    _installed = True
    for signum in (SIGINT, SIGTERM, SIGHUP):
        if signum is None:
            continue
        try:
            current = signal.getsignal(signum)
            # the default, or the early exit slameval/__init__ installed for the console script
            if current in (signal.SIG_DFL, signal.default_int_handler) or \
                    getattr(current, "__name__", "") == "_early_exit":
                signal.signal(signum, _on_signal)
                _handled.append(signum)
        except (OSError, ValueError):  # not the main thread, or a signal this system lacks
            pass
    if hasattr(os, "register_at_fork"):
        os.register_at_fork(after_in_child=_forked)
    sys.unraisablehook = _unraisable


_handled: list[int] = []


def _forked() -> None:
    """In a child forked from the command (a pool worker, whose initializer does the same
    later): Ctrl-C is the parent's to handle, SIGTERM and SIGHUP end it the default way,
    instead of this module's handlers (a traceback from the child, or its own line)."""
    for signum in _handled:
        signal.signal(signum, signal.SIG_IGN if signum == SIGINT else signal.SIG_DFL)


def arm() -> None:
    """A command starts: from now on a signal is raised in the main thread."""
    global _raising
    _raising = True


def disarm() -> None:
    """The command ended (or is reporting its failure): a signal exits at once."""
    global _raising
    _raising = False


_resent = 0  # the signal sent again by _unraisable, not handled yet
_lost = 0  # how many times it was lost so (bounded: no endless loop)


def _unraisable(unraisable: Any) -> None:
    """``sys.unraisablehook``: the signal's exception raised where it cannot propagate (a
    weakref callback of the import system, a ``__del__``) is not printed as "Exception
    ignored" but the signal sent again, to be raised where the command's code runs."""
    global _resent, _lost
    if _received and isinstance(unraisable.exc_value, (KeyboardInterrupt, Terminated)) and _lost < 100:
        _lost += 1
        _resent += 1
        import _thread  # builtin: nothing read from a file inside the import system

        _thread.start_new_thread(os.kill, (os.getpid(), _received))
        return
    sys.__unraisablehook__(unraisable)


def _on_signal(signum: int, frame: Any) -> None:
    global _received, _resent
    if _resent and signum == _received:
        _resent -= 1
        first = True
    else:
        first = not _received
        if first:
            _received = signum
    if first and _raising:
        if signum == SIGINT:
            raise KeyboardInterrupt
        raise Terminated(signum)
    exit_signalled()


def exit_signalled() -> NoReturn:
    """Print the line of the signal received and exit at once with 128 + N."""
    try:
        os.write(2, (signal_line(_received) + "\n").encode())
    except OSError:
        pass
    os._exit(128 + _received)


# --------------------------------------------------------------------------------------
# the standard streams


class OutputError(OSError):
    """The standard output cannot be written (closed, a full disk, an I/O error): what the
    command printed is incomplete. A closed pipe is BrokenPipeError, not this."""


_output_failure: OutputError | None = None


def output_failure() -> OutputError | None:
    """The failure to write the standard output, if there was one (also when the code that
    wrote caught it: argparse's ``--help`` does)."""
    return _output_failure


class _Output:
    """``sys.stdout`` (or its ``buffer``) with every failure to write raised as
    :class:`OutputError`; ``stream`` None: file descriptor 1 was closed. Everything else is
    the stream's own."""

    def __init__(self, stream: Any):
        self._stream = stream
        self._buffer: _Output | None = None

    def write(self, data: Any) -> int:
        if self._stream is None:
            _failed(errno.EBADF, "the standard output is closed")
        try:
            return self._stream.write(data)
        except BrokenPipeError:
            raise
        except OSError as e:
            _failed(e.errno, e.strerror or str(e))

    def writelines(self, lines: Any) -> None:
        for line in lines:
            self.write(line)

    def flush(self) -> None:
        if self._stream is None or _output_failure is not None:
            return  # nothing to flush, or the failure is known already
        try:
            self._stream.flush()
        except BrokenPipeError:
            raise
        except OSError as e:
            _failed(e.errno, e.strerror or str(e))

    @property
    def buffer(self) -> _Output:
        if self._buffer is None:
            self._buffer = _Output(None if self._stream is None else self._stream.buffer)
        return self._buffer

    def isatty(self) -> bool:
        return self._stream is not None and self._stream.isatty()

    def fileno(self) -> int:
        if self._stream is None:
            raise OSError(errno.EBADF, "the standard output is closed")
        return self._stream.fileno()

    def __getattr__(self, name: str) -> Any:
        if self._stream is None:
            raise AttributeError(name)
        return getattr(self._stream, name)


def _failed(code: int | None, message: str) -> NoReturn:
    global _output_failure
    _output_failure = OutputError(code, message)
    raise _output_failure


class _Discard:
    """``sys.stderr`` when file descriptor 2 was closed: the messages have nowhere to go (and
    ``print(file=None)`` would put them on stdout)."""

    def write(self, data: Any) -> int:
        return len(data)

    def flush(self) -> None:
        pass

    def isatty(self) -> bool:
        return False


def settle_streams() -> None:
    """``sys.stdout`` as :class:`_Output`; a closed descriptor 0, 1 or 2 is opened on the null
    device first, so that no file the command opens takes its number (output meant for the
    terminal would go into it)."""
    for fd, name in ((0, "stdin"), (1, "stdout"), (2, "stderr")):
        if getattr(sys, name) is None:
            _reserve(fd)
    setattr(sys, "stdout", _Output(sys.stdout))  # noqa: B010 - not the declared type TextIO
    if sys.stderr is None:
        setattr(sys, "stderr", _Discard())  # noqa: B010


def _reserve(fd: int) -> None:
    try:
        os.fstat(fd)
        return  # taken since
    except OSError:
        pass
    try:
        null = os.open(os.devnull, os.O_RDWR)
    except OSError:
        return
    if null != fd:
        os.dup2(null, fd)
        os.close(null)


# --------------------------------------------------------------------------------------
# the exit


def exit_now(status: int) -> NoReturn:
    """Flush the output and exit at once with ``status``: the interpreter's teardown (freeing
    every module and array, ~15 ms) is skipped; commands close their files, pools and
    databases themselves before they return. A full disk under ``> file`` makes the output
    incomplete: exit 2 with a line saying so (unless the command already said it)."""
    disarm()  # a signal from now on exits at once, with its status
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        pass
    except OSError as e:
        print(f"slameval: error: cannot write the output: {e.strerror}", file=sys.stderr)
        status = 2
    try:
        sys.stderr.flush()
    except OSError:
        pass
    os._exit(status)  # measured (ape 2k poses, best of 15): 1.06x less CPU time, 1.10-1.13x less wall time


def is_console_script() -> bool:
    """Whether this process is the ``slameval`` console script: its ``__main__`` is the script
    file (``.../bin/slameval``; on Windows ``slameval.exe``'s ``__main__.py``), which imports
    :mod:`slameval.cli` for ``entry``. Then the signals are handled from that import on,
    before the rest of the command line's imports. Not in a process that multiprocessing
    spawns (its ``__main__`` is ``-c``, though it runs the script again)."""
    path = getattr(sys.modules.get("__main__"), "__file__", None) or ""
    name = os.path.basename(path)
    if name == "__main__.py":
        name = os.path.basename(os.path.dirname(path))
    for suffix in ("-script.pyw", "-script.py", ".exe"):
        if name.endswith(suffix):
            name = name[: -len(suffix)]
    return name == "slameval"
