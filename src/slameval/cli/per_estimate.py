"""A REF EST [EST ...] command run estimate by estimate: each evaluated, printed, saved and drawn,
then the result checks and their exit status."""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING, Any

from slameval.cli.inputs import estimate_specs, load, metric_inputs, sync_options
from slameval.cli.options import with_flags
from slameval.cli.outputs import (
    aligned_estimate,
    check_outputs,
    draw,
    emit_json,
    output_files,
    result_options,
    save_aligned,
    save_results,
)
from slameval.cli.rendering import estimate_heading
from slameval.cli.result_checks import check_results
from slameval.core.associate import SyncOptions
from slameval.core.errors import SlamevalError
from slameval.core.trajectory import Trajectory
from slameval.formats.output_paths import safe_filename
from slameval.output.markup import plain_text
from slameval.output.progress import iterate

if TYPE_CHECKING:
    from collections.abc import Callable

    from slameval.cli.result_checks import ResultChecks

    # a metric of one pair: ``evaluate(ref, est, sync)`` -> its result
    Evaluate = Callable[[Trajectory, Trajectory, SyncOptions], Any]


def run_per_estimate(args: argparse.Namespace, evaluate: Evaluate | list[tuple[str, Evaluate]], save_errors, render,
                     checks: ResultChecks | None = None) -> int:
    """The body of a REF EST [EST ...] metric command: ``evaluate(ref, est, sync)`` for each
    estimate (:func:`~slameval.cli.inputs.estimate_specs`), or, for a list of (name, function), each function for
    each estimate (one result each, the name added to the estimate's label: rpe's deltas);
    then --save-errors, --save-results, --save-aligned, --plot / --report, and --json (one
    result: its object; several: ``{"results": [...]}`` in estimate-major order) or the text
    table; then the result ``checks`` (a warning with --fail-on-warning: exit 2 with its line;
    a coverage below --min-coverage: exit 1 with one line).

    Each result's ``est`` is the estimate's description with its ``label``."""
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


def apply_checks(checks: ResultChecks | None, results: list[tuple[str, Any]], command: str | None) -> int:
    """The exit status of ``checks`` on ``results`` [(label, result)]: 0 when they pass; a
    failed --fail-on-warning raises its error (exit 2, one line); a failed gate prints its
    line and gives 1."""
    if checks is None:
        return 0
    line = check_results(results, checks)
    if line is None:
        return 0
    print(f"slameval: {plain_text(with_flags(line, command))}", file=sys.stderr)
    return 1  # a gate failed, as bench --fail-if
