"""``slameval table RESULT...``: the statistics of saved results (``--save-results``) side by
side, and their error curves, box plots and histograms (``--plot``)."""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

from slameval.cli.options import add_options, command_flag
from slameval.core.errors import SlamevalError
from slameval.core.options import OptionError, option_fields, option_paths
from slameval.formats.output_paths import check_paths
from slameval.output.markup import FIGURE_TEXT_CHARS

if TYPE_CHECKING:
    from slameval.runs.robustness import RobustnessOptions


def add_parser(p: argparse.ArgumentParser) -> None:
    from slameval.runs.saved_tables import FORMATS

    p.add_argument("results", metavar="RESULT", nargs="+",
                   help="result file written by ape, rpe, kitti or rel --save-results FILE.json, or by evo_ape or "
                        "evo_rpe --save_results FILE.zip")
    p.add_argument("--label", action="append", default=[], metavar="NAME",
                   help="the row's name, once per result in order (default: each estimate's file name); --plot "
                        f"draws its first {FIGURE_TEXT_CHARS} characters")
    p.add_argument("--format", choices=FORMATS, default="md", help="stdout format (default md)")
    p.add_argument("--digits", type=int, default=4, metavar="N", help="significant digits, 1..17 (default 4)")
    p.add_argument("--plot", metavar="FILE",
                   help="draw the error curves, box plots and histograms into FILE (.png, .pdf or .svg)")
    from slameval.runs.robustness import RobustnessOptions

    g = p.add_argument_group("robustness scores of the ape results (shown with --robustness or any of these "
                             "flags; each result is one trial)")
    g.add_argument("--robustness", action="store_true",
                   help="add each ape result's success and points, and the success rates, points and AUC of "
                        "the cumulative error curve over them all")
    add_options(g, RobustnessOptions)
    p.set_defaults(**{o.name: None for o in option_fields(RobustnessOptions)})  # None: not given


def robustness_options(args: argparse.Namespace) -> RobustnessOptions | None:
    """The RobustnessOptions of the flags given (the others their defaults), or None when
    neither --robustness nor any of its flags was given."""
    from slameval.runs.robustness import RobustnessOptions

    fields = option_fields(RobustnessOptions)
    given = {o.name: getattr(args, o.name) for o in fields if getattr(args, o.name) is not None}
    if not given and not args.robustness:
        return None
    try:
        return RobustnessOptions(**given)
    except OptionError as e:
        message = e.message
        for p in option_paths(RobustnessOptions):
            message = message.replace(f"`{p.path}`", command_flag(p))
        raise SlamevalError(message) from None


def run(args: argparse.Namespace) -> int:
    from slameval.runs.bench_tables import check_digits
    from slameval.runs.result_files import load_result
    from slameval.runs.saved_tables import is_ate_result, labels_of, render, write_table_figure

    check_digits(args.digits, "--digits")
    check_paths([("RESULT", p) for p in args.results], [("--plot", args.plot)])
    if args.plot:
        from slameval.output.figures import figure_format

        figure_format(args.plot)
    results = [load_result(p) for p in args.results]
    labels_of(results, args.label)  # a count mismatch fails before any output
    robustness = robustness_options(args)
    if robustness is not None and not any(is_ate_result(r) for r in results):
        raise SlamevalError("--robustness scores ape results of relation trans (an ATE in m), and none of these "
                            "results is one: give ape results, or leave the robustness flags out")
    text = render(results, args.format, args.label, args.digits, robustness)
    if args.plot:
        write_table_figure(results, args.label, args.plot)
    sys.stdout.write(text)
    return 0
