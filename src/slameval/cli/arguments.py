"""The flags of the metric commands, made once here: the metric's options, the inputs per role, the
association and alignment groups, the outputs and the checks."""

from __future__ import annotations

import argparse
import math
from typing import Any

from slameval.cli import StoreOnce
from slameval.cli.options import add_options
from slameval.core.associate import SyncOptions
from slameval.core.options import option_fields
from slameval.formats import TEXT_FORMATS
from slameval.formats.options import PER_INPUT, ReadOptions
from slameval.output.markup import FIGURE_TEXT_CHARS


def add_per_estimate_arguments(p: argparse.ArgumentParser, options: type, checks: bool = False,
                               repeat: tuple[str, ...] = ()) -> None:
    """REF EST [EST ...] and the option groups of a per-estimate metric command whose metric
    options are the class ``options`` (those named in ``repeat`` may be given several times);
    with ``checks``, the result checks too (:class:`~slameval.cli.result_checks.ResultChecks`:
    --fail-on-warning, --min-coverage). --est-topic may repeat and --label names each
    estimate (see :func:`~slameval.cli.inputs.estimate_specs`); --save-aligned writes each aligned estimate."""
    p.add_argument("ref", metavar="REF", help="reference (ground truth) trajectory")
    p.add_argument("est", metavar="EST", nargs="+", help="estimated trajectory (several allowed)")
    p.set_defaults(_repeatable=repeat)  # for refuse_repeats: each value of these evaluates once
    out = add_metric_arguments(p, options, several_topics=True, repeat=repeat)
    out.add_argument("--label", action="append", metavar="NAME",
                     help="the estimate's name in the table, JSON (est.label), saved results and report; once per "
                          "estimate, in order (default: the EST file name, FILE:TOPIC for a bag topic); figures draw "
                          f"its first {FIGURE_TEXT_CHARS} characters")
    out.add_argument("--save-aligned", metavar="FILE",
                     help="write the aligned estimate (its matched poses, moved by the alignment, in 3-D; stamps on "
                          "the reference's clock: the --offset or --estimate-offset offset added) to FILE, "
                          "FILE_<i>_<name> for several estimates; evaluating it against REF with --align none and the "
                          "same options otherwise, but without --offset and --estimate-offset, gives the same numbers "
                          "(--project-to-plane must be given again: the file holds the poses before the projection)")
    out.add_argument("--to", choices=TEXT_FORMATS,
                     help="format of --save-aligned (default: the estimate's format; for a bag: euroc for a .csv "
                          "FILE, kitti for .kitti, else tum)")
    if checks:
        from slameval.cli.result_checks import ResultChecks  # the metric commands' only (not info, convert)

        add_options(p, ResultChecks, {"checks": p.add_argument_group("checks")})


def add_metric_arguments(p: argparse.ArgumentParser, options: type, several_topics: bool = False,
                         repeat: tuple[str, ...] = ()) -> argparse._ArgumentGroup:
    """The metric's own options (the class ``options``; those named in ``repeat`` may be
    given several times), and the input, association, alignment and output groups;
    ``several_topics``: --est-topic may repeat. Returns the output group."""
    add_input_options(p, several_topics)
    groups = {name: p.add_argument_group(name) for name in ("association", "alignment")}
    add_options(p, options, groups, repeat=repeat)
    add_options(p, SyncOptions, groups)
    return add_output_options(p)


def add_input_options(p: argparse.ArgumentParser, several_topics: bool = False) -> None:
    """The input group of the REF EST commands: the per-input reading options once per role
    (``ref.format`` is --ref-format, ``est.topic`` --est-topic...) and the others once
    (:func:`add_read_options`); ``several_topics``: --est-topic may repeat (one estimate per
    topic of each EST, see :func:`~slameval.cli.inputs.estimate_specs`)."""
    g = p.add_argument_group("input")
    for role, what in (("ref", "the reference"), ("est", "the estimate(s)")):
        add_options(g, ReadOptions, only=tuple(f"{role}.{f}" for f in PER_INPUT), prefix=f"{role}.",
                    repeat=("est.topic",) if several_topics and role == "est" else (), label=what)
    add_read_options(g)


