"""``slameval rpe REF EST [EST ...]``: relative pose error over fixed deltas.

``--delta`` may repeat: one result per delta and estimate (estimate-major order), each row of
the table labelled with its delta, JSON ``{"results": [...]}`` with each result's ``delta``."""

from __future__ import annotations

import argparse

from slameval.cli import arguments, per_estimate, rendering
from slameval.cli.options import options_from
from slameval.cli.result_checks import ResultChecks
from slameval.core.timestamps import ns_to_seconds_text
from slameval.formats.output_paths import atomic_write
from slameval.metrics.motion import RELATION_TITLES
from slameval.metrics.relative import RpeOptions, RpeResult, rpe
from slameval.output.markup import plain_text


def add_parser(p: argparse.ArgumentParser) -> None:
    arguments.add_per_estimate_arguments(p, RpeOptions, checks=True, repeat=("delta",))


def run(args: argparse.Namespace) -> int:
    deltas = args.delta if args.delta is not None else [RpeOptions.delta]
    options = [options_from(RpeOptions, args, delta=d) for d in deltas]
    checks = options_from(ResultChecks, args)
    if len(options) == 1:
        return per_estimate.run_per_estimate(args, lambda ref, est, sync: rpe(ref, est, options[0], sync=sync),
                                             save_errors, render, checks)
    return per_estimate.run_per_estimate(args, [(delta_name(o.delta, o.delta_unit), _evaluate(o)) for o in options],
                                   save_errors, render, checks)


def delta_name(delta: float, unit: str) -> str:
    """A result's delta as its label says it: ``delta 100 m``."""
    return f"delta {delta:g} {unit}"


def _evaluate(o: RpeOptions):
    return lambda ref, est, sync: rpe(ref, est, o, sync=sync)


def save_errors(path: str, res: RpeResult) -> None:
    stamps = res.est_aligned.stamps_ns
    if stamps is not None:
        a, b = ns_to_seconds_text(stamps[res.first]), ns_to_seconds_text(stamps[res.second])
        head = "stamp_i_s,stamp_j_s"
    else:
        a, b = [str(x) for x in res.first.tolist()], [str(x) for x in res.second.tolist()]
        head = "index_i,index_j"
    rows = [f"{x},{y},{e!r}" for x, y, e in zip(a, b, res.errors.tolist())]
    atomic_write(path, f"{head},rpe_{res.relation}_{res.unit}\n" + "\n".join(rows) + "\n")


def render(results: list[tuple[RpeResult, dict]], ref_info: dict) -> str:
    first = results[0][0]
    kind = "all pairs" if first.all_pairs else "consecutive pairs"
    several = len({res.delta for res, _ in results}) > 1
    deltas = (", ".join(dict.fromkeys(f"{res.delta:g}" for res, _ in results)) if several else f"{first.delta:g}")
    lines = [f"RPE {RELATION_TITLES[first.relation]} ({first.unit}) for delta{'s' if several else ''} {deltas} "
             f"{first.delta_unit} ({kind}), {first.alignment.title}; reference {plain_text(ref_info['path'])} "
             f"({ref_info['format']}, {ref_info['n']} poses)"]
    rows = []
    for res, info in results:
        suffix = delta_name(res.delta, res.delta_unit) if several else ""
        lines.append(f"{rendering.estimate_heading(info, suffix)}: {res.sync.n_matched} matched poses "
                     f"({res.sync.method}), {len(res.errors)} pairs{rendering.describe_coverage(res)}")
        lines += rendering.warning_lines(res)
        if res.alignment.method != "none":
            lines += ["  " + x for x in [rendering.describe_alignment(res.alignment), *res.alignment.describe_fit()]]
        offset = rendering.time_offset_line(res)
        if offset is not None:
            lines.append("  " + offset)
        if res.extrinsic is not None:
            lines.append("  " + res.extrinsic.line())
        rows.append((rendering.row_label(info, suffix), res.stats.to_dict()))
    lines.append(rendering.stats_table(rows, first.unit))
    return "\n".join(lines)
