"""The ``slameval`` command line: subcommands, one-line errors, exit status.

Exit status: 0 success, 1 a regression gate failed, 2 bad input or usage (and an output that
cannot be written), 3 an internal error, 128 + N ended by signal N (130 Ctrl-C, 143 SIGTERM,
129 SIGHUP; see :mod:`slameval.cli.startup`). Each subcommand is a module of this package with
``add_parser(subparsers)`` and ``run(args) -> int``.
"""

from __future__ import annotations

from slameval.cli import startup

# the console script: a signal from here on ends it with one line, the imports below included
if startup.is_console_script():
    startup.handle_signals()

import argparse  # noqa: E402
import importlib  # noqa: E402
import os  # noqa: E402
import sys  # noqa: E402
import warnings  # noqa: E402
from typing import Any, NoReturn  # noqa: E402

from slameval.core.errors import SlamevalError, SlamevalWarning  # noqa: E402
from slameval.output.markup import plain_text  # noqa: E402
from slameval.output.progress import is_quiet, set_quiet  # noqa: E402
from slameval.process_state import STATE  # noqa: E402
from slameval.version import __version__  # noqa: E402

COMMANDS = {
    "ape": "absolute pose error (ATE)",
    "rpe": "relative pose error over fixed deltas",
    "kitti": "KITTI odometry segment errors, as the official devkit",
    "rel": "relative errors over sub-trajectory lengths, as rpg_trajectory_evaluation",
    "demo": "evaluate a built-in synthetic example",
    "nees": "is the covariance honest? the average NEES of N runs against chi-square bounds",
    "offset": "estimate the time offset between an estimate's clock and the reference's",
    "calibrate": "estimate the estimate's body frame in the reference's (the extrinsic) and the clock offset, jointly",
    "info": "what a trajectory file or bag holds: statistics and checks",
    "convert": "convert any readable input (bags included) to TUM, KITTI or EuRoC, optionally re-framed",
    "bench": "many runs: algorithms x sequences x trials, tables, gates, history",
    "compare": "compare two benchmark results (files or history entries) run by run",
    "history": "the recorded results over time",
    "plot": "plot trajectories (evo_traj -p)",
    "table": "a table (and figure) of saved results: slameval table r1.json r2.json",
}


class StoreOnce(argparse.Action):
    """argparse's plain store, except that a single-valued option given twice is an error
    (argparse would keep the last value and drop the others silently)."""

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any,
                 option_string: str | None = None) -> None:
        given = namespace.__dict__.setdefault("_given_options", set())
        if option_string is not None and self.dest in given:
            parser.error(f"{option_string} was given twice; it takes one value")
        given.add(self.dest)
        setattr(namespace, self.dest, values)


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.register("action", None, StoreOnce)
        self.register("action", "store", StoreOnce)

    def error(self, message: str):  # one line, exit 2, like every other error
        raise SlamevalError(f"{message} (see: {self.prog} --help)")


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser of ``command`` alone (its module is the only one imported), so a command
    starts without building or importing the rest; None: every command (the overall help,
    an unknown command)."""
    parser = _Parser(prog="slameval", description="Trajectory accuracy: ATE, RPE, KITTI, relative errors.")
    parser.add_argument("--version", action="version", version=f"slameval {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, help_text in COMMANDS.items():
        if command is None or name == command:
            p = sub.add_parser(name, help=help_text, description=help_text)
            importlib.import_module(f".{name}", __name__).add_parser(p)
    return parser


def _command_of(argv: list[str]) -> str | None:
    """The subcommand named in ``argv`` (its first word that is not an option); None when the
    overall help is asked for before it (``slameval -h ape`` lists every command)."""
    for word in argv:
        if word in ("-h", "--help"):
            return None
        if not word.startswith("-"):
            return word if word in COMMANDS else None
    return None


def _format_warning(w: warnings.WarningMessage, command: str | None) -> str:
    """The one line of a warning (control characters in it shown, not obeyed)."""
    if issubclass(w.category, SlamevalWarning):
        from slameval.cli.options import with_flags  # not at the top: cli.options takes StoreOnce from here

        return f"slameval: warning: {plain_text(with_flags(str(w.message), command))}"
    return f"slameval: warning: {plain_text(f'{w.category.__name__}: {w.message}')}"


def entry() -> NoReturn:
    """The console script: the process settled (:mod:`slameval.cli.startup`: the signals, the
    standard streams...), :func:`main`, then its output flushed and an immediate exit."""
    startup.settle_process()
    startup.exit_now(main())


def main(argv: list[str] | None = None) -> int:
    """Run one command; its exit status (see the module). Warnings are held back and printed
    to stderr when the command succeeds; a failing command prints its one error line only."""
    argv = sys.argv[1:] if argv is None else argv
    was_quiet = is_quiet()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if "--quiet" in argv or "-q" in argv:
            warnings.simplefilter("ignore", SlamevalWarning)
            set_quiet(True)
        try:
            status = _run(argv)
        finally:
            set_quiet(was_quiet)
    if status in (0, 1):
        seen = set()
        for w in caught:
            text = _format_warning(w, _command_of(argv))
            if text not in seen:
                seen.add(text)
                _say(text)
    return status


def _run(argv: list[str]) -> int:
    startup.arm()  # a signal now raises, so that the command's cleanup runs
    try:
        parser = build_parser(_command_of(argv))
        args = _parse(parser, argv)
        if not args.command:
            parser.print_help()
            status = 2
        else:
            module = importlib.import_module(f".{args.command}", __name__)
            status = int(module.run(args) or 0)
    except BaseException as e:
        startup.disarm()  # a signal while the failure is told: exit at once
        return _failure(e, argv)
    finally:
        startup.disarm()
        STATE.spooled.remove()  # the streams' temporary copies (the immediate exit skips atexit)
    return _unless_caught(status)


def _parse(parser: argparse.ArgumentParser, argv: list[str]) -> argparse.Namespace:
    """``argv`` parsed by ``parser``; a command line in evo's words refused with one line in
    slameval's (:mod:`slameval.cli.evo_hints`: ``-a`` is ``--align se3``...), looked into only
    when argparse refuses it or the command's first word names no file."""
    try:
        args = parser.parse_args(argv)
    except SlamevalError:
        from slameval.cli.evo_hints import evo_hint  # only for a refused command line (and a cycle)

        hint = evo_hint(argv, refused=True)
        if hint is None:
            raise
        raise SlamevalError(hint) from None
    following = argv[argv.index(args.command) + 1:] if args.command else []
    if following and not following[0].startswith("-") and not os.path.exists(following[0]):  # evo's `tum`?
        from slameval.cli.evo_hints import evo_hint

        hint = evo_hint(argv, refused=False)
        if hint is not None:
            raise SlamevalError(hint)
    return args