class _AliasOnce(StoreOnce):
    """A switch that stores ``const`` into another option's field (--drop-duplicates is
    --duplicates first); giving it with that option, or twice, is an error, as for every
    single-valued option (:class:`slameval.cli.StoreOnce`, whose record of the fields given
    it shares)."""

    def __init__(self, option_strings: list[str], dest: str, const: Any, help: str | None = None) -> None:
        super().__init__(option_strings, dest, nargs=0, const=const, default=argparse.SUPPRESS, help=help)

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any,
                 option_string: str | None = None) -> None:
        if self.dest in namespace.__dict__.get("_given_options", ()):
            other = "--" + self.dest.replace("_", "-")
            parser.error(f"{option_string} is {other} {self.const}: give {option_string} or {other} once")
        super().__call__(parser, namespace, self.const, option_string)


def add_read_options(g: argparse._ArgumentGroup) -> None:
    """The reading options set once for every input (:class:`~slameval.formats.options.ReadOptions`:
    --duplicates, --ignore-covariances, --use-record-time) and --drop-duplicates, the older
    name of --duplicates first."""
    add_options(g, ReadOptions, only=tuple(o.name for o in option_fields(ReadOptions) if o.name not in PER_INPUT))
    g.add_argument("--drop-duplicates", action=_AliasOnce, dest="duplicates", const="first",
                   help="the same as --duplicates first")


def add_single_input_options(p: argparse.ArgumentParser) -> argparse._ArgumentGroup:
    """The input group of the one-input commands (info, convert): every reading option
    (:class:`~slameval.formats.options.ReadOptions`) by its own name (--format, --topic...);
    returns it for more options."""
    g = p.add_argument_group("input")
    add_options(g, ReadOptions, only=PER_INPUT)
    add_read_options(g)
    return g


def add_output_options(p: argparse.ArgumentParser) -> argparse._ArgumentGroup:
    from slameval.output.plot_options import X_AXES, TrajectoryPlotOptions  # the metric commands' only (alignment)

    g = p.add_argument_group("output")
    g.add_argument("--json", action="store_true", help="one JSON object on stdout")
    g.add_argument("--save-errors", metavar="FILE.csv",
                   help="per-pose (or per-pair) errors as CSV; several results: one file each, FILE_<i>_<name>.csv")
    g.add_argument("--save-results", metavar="FILE.json",
                   help="the result as a versioned JSON file (what --json prints, the individual errors, the inputs' "
                        "hashes, the command line) that slameval table and compare and slameval.load_result read; "
                        "several results: one file each, FILE_<i>_<name>.json")
    g.add_argument("--plot", metavar="FILE", help="draw figures to FILE (.png, .pdf or .svg)")
    add_options(g, TrajectoryPlotOptions, only=("plot_mode",))  # the projection, declared once with plot's
    g.add_argument("--plot-x", choices=X_AXES, default="time",
                   help="x axis of error curves (default time)")
    add_plot_range(g)
    g.add_argument("--report", metavar="FILE.html", help="write a self-contained HTML report")
    g.add_argument("--rerun", metavar="FILE.rrd",
                   help="write a Rerun recording: the reference, the aligned estimate, the error vectors and the error "
                        "over time (needs the extra: pip install 'slameval[rerun]')")
    g.add_argument("-q", "--quiet", action="store_true", help="no warnings or progress")
    return g


def add_plot_range(g: argparse._ArgumentGroup, what: str = "the error colour scale of every estimate") -> None:
    """``--plot-range MIN MAX``: two finite numbers, MIN below MAX (else exit 2, one line)."""
    g.add_argument("--plot-range", nargs=2, type=finite_number, metavar=("MIN", "MAX"), action=_PlotRange,
                   help=f"fix {what} to MIN..MAX (default: the smallest to the largest value drawn), to compare "
                        "figures")


def finite_number(value: str) -> float:
    """A finite number given on the command line."""
    try:
        x = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{value!r} is not a number") from None
    if not math.isfinite(x):
        raise argparse.ArgumentTypeError(f"{value!r} is not a finite number")
    return x


class _PlotRange(StoreOnce):
    """--plot-range MIN MAX, given once, with MIN below MAX."""

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any,
                 option_string: str | None = None) -> None:
        lo, hi = values
        if not lo < hi:
            parser.error(f"{option_string} {lo:g} {hi:g}: MIN must be below MAX")
        super().__call__(parser, namespace, (lo, hi), option_string)
