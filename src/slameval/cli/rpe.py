"""``slameval rpe REF EST [EST ...]``: relative pose error over fixed deltas."""

from __future__ import annotations

import argparse

from slameval.cli import common
from slameval.cli.options import options_from
from slameval.core.timestamps import ns_to_seconds_text
from slameval.formats.write import atomic_write
from slameval.metrics.motion import RELATION_TITLES
from slameval.metrics.relative import RpeOptions, RpeResult, rpe


def add_parser(p: argparse.ArgumentParser) -> None:
    common.add_per_estimate_arguments(p, RpeOptions, checks=True)


def run(args: argparse.Namespace) -> int:
    from slameval.metrics.checks import ResultChecks

    options = options_from(RpeOptions, args)
    return common.run_per_estimate(args, lambda ref, est, sync: rpe(ref, est, options, sync=sync), save_errors, render,
                                   options_from(ResultChecks, args))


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
    lines = [f"RPE {RELATION_TITLES[first.relation]} ({first.unit}) for delta {first.delta:g} "
             f"{first.delta_unit} ({kind}), {first.alignment.title}; reference {ref_info['path']} "
             f"({ref_info['format']}, {ref_info['n']} poses)"]
    rows = []
    for res, info in results:
        lines.append(f"{info['path']}: {res.sync.n_matched} matched poses ({res.sync.method}), "
                     f"{len(res.errors)} pairs{common.describe_coverage(res)}")
        lines += common.warning_lines(res)
        if res.alignment.method != "none":
            lines += ["  " + x for x in [common.describe_alignment(res.alignment), *common.describe_fit(res.alignment)]]
        rows.append((info["path"], res.stats.to_dict()))
    lines.append(common.stats_table(rows, first.unit))
    return "\n".join(lines)
