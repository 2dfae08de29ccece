"""``slameval rel REF EST``: sub-trajectory relative errors (rpg_trajectory_evaluation)."""

from __future__ import annotations

import argparse

from slameval.cli import arguments, per_estimate, rendering
from slameval.cli.options import options_from
from slameval.formats.output_paths import atomic_write
from slameval.metrics.subtrajectory import ERROR_KINDS, ERROR_UNITS, RelOptions, RelResult, rel
from slameval.output.markup import plain_text


def add_parser(p: argparse.ArgumentParser) -> None:
    arguments.add_per_estimate_arguments(p, RelOptions)


def run(args: argparse.Namespace) -> int:
    options = options_from(RelOptions, args)
    return per_estimate.run_per_estimate(args, lambda ref, est, sync: rel(ref, est, options, sync=sync),
                                         save_errors, render)


def save_errors(path: str, res: RelResult) -> None:
    head = "length_m,start_index,end_index," + ",".join(f"{k}_{ERROR_UNITS[k].replace('/', '_per_')}"
                                                      for k in ERROR_KINDS)
    rows = []
    for x in res.lengths:
        cols = [x.errors[k].tolist() for k in ERROR_KINDS]
        for n, (i, j) in enumerate(zip(x.first.tolist(), x.second.tolist())):
            rows.append(f"{x.length!r},{i},{j}," + ",".join(repr(c[n]) for c in cols))
    atomic_write(path, head + "\n" + "\n".join(rows) + "\n")


def render(results: list[tuple[RelResult, dict]], ref_info: dict) -> str:
    first = results[0][0]
    lines = [f"relative error over sub-trajectories (rpg), reference {plain_text(ref_info['path'])} "
             f"(path {first.ref_path_length:.4g} m)"]
    for res, info in results:
        lines.append(f"{rendering.estimate_heading(info)}: {res.sync.n_matched} matched poses; "
                     f"{rendering.describe_alignment(res.alignment)} (only its scale enters these errors)")
        lines.append(f"{'length m':>9} {'n':>6} {'trans m rmse':>12} {'median':>9} {'trans %':>8} "
                     f"{'rot deg':>8} {'deg/m':>8} {'yaw deg':>8} {'grav deg':>8}   (means unless said)")
        for x in res.lengths:
            s = x.stats
            lines.append(f"{x.length:9g} {x.n:6d} {s['trans'].rmse:12.5g} {s['trans'].median:9.5g} "
                         f"{s['trans_pct'].mean:8.4g} {s['rot'].mean:8.4g} {s['rot_per_m'].mean:8.4g} "
                         f"{s['yaw'].mean:8.4g} {s['gravity'].mean:8.4g}")
    return "\n".join(lines)
