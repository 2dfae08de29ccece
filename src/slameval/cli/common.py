"""Options and input handling shared by the metric subcommands."""

from __future__ import annotations

import argparse
import os
import sys
from typing import TYPE_CHECKING, Any

import numpy as np

from slameval.cli.options import add_options, options_from, with_flags
from slameval.core.alignment import Alignment
from slameval.core.associate import SyncOptions
from slameval.core.errors import SlamevalError
from slameval.core.trajectory import Trajectory
from slameval.formats import FORMATS, read_trajectory

if TYPE_CHECKING:
    from slameval.metrics.checks import ResultChecks


def add_per_estimate_arguments(p: argparse.ArgumentParser, options: type, checks: bool = False) -> None:
    """REF EST [EST ...] and the option groups of a per-estimate metric command whose metric
    options are the class ``options``; with ``checks``, the result checks too
    (:class:`~slameval.metrics.checks.ResultChecks`: --fail-on-warning, --min-coverage)."""
    p.add_argument("ref", metavar="REF", help="reference (ground truth) trajectory")
    p.add_argument("est", metavar="EST", nargs="+", help="estimated trajectory (several allowed)")
    add_metric_arguments(p, options)
    if checks:
        from slameval.metrics.checks import ResultChecks

        add_options(p, ResultChecks, {"checks": p.add_argument_group("checks")})


def add_metric_arguments(p: argparse.ArgumentParser, options: type) -> None:
    """The metric's own options (the class ``options``), and the input, association,
    alignment and output groups."""
    add_input_options(p)
    groups = {name: p.add_argument_group(name) for name in ("association", "alignment")}
    add_options(p, options, groups)
    add_options(p, SyncOptions, groups)
    add_output_options(p)


def add_input_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("input")
    g.add_argument("--ref-format", choices=FORMATS, help="reference format (default: detected)")
    g.add_argument("--est-format", choices=FORMATS, help="estimate format (default: detected)")
    g.add_argument("--ref-times", metavar="FILE", help="KITTI times file for the reference")
    g.add_argument("--est-times", metavar="FILE", help="KITTI times file for the estimate(s)")
    g.add_argument("--drop-duplicates", action="store_true",
                   help="keep only the first pose of a repeated timestamp (default: keep all, as evo)")
    g.add_argument("--ref-topic", metavar="TOPIC", help="bag/MCAP topic of the reference (/tf:PARENT.CHILD for TF)")
    g.add_argument("--est-topic", metavar="TOPIC", help="bag/MCAP topic of the estimate")
    g.add_argument("--ref-frames", nargs=2, metavar=("PARENT", "CHILD"), help="TF frames of the reference")
    g.add_argument("--est-frames", nargs=2, metavar=("PARENT", "CHILD"), help="TF frames of the estimate")
    g.add_argument("--use-record-time", action="store_true",
                   help="bag/MCAP: stamp poses by record time instead of message header stamps")


def add_single_input_options(p: argparse.ArgumentParser, topic_help: str) -> argparse._ArgumentGroup:
    """The input group of the one-input commands (info, convert); returns it for more options."""
    g = p.add_argument_group("input")
    g.add_argument("--format", choices=FORMATS, help="input format (default: detected)")
    g.add_argument("--times", metavar="FILE", help="KITTI times file of the input")
    g.add_argument("--topic", metavar="TOPIC", help=topic_help)
    g.add_argument("--frames", nargs=2, metavar=("PARENT", "CHILD"), help="bag/MCAP: the TF frames")
    g.add_argument("--use-record-time", action="store_true",
                   help="bag/MCAP: stamp poses by record time instead of message header stamps")
    return g


def add_output_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("output")
    g.add_argument("--json", action="store_true", help="one JSON object on stdout")
    g.add_argument("--save-errors", metavar="FILE.csv", help="per-pose (or per-pair) errors as CSV")
    g.add_argument("--plot", metavar="FILE", help="draw figures to FILE (.png, .pdf or .svg)")
    g.add_argument("--plot-mode", choices=("auto", "xy", "xz", "yz", "xyz"), default="auto",
                   help="trajectory projection (default auto: the plane the motion spans most)")
    g.add_argument("--plot-x", choices=("time", "distance", "index"), default="time",
                   help="x axis of error curves (default time)")
    g.add_argument("--report", metavar="FILE.html", help="write a self-contained HTML report")
    g.add_argument("-q", "--quiet", action="store_true", help="no warnings or progress")


def sync_options(args: argparse.Namespace) -> SyncOptions:
    return options_from(SyncOptions, args)


