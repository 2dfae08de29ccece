"""``slameval table RESULT...``: the statistics of saved results (``--save-results``) side by
side, and their error curves, box plots and histograms (``--plot``)."""

from __future__ import annotations

import argparse
import sys


def add_parser(p: argparse.ArgumentParser) -> None:
    from slameval.output.markup import FIGURE_TEXT_CHARS
    from slameval.runs.result_table import FORMATS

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


def run(args: argparse.Namespace) -> int:
    from slameval.formats.write import check_paths
    from slameval.runs.result_table import labels_of, render, write_table_figure
    from slameval.runs.saved import load_result
    from slameval.runs.tables import check_digits

    check_digits(args.digits, "--digits")
    check_paths([("RESULT", p) for p in args.results], [("--plot", args.plot)])
    if args.plot:
        from slameval.output.figures import figure_format

        figure_format(args.plot)
    results = [load_result(p) for p in args.results]
    labels_of(results, args.label)  # a count mismatch fails before any output
    text = render(results, args.format, args.label, args.digits)
    if args.plot:
        write_table_figure(results, args.label, args.plot)
    sys.stdout.write(text)
    return 0
