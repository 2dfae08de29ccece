"""Options and input handling shared by the metric subcommands."""

from __future__ import annotations

import argparse
import math
import os
import sys
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from slameval.cli import StoreOnce
from slameval.cli.options import add_options, options_from, with_flags
from slameval.core.alignment import Alignment
from slameval.core.associate import SyncOptions
from slameval.core.errors import SlamevalError
from slameval.core.trajectory import Trajectory
from slameval.formats import FORMATS, TEXT_FORMATS, read_trajectory
from slameval.output.markup import FIGURE_TEXT_CHARS, plain_text

if TYPE_CHECKING:
    from collections.abc import Callable

    from slameval.formats.options import ReadOptions
    from slameval.metrics.checks import ResultChecks

    # a metric of one pair: ``evaluate(ref, est, sync)`` -> its result
    Evaluate = Callable[[Trajectory, Trajectory, SyncOptions], Any]


def add_per_estimate_arguments(p: argparse.ArgumentParser, options: type, checks: bool = False,
                               repeat: tuple[str, ...] = ()) -> None:
    """REF EST [EST ...] and the option groups of a per-estimate metric command whose metric
    options are the class ``options`` (those named in ``repeat`` may be given several times);
    with ``checks``, the result checks too (:class:`~slameval.metrics.checks.ResultChecks`:
    --fail-on-warning, --min-coverage). --est-topic may repeat and --label names each
    estimate (see :func:`estimate_specs`); --save-aligned writes each aligned estimate."""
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
        from slameval.metrics.checks import ResultChecks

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
    """The input group of the REF EST commands; ``several_topics``: --est-topic may repeat
    (one estimate per topic of each EST, see :func:`estimate_specs`)."""
    g = p.add_argument_group("input")
    g.add_argument("--ref-format", choices=FORMATS, help="reference format (default: detected)")
    g.add_argument("--est-format", choices=FORMATS, help="estimate format (default: detected)")
    g.add_argument("--ref-times", metavar="FILE", help="KITTI times file for the reference")
    g.add_argument("--est-times", metavar="FILE", help="KITTI times file for the estimate(s)")
    add_read_options(g)
    g.add_argument("--ref-topic", metavar="TOPIC", type=topic_name,
                   help="bag/MCAP topic of the reference (/tf:PARENT.CHILD for TF)")
    if several_topics:
        g.add_argument("--est-topic", metavar="TOPIC", action="append", type=topic_name,
                       help="bag/MCAP topic of the estimate; may repeat: one estimate per topic of each EST, "
                            "labelled FILE:TOPIC (the EST file name and the topic)")
    else:
        g.add_argument("--est-topic", metavar="TOPIC", type=topic_name, help="bag/MCAP topic of the estimate")
    g.add_argument("--ref-frames", nargs=2, metavar=("PARENT", "CHILD"), help="TF frames of the reference")
    g.add_argument("--est-frames", nargs=2, metavar=("PARENT", "CHILD"), help="TF frames of the estimate")
    g.add_argument("--use-record-time", action="store_true",
                   help="bag/MCAP: stamp poses by record time instead of message header stamps")


def topic_name(value: str) -> str:
    """A bag topic given on the command line (--topic, --ref-topic, --est-topic): refused
    when empty, which no topic is."""
    if not value:
        raise argparse.ArgumentTypeError("the topic is empty; name one of the bag's topics (slameval info FILE "
                                         "--topics lists them)")
    return value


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
    """The reading options (:class:`~slameval.formats.options.ReadOptions`: --duplicates,
    --ignore-covariances) and --drop-duplicates, the older name of --duplicates first."""
    from slameval.formats.options import ReadOptions

    add_options(g, ReadOptions)
    g.add_argument("--drop-duplicates", action=_AliasOnce, dest="duplicates", const="first",
                   help="the same as --duplicates first")


def read_options(args: argparse.Namespace) -> ReadOptions:
    """The reading options parsed by :func:`add_read_options`."""
    from slameval.formats.options import ReadOptions

    return options_from(ReadOptions, args)