def load(path: str, role: str, args: argparse.Namespace) -> tuple[Trajectory, dict]:
    """Read the input ``path`` as the ``role`` 'ref' or 'est' with that role's options;
    returns the trajectory and its description for the output."""
    from slameval.formats import detect_format

    fmt = getattr(args, f"{role}_format") or detect_format(path)
    topic = getattr(args, f"{role}_topic", None)
    frames = getattr(args, f"{role}_frames", None)
    traj = read_trajectory(
        path, fmt, getattr(args, f"{role}_times", None), drop_duplicates=args.drop_duplicates,
        topic=topic, frames=tuple(frames) if frames else None,
        use_record_time=getattr(args, "use_record_time", False),
    )
    info = {"path": path, "format": fmt, "n": len(traj)}
    if topic or frames:
        info["topic"] = topic or "/tf:" + ".".join(frames or ())
    return traj, info


def metric_inputs(args: argparse.Namespace, pairs: list[tuple[str, str]]) -> list[tuple[str, str | None]]:
    """The inputs of a metric command, (name, path), for :func:`check_outputs`: each
    reference and estimate of ``pairs`` and the times files."""
    named: list[tuple[str, str | None]] = []
    for ref, est in pairs:
        named += [("REF", ref), ("EST", est)]
    return named + [("--ref-times", args.ref_times), ("--est-times", args.est_times)]


def check_outputs(args: argparse.Namespace, inputs: list[tuple[str, str | None]],
                  estimates: list[str] | None = None) -> bool:
    """Refuse, before anything is read, outputs that could not be written or would replace an
    input or each other (:func:`slameval.formats.write.check_paths`), so that a failure leaves
    no output behind (each file itself is written atomically). ``estimates``: the estimate
    paths when --save-errors writes one file per estimate. Returns whether an output is the
    standard output (--save-errors -, --report -): the text table then goes to stderr."""
    from slameval.formats.write import check_paths, is_stream

    outputs: list[tuple[str, str | None]] = []
    save = getattr(args, "save_errors", None)
    if save is not None:
        if estimates and len(estimates) > 1:
            if is_stream(save):
                raise SlamevalError(f"--save-errors writes one file per estimate ({len(estimates)} estimates); "
                                    "give a file name, not a stream", save)
            outputs += [("--save-errors", errors_path(save, i, len(estimates), e)) for i, e in enumerate(estimates)]
        else:
            outputs.append(("--save-errors", save))
    outputs += [("--plot", getattr(args, "plot", None)), ("--report", getattr(args, "report", None)),
                ("--json", "-" if getattr(args, "json", False) else None)]
    to_stdout = check_paths(inputs, outputs, stdout_ok=("--save-errors", "--report", "--json"))
    if getattr(args, "plot", None):
        from slameval.output.figures import figure_format  # light: matplotlib is imported only to draw

        figure_format(args.plot)
    return to_stdout


def run_per_estimate(args: argparse.Namespace, evaluate, save_errors, render, checks: ResultChecks | None = None
                     ) -> int:
    """The body of a REF EST [EST ...] metric command: ``evaluate(ref, est, sync)`` for each
    estimate, then --save-errors, --plot / --report, and --json or the text table; then the
    result ``checks`` (a warning with --fail-on-warning: exit 2 with its line; a coverage below
    --min-coverage: exit 1 with one line)."""
    from slameval.output.progress import iterate

    to_stdout = check_outputs(args, metric_inputs(args, [(args.ref, e) for e in args.est]), args.est)
    ref, ref_info = load(args.ref, "ref", args)
    sync = sync_options(args)
    results = []
    for path in iterate(args.est, "estimates", enabled=len(args.est) > 1):
        est, est_info = load(path, "est", args)
        results.append((evaluate(ref, est, sync), est_info))
    if args.save_errors:
        for i, (res, info) in enumerate(results):
            save_errors(errors_path(args.save_errors, i, len(results), info["path"]), res)
    objs = [dict(res.to_dict(), ref=ref_info, est=info) for res, info in results]
    obj = objs[0] if len(objs) == 1 else {"results": objs}
    draw(args, results, ref_info, obj)
    if args.json:
        emit_json(obj)
    else:
        print(render(results, ref_info), file=sys.stderr if to_stdout else sys.stdout)
    return apply_checks(checks, [(info["path"], res) for res, info in results], args.command)


def apply_checks(checks: ResultChecks | None, results: list[tuple[str, Any]], command: str | None) -> int:
    """The exit status of ``checks`` on ``results`` [(label, result)]: 0 when they pass; a
    failed --fail-on-warning raises its error (exit 2, one line); a failed gate prints its
    line and gives 1."""
    if checks is None:
        return 0
    from slameval.metrics.checks import GATE_STATUS, check_results

    failed = check_results(results, checks)
    if failed is None:
        return 0
    status, line = failed
    if status != GATE_STATUS:
        raise SlamevalError(line)
    print(f"slameval: {with_flags(line, command)}", file=sys.stderr)
    return status