def _say(line: str) -> None:
    """``line`` on the standard error; when that cannot be written (``2>/dev/full``, closed),
    nothing more can be said: the exit status still tells (an error stays 2, not the 1 of a
    failed gate that an escaping OSError would give)."""
    try:
        print(line, file=sys.stderr, flush=True)
    except OSError:
        pass


def _unless_caught(status: int) -> int:
    """``status``, unless a signal came or the output failed and some code caught the
    exception and went on (argparse's help catches a failed write): the command was still
    ended by the signal, its output is still incomplete."""
    if startup.received():
        _say(startup.signal_line(startup.received()))
        return 128 + startup.received()
    failure = startup.output_failure()
    if failure is not None:
        _cannot_write(failure)
        return 2
    return status


def _cannot_write(e: OSError) -> None:
    _say(f"slameval: error: cannot write the output: {e.strerror}")


def _failure(e: BaseException, argv: list[str]) -> int:
    """The one line and the exit status of a command that raised ``e``."""
    signum = startup.received()
    if signum:  # whatever the signal's exception became on its way (an ImportError inside numpy...)
        _say(startup.signal_line(signum))
        return 128 + signum
    if isinstance(e, SlamevalError):
        from slameval.cli.options import with_flags  # not at the top: cli.options takes StoreOnce from here

        for error in getattr(e, "errors", None) or [e]:  # several at once (a config's): one line each
            _say(f"slameval: error: {plain_text(with_flags(str(error), _command_of(argv)))}")
        return 2
    if isinstance(e, BrokenPipeError):  # | head: the reader has what it wanted
        return 0
    if isinstance(e, startup.OutputError):
        _cannot_write(e)
        return 2
    if isinstance(e, KeyboardInterrupt):  # in-process, the handlers not installed
        _say("slameval: error: interrupted")
        return 130
    if isinstance(e, startup.Terminated):
        _say(startup.signal_line(e.signum))
        return 128 + e.signum
    if not isinstance(e, Exception):  # SystemExit of --help and --version: their status ...
        if startup.output_failure() is not None:  # ... unless what they printed was lost
            return _unless_caught(2)
        raise e
    if os.environ.get("SLAMEVAL_DEBUG"):
        raise e

    _say(f"slameval: error: internal error {type(e).__name__}: {plain_text(e)} "
         "(please report it; SLAMEVAL_DEBUG=1 shows the traceback)")
    return 3


if __name__ == "__main__":
    sys.exit(main())