def add_single_input_options(p: argparse.ArgumentParser, topic_help: str) -> argparse._ArgumentGroup:
    """The input group of the one-input commands (info, convert), the reading options
    (:func:`add_read_options`) included; returns it for more options."""
    g = p.add_argument_group("input")
    g.add_argument("--format", choices=FORMATS, help="input format (default: detected)")
    g.add_argument("--times", metavar="FILE", help="KITTI times file of the input")
    add_read_options(g)
    g.add_argument("--topic", metavar="TOPIC", type=topic_name, help=topic_help)
    g.add_argument("--frames", nargs=2, metavar=("PARENT", "CHILD"), help="bag/MCAP: the TF frames")
    g.add_argument("--use-record-time", action="store_true",
                   help="bag/MCAP: stamp poses by record time instead of message header stamps")
    return g


def add_output_options(p: argparse.ArgumentParser) -> argparse._ArgumentGroup:
    g = p.add_argument_group("output")
    g.add_argument("--json", action="store_true", help="one JSON object on stdout")
    g.add_argument("--save-errors", metavar="FILE.csv",
                   help="per-pose (or per-pair) errors as CSV; several results: one file each, FILE_<i>_<name>.csv")
    g.add_argument("--save-results", metavar="FILE.json",
                   help="the result as a versioned JSON file (what --json prints, the individual errors, the inputs' "
                        "hashes, the command line) that slameval table and compare and slameval.load_result read; "
                        "several results: one file each, FILE_<i>_<name>.json")
    g.add_argument("--plot", metavar="FILE", help="draw figures to FILE (.png, .pdf or .svg)")
    g.add_argument("--plot-mode", choices=("auto", "xy", "xz", "yz", "xyz"), default="auto",
                   help="trajectory projection (default auto: the plane the motion spans most)")
    g.add_argument("--plot-x", choices=("time", "distance", "index"), default="time",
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


def sync_options(args: argparse.Namespace) -> SyncOptions:
    return options_from(SyncOptions, args)


def load(path: str, role: str, args: argparse.Namespace, topic: str | None = None) -> tuple[Trajectory, dict]:
    """Read the input ``path`` as the ``role`` 'ref' or 'est' with that role's options (the
    bag ``topic`` given, else the role's --ref-topic / --est-topic); returns the trajectory
    and its description for the output."""
    from slameval.formats import detect_format

    fmt = getattr(args, f"{role}_format") or detect_format(path)
    if topic is None:
        topic = getattr(args, f"{role}_topic", None)
    frames = getattr(args, f"{role}_frames", None)
    reading = read_options(args)
    traj = read_trajectory(
        path, fmt, getattr(args, f"{role}_times", None), duplicates=reading.duplicates,
        ignore_covariances=reading.ignore_covariances, topic=topic, frames=tuple(frames) if frames else None,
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


@dataclass(frozen=True)
class EstimateSpec:
    """One estimate of a REF EST [EST ...] command: its ``path``, bag ``topic`` (None: the
    --est-topic default of one topic or none), ``label`` and ``stem`` (its part of the
    per-estimate output file names)."""

    path: str
    topic: str | None
    label: str
    stem: str


def estimate_specs(args: argparse.Namespace) -> list[EstimateSpec]:
    """The estimates of a REF EST [EST ...] command, known before anything is read.

    Each --est-topic applies to every EST: EST-major order, ``EST1:T1, EST1:T2, EST2:T1...``
    (one topic, or none, is one estimate per EST). Labels: --label, once per estimate in that
    order; by default the EST's file name, ``FILE:TOPIC`` with a topic given, and the path as
    given where file names repeat. A --label count that is not the estimates' is an error."""
    from slameval.formats import default_label
    from slameval.formats.write import safe_filename

    refuse_repeats(args)
    topics: list[str | None] = list(getattr(args, "est_topic", None) or [None])
    pairs = [(path, topic) for path in args.est for topic in topics]
    labels = [default_label({"path": path, "topic": topic}) for path, topic in pairs]
    labels = [(f"{path}:{topic}" if topic else path) if labels.count(lab) > 1 else lab
              for (path, topic), lab in zip(pairs, labels)]
    given = getattr(args, "label", None)
    if given is not None:
        if len(given) != len(pairs):
            how = (f"{len(args.est)} EST x {len(topics)} --est-topic" if len(topics) > 1 else f"{len(args.est)} EST")
            raise SlamevalError(f"--label given {len(given)} time{'' if len(given) == 1 else 's'} for {len(pairs)} "
                                f"estimate{'' if len(pairs) == 1 else 's'} ({how}): give one per estimate, in order, "
                                "or none")
        labels = list(given)
    stems = [safe_filename(lab if given is not None else
                           os.path.splitext(os.path.basename(path.rstrip("/")))[0] + (f"_{topic}" if topic else ""))
             for (path, topic), lab in zip(pairs, labels)]
    return [EstimateSpec(path, topic, lab, stem) for (path, topic), lab, stem in zip(pairs, labels, stems)]


def refuse_repeats(args: argparse.Namespace) -> None:
    """Refuse a value given twice to a repeatable option of a REF EST [EST ...] command
    (--est-topic, --label, and the metric's repeatable options such as rpe's --delta): it would
    evaluate (or name) the same thing twice. The error names the option and the value."""
    names = ["est_topic", "label", *getattr(args, "_repeatable", ())]
    for name in names:
        values = getattr(args, name, None)
        if not isinstance(values, list):
            continue
        seen: set = set()
        for v in values:
            if v in seen:
                shown = f"{v:g}" if isinstance(v, float) else str(v)
                raise SlamevalError(f"--{name.replace('_', '-')} {shown} is given twice: give each value once")
            seen.add(v)


# the per-result output files of the metric commands: flag -> the extension of a file name made per result
PER_RESULT_OUTPUTS = {"--save-errors": ".csv", "--save-results": ".json", "--save-aligned": ".txt"}


def output_files(args: argparse.Namespace, flag: str, stems: list[str], noun: str = "estimate") -> list[str]:
    """The files of the per-result output ``flag`` (--save-errors, --save-results,
    --save-aligned) for the results (each a ``noun``) named ``stems`` (:func:`errors_path`);
    empty when the flag is not given. Several results and a stream (``-``) are an error."""
    from slameval.formats.write import is_stream

    base = getattr(args, flag.removeprefix("--").replace("-", "_"), None)
    if base is None:
        return []
    if len(stems) > 1 and is_stream(base):
        raise SlamevalError(f"{flag} writes one file per {noun} ({len(stems)} {noun}s); give a file name, not a "
                            "stream", base)
    return [errors_path(base, i, len(stems), stem, PER_RESULT_OUTPUTS[flag]) for i, stem in enumerate(stems)]


def check_outputs(args: argparse.Namespace, inputs: list[tuple[str, str | None]],
                  estimates: list[str] | None = None, results: list[str] | None = None) -> bool:
    """Refuse, before anything is read, outputs that could not be written or would replace an
    input or each other (:func:`slameval.formats.write.check_paths`), so that a failure leaves
    no output behind (each file itself is written atomically). ``estimates``: the stems of the
    estimates (one --save-aligned file each), ``results`` those of the results (one
    --save-errors and --save-results file each; default: one per estimate). Returns whether an
    output is the standard output (--save-errors -, --report -...): the text table then goes
    to stderr."""
    from slameval.formats.write import check_paths

    estimates = estimates or ["result"]
    per_result = results is not None and len(results) != len(estimates)
    outputs: list[tuple[str, str | None]] = []
    for flag in PER_RESULT_OUTPUTS:
        if flag == "--save-aligned" or not per_result:
            outputs += [(flag, f) for f in output_files(args, flag, estimates)]
        else:
            outputs += [(flag, f) for f in output_files(args, flag, results or [], "result")]
    outputs += [("--plot", getattr(args, "plot", None)), ("--report", getattr(args, "report", None)),
                ("--rerun", getattr(args, "rerun", None)), ("--json", "-" if getattr(args, "json", False) else None)]
    to_stdout = check_paths(inputs, outputs, stdout_ok=("--json", "--report", *PER_RESULT_OUTPUTS))
    if getattr(args, "plot", None):
        from slameval.output.figures import figure_format  # light: matplotlib is imported only to draw

        figure_format(args.plot)
    if getattr(args, "rerun", None) is not None:
        from slameval.output.rerun import check_rrd_output  # light: rerun is imported only to write

        check_rrd_output(args.rerun)
    return to_stdout


def run_per_estimate(args: argparse.Namespace, evaluate: Evaluate | list[tuple[str, Evaluate]], save_errors, render,
                     checks: ResultChecks | None = None) -> int:
    """The body of a REF EST [EST ...] metric command: ``evaluate(ref, est, sync)`` for each
    estimate (:func:`estimate_specs`), or, for a list of (name, function), each function for
    each estimate (one result each, the name added to the estimate's label: rpe's deltas);
    then --save-errors, --save-results, --save-aligned, --plot / --report, and --json (one
    result: its object; several: ``{"results": [...]}`` in estimate-major order) or the text
    table; then the result ``checks`` (a warning with --fail-on-warning: exit 2 with its line;
    a coverage below --min-coverage: exit 1 with one line).

    Each result's ``est`` is the estimate's description with its ``label``."""
    from slameval.formats.write import safe_filename
    from slameval.output.progress import iterate

    variants = evaluate if isinstance(evaluate, list) else [("", evaluate)]
    if args.to is not None and args.save_aligned is None:
        raise SlamevalError(f"--to {args.to} is the format of --save-aligned: give --save-aligned FILE too")
    specs = estimate_specs(args)
    names = [(spec, name) for spec in specs for name, _ in variants]
    row_labels = [f"{spec.label} {name}" if name else spec.label for spec, name in names]  # saved results
    stems = [spec.stem + (f"_{safe_filename(name)}" if name else "") for spec, name in names]
    to_stdout = check_outputs(args, metric_inputs(args, [(args.ref, e) for e in args.est]),
                              [spec.stem for spec in specs], stems)
    ref, ref_info = load(args.ref, "ref", args)
    sync = sync_options(args)
    results = []
    aligned = []
    for spec in iterate(specs, "estimates", enabled=len(specs) > 1):
        est, est_info = load(spec.path, "est", args, spec.topic)
        est_info["label"] = spec.label
        for _, fn in variants:
            results.append((fn(ref, est, sync), est_info))
        if args.save_aligned is not None:  # the variants (deltas) share the alignment
            aligned.append((aligned_estimate(results[-1][0], ref, est, sync), est_info))
    save_aligned(output_files(args, "--save-aligned", [s.stem for s in specs]), aligned, args.to)
    for path, (res, _) in zip(output_files(args, "--save-errors", stems), results):
        save_errors(path, res)
    for path, (res, info), label in zip(output_files(args, "--save-results", stems), results, row_labels):
        save_results(path, res, ref_info, info, label, result_options(args, res))
    obj = None  # what --json prints (and the report shows): built only for them (ape's breakdown)
    if args.json or getattr(args, "report", None):
        objs = [dict(res.to_dict(), ref=ref_info, est=info) for res, info in results]
        obj = objs[0] if len(objs) == 1 else {"results": objs}
    draw(args, results, ref_info, obj)
    if obj is not None and args.json:
        emit_json(obj)
    else:
        print(render(results, ref_info), file=sys.stderr if to_stdout else sys.stdout)
    return apply_checks(checks, [(estimate_heading(info, name), res) for (_, name), (res, info) in zip(names, results)],
                        args.command)


def save_results(path: str, result: Any, ref_info: dict | list[dict], est_info: dict | list[dict],
                 label: str, options: dict | None = None) -> None:
    """--save-results: ``result`` as a result file (:func:`slameval.runs.saved.save_result`)
    with the command line, ``label`` and the evaluation ``options`` (:func:`result_options`)."""
    from slameval.runs.saved import save_result

    save_result(path, result, ref_info=ref_info, est_info=est_info, argv=sys.argv[1:], label=label,
                options=options)


def result_options(args: argparse.Namespace, result: Any) -> dict:
    """The evaluation options of ``result`` as parsed into ``args``
    (:func:`slameval.runs.saved.evaluation_options`: the metric's options, sync and read); a
    repeatable option (rpe's --delta) takes the result's own value."""
    from slameval.metrics.registry import METRICS
    from slameval.runs.saved import evaluation_options

    own = {name: getattr(result, name) for name in getattr(args, "_repeatable", ())}
    return evaluation_options(options_from(METRICS[result.metric].options, args, **own), sync_options(args),
                              read_options(args))


def trajectory_format(path: str) -> str:
    """The trajectory format a file name asks for: euroc for .csv, kitti for .kitti, else tum."""
    ext = os.path.splitext(path)[1].lower()
    return {".csv": "euroc", ".kitti": "kitti"}.get(ext, "tum")


def require_writable(traj: Trajectory, fmt: str, source: str) -> None:
    """Refuse to write a trajectory of positions only as kitti or euroc (they need orientations);
    ``source``: the input it was read from, named in the message."""
    if fmt in ("kitti", "euroc") and not traj.has_orientations:
        raise SlamevalError(f"{traj.name or source} has positions only: it can be written as tum (4 columns), "
                            f"not {fmt}", source)


def aligned_format(path: str, est_info: dict, to: str | None) -> str:
    """The format --save-aligned writes: ``to``, else the estimate's own format (a text
    format), else from the file name (:func:`trajectory_format`)."""
    if to is not None:
        return to
    if est_info.get("format") in TEXT_FORMATS:
        return str(est_info["format"])
    return trajectory_format(path)


def aligned_estimate(result: Any, ref: Trajectory, est: Trajectory, sync: SyncOptions) -> Trajectory:
    """What --save-aligned writes of ``result`` (of ``est`` against ``ref`` paired by ``sync``):
    its matched poses moved by its alignment, in 3-D (a planar ape's ``est_aligned`` holds the
    projected poses: the pairs are made again with the offset the result used and moved by its
    alignment), with the stamps on the reference's clock (t + the result's sync offset, the
    --offset given or the --estimate-offset estimate), so that evaluating the file with
    --align none and no offset pairs the same poses."""
    from slameval.core.associate import synchronize
    from slameval.core.timestamps import seconds_to_ns

    moved: Trajectory = result.est_aligned
    if getattr(result, "plane", None) is not None:
        _, est_m, _ = synchronize(ref, est, replace(sync, offset=result.sync.offset))
        moved = result.alignment.apply(est_m)
    offset_ns = seconds_to_ns(result.sync.offset)
    if moved.stamps_ns is not None and offset_ns:
        moved = replace(moved, stamps_ns=moved.stamps_ns + np.int64(offset_ns))
    return moved


def save_aligned(files: list[str], aligned: list[tuple[Trajectory, dict]], to: str | None) -> None:
    """--save-aligned: each aligned estimate (:func:`aligned_estimate`) written to its file of
    ``files`` with its estimate's description; all are checked before the first is written: a
    format that needs what the estimate lacks (orientations; stamps, for tum and euroc) is an
    error."""
    from slameval.formats import write_trajectory

    jobs = [(path, traj, aligned_format(path, info, to)) for path, (traj, info) in zip(files, aligned)]
    for (_, traj, fmt), (_, info) in zip(jobs, aligned):
        require_writable(traj, fmt, str(info["path"]))
        if fmt != "kitti" and traj.stamps_ns is None:
            raise SlamevalError(f"--save-aligned as {fmt}: the estimate has no stamps (a KITTI file without times); "
                                "write it as kitti (--to kitti), or give --est-times", str(info["path"]))
    for path, traj, fmt in jobs:
        write_trajectory(path, traj, fmt)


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
    print(f"slameval: {plain_text(with_flags(line, command))}", file=sys.stderr)
    return status


def draw(args: argparse.Namespace, results: list, ref_info: dict, json_obj: dict | None) -> None:
    """--plot, --report and --rerun for a metric command's results [(result, est_info), ...];
    ``json_obj`` is what --json prints, shown in the report."""
    if getattr(args, "plot", None):
        from slameval.output.figures import plot_results  # lazy: matplotlib only when a figure is asked for

        plot_results(results, args.plot, mode=args.plot_mode, x_axis=args.plot_x,
                     plot_range=getattr(args, "plot_range", None))
    if getattr(args, "report", None):
        from slameval.output.report import write_report

        write_report(results, args.report, ref_info=ref_info, argv=sys.argv[1:], json_obj=json_obj)
    if getattr(args, "rerun", None):
        from slameval.output.rerun import write_rrd

        write_rrd(args.rerun, results, ref_info)


def emit_json(obj: dict) -> None:
    from slameval.core.stats import to_json_text

    sys.stdout.write(to_json_text(obj))  # built whole first: a failure prints nothing half-done


def row_label(info: dict, suffix: str = "") -> str:
    """An estimate's name in a text table: its ``label`` (the path without one), then
    ``suffix`` (rpe's ``delta 100 m`` when several deltas were asked for); as
    :func:`~slameval.output.markup.plain_text`."""
    label = str(info.get("label", info["path"]))
    return plain_text(f"{label} {suffix}" if suffix else label)


def estimate_heading(info: dict, suffix: str = "") -> str:
    """The start of an estimate's line in a text output: where it was read (``PATH`` or
    ``PATH:TOPIC``), after its label when --label named it, then ``suffix``; as
    :func:`~slameval.output.markup.plain_text`."""
    from slameval.formats import default_label

    source = f"{info['path']}:{info['topic']}" if info.get("topic") else str(info["path"])
    label = info.get("label")
    named = source if label is None or label in (source, default_label(info)) else f"{label} ({source})"
    return plain_text(f"{named} {suffix}" if suffix else named)


def describe_alignment(a: Alignment) -> str:
    """One line: the alignment's method, how many poses it used, R, t and s."""
    if a.method == "none":
        return "alignment: none (poses compared as given)"
    r = np.array2string(a.rotation, precision=6, suppress_small=True, separator=" ").replace("\n", "")
    t = np.array2string(a.translation, precision=6, suppress_small=True, separator=" ")
    return f"alignment: {a.method} ({a.title}) from {a.n_used} poses: R {r}  t {t} m  s {a.scale:.9g}"


def describe_coverage(res: Any) -> str:
    """``; coverage 94.1 % of the reference's time, 2 gaps`` for a result with a coverage."""
    c = getattr(res, "coverage", None)
    if c is None or c.percent is None:
        return ""
    gaps = len(c.gaps)
    return f"; coverage {c.percent:.1f} % of the reference's time, {gaps} gap{'' if gaps == 1 else 's'}"


def warning_lines(res: Any) -> list[str]:
    """An indented ``warning: ...`` line per warning of ``res``."""
    return [f"  warning: {plain_text(w.message)}" for w in getattr(res, "warnings", ())]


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


def errors_path(base: str, index: int, count: int, name: str, default_ext: str = ".csv") -> str:
    """The file of result ``index`` of ``count`` named ``name`` (a file name part, see
    :func:`estimate_specs`) for a per-result output given ``base``: ``base`` itself for one
    result, else ``STEM_<index + 1>_<name>.EXT`` (EXT: base's, or ``default_ext``)."""
    if count == 1:
        return base
    from slameval.formats.write import safe_filename

    stem, ext = os.path.splitext(base)
    return f"{stem}_{index + 1}_{safe_filename(name)}{ext or default_ext}"
