"""What the metric commands write: the output files (checked before anything is read), saved
results, aligned estimates, figures, reports, recordings and JSON on stdout."""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import replace
from typing import Any

import numpy as np

from slameval.cli.inputs import read_options, sync_options
from slameval.cli.options import options_from
from slameval.core.associate import SyncOptions, synchronize
from slameval.core.errors import SlamevalError
from slameval.core.options import options_dict
from slameval.core.stats import to_json_text
from slameval.core.timestamps import seconds_to_ns
from slameval.core.trajectory import Trajectory
from slameval.formats import TEXT_FORMATS, write_trajectory
from slameval.formats.options import PER_INPUT
from slameval.formats.output_paths import check_paths, is_stream, safe_filename

# the per-result output files of the metric commands: flag -> the extension of a file name made per result
PER_RESULT_OUTPUTS = {"--save-errors": ".csv", "--save-results": ".json", "--save-aligned": ".txt"}


def output_files(args: argparse.Namespace, flag: str, stems: list[str], noun: str = "estimate") -> list[str]:
    """The files of the per-result output ``flag`` (--save-errors, --save-results,
    --save-aligned) for the results (each a ``noun``) named ``stems`` (:func:`errors_path`);
    empty when the flag is not given. Several results and a stream (``-``) are an error."""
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
    input or each other (:func:`slameval.formats.output_paths.check_paths`), so that a failure leaves
    no output behind (each file itself is written atomically). ``estimates``: the stems of the
    estimates (one --save-aligned file each), ``results`` those of the results (one
    --save-errors and --save-results file each; default: one per estimate). Returns whether an
    output is the standard output (--save-errors -, --report -...): the text table then goes
    to stderr."""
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


def save_results(path: str, result: Any, ref_info: dict | list[dict], est_info: dict | list[dict],
                 label: str, options: dict | None = None) -> None:
    """--save-results: ``result`` as a result file (:func:`slameval.runs.saved_results.save_result`)
    with the command line, ``label`` and the evaluation ``options`` (:func:`result_options`)."""
    from slameval.runs.saved_results import save_result

    save_result(path, result, ref_info=ref_info, est_info=est_info, argv=sys.argv[1:], label=label,
                options=options)


def result_options(args: argparse.Namespace, result: Any) -> dict:
    """The evaluation options of ``result`` as parsed into ``args``
    (:func:`slameval.runs.saved_results.evaluation_options`: the metric's options, sync and read); a
    repeatable option (rpe's --delta) takes the result's own value."""
    from slameval.metrics.registry import METRICS
    from slameval.runs.saved_results import evaluation_options

    own = {name: getattr(result, name) for name in getattr(args, "_repeatable", ())}
    out = evaluation_options(options_from(METRICS[result.metric].options, args, **own), sync_options(args))
    read = options_dict(read_options(args, "ref", topic=None))  # the options every input shares
    return {**out, "read": {k: v for k, v in read.items() if k not in PER_INPUT}}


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
    its matched poses (its extrinsic applied) moved by its alignment, in 3-D (a planar ape's
    ``est_aligned`` holds the projected poses: the pairs are made again with the offset the
    result used, with its extrinsic, and moved by its alignment), with the stamps on the
    reference's clock (t + the result's sync offset, the --offset given or the --estimate-offset
    estimate), so that evaluating the file with --align none and no offset pairs the same
    poses."""
    moved: Trajectory = result.est_aligned
    if getattr(result, "plane", None) is not None:
        if getattr(result, "extrinsic", None) is not None:  # the estimate on the reference's body, as evaluated
            est = result.extrinsic.apply(est)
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
    jobs = [(path, traj, aligned_format(path, info, to)) for path, (traj, info) in zip(files, aligned)]
    for (_, traj, fmt), (_, info) in zip(jobs, aligned):
        require_writable(traj, fmt, str(info["path"]))
        if fmt != "kitti" and traj.stamps_ns is None:
            raise SlamevalError(f"--save-aligned as {fmt}: the estimate has no stamps (a KITTI file without times); "
                                "write it as kitti (--to kitti), or give --est-times", str(info["path"]))
    for path, traj, fmt in jobs:
        write_trajectory(path, traj, fmt)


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
    sys.stdout.write(to_json_text(obj))  # built whole first: a failure prints nothing half-done


def errors_path(base: str, index: int, count: int, name: str, default_ext: str = ".csv") -> str:
    """The file of result ``index`` of ``count`` named ``name`` (a file name part, see
    :func:`~slameval.cli.inputs.estimate_specs`) for a per-result output given ``base``: ``base`` itself for one
    result, else ``STEM_<index + 1>_<name>.EXT`` (EXT: base's, or ``default_ext``)."""
    if count == 1:
        return base
    stem, ext = os.path.splitext(base)
    return f"{stem}_{index + 1}_{safe_filename(name)}{ext or default_ext}"
