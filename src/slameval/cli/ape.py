"""``slameval ape REF EST [EST ...]``: absolute pose error."""

from __future__ import annotations

import argparse

from slameval.cli import arguments, per_estimate, rendering
from slameval.cli.options import options_from
from slameval.cli.result_checks import ResultChecks
from slameval.core.timestamps import ns_to_seconds_text
from slameval.formats.output_paths import atomic_write
from slameval.metrics.absolute import ApeOptions, ApeResult, ape
from slameval.metrics.motion import RELATION_TITLES
from slameval.output.markup import plain_text


def add_parser(p: argparse.ArgumentParser) -> None:
    arguments.add_per_estimate_arguments(p, ApeOptions, checks=True)


def run(args: argparse.Namespace) -> int:
    options = options_from(ApeOptions, args)
    return per_estimate.run_per_estimate(args, lambda ref, est, sync: ape(ref, est, options, sync=sync),
                                         save_errors, render, options_from(ResultChecks, args))


def save_errors(path: str, res: ApeResult) -> None:
    stamps = res.stamps_ns
    stamp_text = ns_to_seconds_text(stamps) if stamps is not None else [str(i) for i in range(len(res.errors))]
    rows = [f"{s},{e!r}" for s, e in zip(stamp_text, res.errors.tolist())]
    col = "stamp_s" if stamps is not None else "index"
    atomic_write(path, f"{col},ape_{res.relation}_{res.unit}\n" + "\n".join(rows) + "\n")


def render(results: list[tuple[ApeResult, dict]], ref_info: dict) -> str:
    first = results[0][0]
    plane = f", projected to the {first.plane} plane" if first.plane else ""
    lines = [f"APE {RELATION_TITLES[first.relation]} ({first.unit}), {first.alignment.title}{plane}; "
             f"reference {plain_text(ref_info['path'])} ({ref_info['format']}, {ref_info['n']} poses)"]
    rows = []
    for res, info in results:
        s = res.sync
        extra = (f"; rmse {res.rmse_pct:.4g} % of the {res.path_length:.4g} m path" if res.rmse_pct is not None else "")
        offset = s.offset if res.time_offset is None else f"{s.offset:+.6f}"
        sync_txt = (f"{s.method}, {s.n_matched} pairs" if s.method == "index"
                    else f"{s.method} max-dt {s.max_dt} s offset {offset} s: {s.n_matched} pairs "
                         f"of {s.n_est} estimate poses")
        lines.append(f"{rendering.estimate_heading(info)}: {sync_txt}{extra}{rendering.describe_coverage(res)}")
        lines += rendering.warning_lines(res)
        lines += ["  " + x for x in [rendering.describe_alignment(res.alignment), *res.alignment.describe_fit()]]
        lines += ["  " + x for x in describe_additions(res)]
        rows.append((rendering.row_label(info), res.stats.to_dict()))
    lines.append(rendering.stats_table(rows, first.unit))
    return "\n".join(lines)


def describe_additions(res: ApeResult) -> list[str]:
    """The lines of what slameval adds to evo's result: the estimated time offset, the
    extrinsic, the RMSE's interval, the NEES and the diagnosis, each when computed."""
    lines = []
    offset = rendering.time_offset_line(res)
    if offset is not None:
        lines.append(offset)
    if res.extrinsic is not None:
        lines.append(res.extrinsic.line())
    if res.rmse_ci is not None:
        lines.append(f"rmse {res.stats.rmse:.6g} {res.unit}, {res.ci_level:g} % interval {res.rmse_ci[0]:.6g} .. "
                     f"{res.rmse_ci[1]:.6g} (moving block bootstrap)")
    if res.nees is not None:
        names = {"planar": "planar (x, y, yaw)"}
        parts = [f"{names.get(name, name)} mean {d.mean:.3g} ({100 * d.frac_outside_95:.1f} % outside the 95 % bounds)"
                 for name, d in res.nees.parts().items()]
        if parts:
            lines.append("NEES (3 for a consistent estimator): " + "; ".join(parts))
    if res.diagnosis is not None:
        lines.append(res.diagnosis.line())
    return lines