def draw(args: argparse.Namespace, results: list, ref_info: dict, json_obj: dict) -> None:
    """--plot and --report for a metric command's results [(result, est_info), ...];
    ``json_obj`` is what --json prints, shown in the report."""
    if getattr(args, "plot", None):
        from slameval.output.figures import plot_results  # lazy: matplotlib only when a figure is asked for

        plot_results(results, args.plot, mode=args.plot_mode, x_axis=args.plot_x)
    if getattr(args, "report", None):
        from slameval.output.report import write_report

        write_report(results, args.report, ref_info=ref_info, argv=sys.argv[1:], json_obj=json_obj)


def emit_json(obj: dict) -> None:
    from slameval.core.stats import to_json_text

    sys.stdout.write(to_json_text(obj))  # built whole first: a failure prints nothing half-done


def describe_alignment(a: Alignment) -> str:
    """One line: the alignment's method, how many poses it used, R, t and s."""
    if a.method == "none":
        return "alignment: none (poses compared as given)"
    r = np.array2string(a.rotation, precision=6, suppress_small=True, separator=" ").replace("\n", "")
    t = np.array2string(a.translation, precision=6, suppress_small=True, separator=" ")
    return f"alignment: {a.method} ({a.title}) from {a.n_used} poses: R {r}  t {t} m  s {a.scale:.9g}"


def describe_fit(a: Alignment) -> list[str]:
    """Lines on how the alignment was fitted, when it was not plain least squares over every
    matched pose: its window and its robust kernel (both say that the errors still cover every
    matched pose)."""
    lines = []
    w = a.window
    if w is not None and not w.is_all:
        chosen = []
        if w.t_start is not None or w.t_end is not None:
            lo = "start" if w.t_start is None else f"{w.t_start:g} s"
            hi = "end" if w.t_end is None else f"{w.t_end:g} s"
            chosen.append(f"{lo} .. {hi} from the reference's first stamp")
        if w.skip is not None:
            chosen.append(f"the first {w.skip:g} s of the matched poses skipped")
        if w.first is not None:
            chosen.append(f"the first {w.first} poses" + (" of those" if chosen or w.masked else ""))
        if w.masked:
            chosen.append("a mask")
        span = f", spanning {w.start_s:.6g} .. {w.end_s:.6g} s" if w.start_s is not None else ""
        lines.append(f"alignment window: {', '.join(chosen) or 'all'}: {w.n_used} of the {w.n_matched} matched "
                     f"poses{span}; the errors cover all {w.n_matched}")
    rb = a.robust
    if rb is not None:
        low = rb.downweighted_runs()
        where = ""
        if low:
            shown = ", ".join(f"{r['first']}" if r["first"] == r["last"] else f"{r['first']}..{r['last']}"
                              for r in low[:5])
            where = f" (matched poses {shown}{', ...' if len(low) > 5 else ''})"
        lines.append(f"robust fit: {rb.kernel} kernel (k {rb.tuning:g}), residual scale {rb.scale_m:.4g} m "
                     f"({'from the MAD' if rb.scale_from == 'mad' else 'given'}), {rb.iterations} iterations"
                     f"{'' if rb.converged else ' (not converged)'}: {100 * rb.frac_weight_below_0_5:.3g} % of "
                     f"the fit's poses weighted below 0.5{where}; the statistics cover all matched poses")
    return lines


def describe_coverage(res: Any) -> str:
    """``; coverage 94.1 % of the reference's time, 2 gaps`` for a result with a coverage."""
    c = getattr(res, "coverage", None)
    if c is None or c.percent is None:
        return ""
    gaps = len(c.gaps)
    return f"; coverage {c.percent:.1f} % of the reference's time, {gaps} gap{'' if gaps == 1 else 's'}"


def warning_lines(res: Any) -> list[str]:
    """An indented ``warning: ...`` line per warning of ``res``."""
    return [f"  warning: {w.message}" for w in getattr(res, "warnings", ())]


def stats_table(rows: list[tuple[str, dict]], unit: str) -> str:
    """Rows of (label, stats dict) as an aligned text table."""
    keys = ("rmse", "mean", "median", "std", "min", "max")
    label_w = max([len("estimate")] + [len(r[0]) for r in rows])
    head = f"{'estimate':<{label_w}}  " + "  ".join(f"{k:>10}" for k in keys) + f"  {'n':>7}"
    lines = [head]
    for label, st in rows:
        lines.append(
            f"{label:<{label_w}}  " + "  ".join(f"{st[k]:>10.6g}" for k in keys) + f"  {st['n']:>7d}"
        )
    return "\n".join(lines) + f"\n(values in {unit})"


def errors_path(base: str, index: int, count: int, name: str) -> str:
    """The --save-errors file for estimate ``index`` of ``count``."""
    if count == 1:
        return base
    stem, ext = os.path.splitext(base)
    from slameval.formats.write import safe_filename

    safe = safe_filename(os.path.splitext(os.path.basename(name))[0])
    return f"{stem}_{index + 1}_{safe}{ext or '.csv'}"
