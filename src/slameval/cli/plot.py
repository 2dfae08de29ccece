"""``slameval plot FILE... [--align-to REF]``: trajectories drawn on their own (``evo_traj -p``)."""

from __future__ import annotations

import argparse
import sys

from slameval.cli import arguments, inputs, outputs
from slameval.cli.options import add_options, options_from
from slameval.core.associate import SyncOptions
from slameval.core.errors import SlamevalError
from slameval.formats.output_paths import check_paths
from slameval.output.plot_options import TrajectoryPlotOptions


def add_parser(p: argparse.ArgumentParser) -> None:
    p.add_argument("files", metavar="FILE", nargs="+", help="trajectories to draw (read as estimates)")
    p.add_argument("--align-to", metavar="REF",
                   help="draw REF too and align each FILE to it (--align, associated as ape associates)")
    arguments.add_input_options(p)
    groups = {name: p.add_argument_group(name) for name in ("association", "alignment", "output")}
    add_options(p, TrajectoryPlotOptions, groups)
    add_options(p, SyncOptions, groups)
    out = groups["output"]
    out.add_argument("--plot", metavar="FILE", help="write the figure to FILE (.png, .pdf or .svg)")
    out.add_argument("--report", metavar="FILE.html", help="write a self-contained HTML page of the trajectories")
    out.add_argument("--json", action="store_true", help="what was drawn (and each alignment) as JSON on stdout")
    out.add_argument("-q", "--quiet", action="store_true", help="no warnings or progress")


def run(args: argparse.Namespace) -> int:
    from slameval.output.figures import figure_format
    from slameval.output.trajectories import plotted_trajectories

    if not args.plot and not args.report:
        raise SlamevalError("plot needs an output: give --plot FILE.png|pdf|svg or --report FILE.html")
    named = [("FILE", f) for f in args.files] + [("--align-to", args.align_to),
                                                  ("--ref-times", getattr(args, "ref.times")),
                                                  ("--est-times", getattr(args, "est.times"))]
    check_paths(named, [("--plot", args.plot), ("--report", args.report), ("--json", "-" if args.json else None)],
                stdout_ok=("--report", "--json"))
    if args.plot:
        figure_format(args.plot)
    options = options_from(TrajectoryPlotOptions, args)
    reference = inputs.load(args.align_to, "ref", args) if args.align_to else None
    trajectories = [inputs.load(path, "est", args) for path in args.files]
    plotted = plotted_trajectories(trajectories, reference, options, sync=inputs.sync_options(args))
    if args.plot:
        from slameval.output.trajectories import write_trajectory_figure

        write_trajectory_figure(plotted, args.plot, quiet=args.quiet)
    if args.report:
        from slameval.output.trajectory_report import write_trajectory_report

        write_trajectory_report(plotted, args.report, argv=sys.argv[1:], quiet=args.quiet)
    if args.json:
        outputs.emit_json(plotted.to_dict())
    return 0
