"""``slameval offset REF EST``: the time offset between the estimate's clock and the reference's."""

from __future__ import annotations

import argparse

from slameval.cli import arguments, inputs, outputs
from slameval.cli.options import add_options
from slameval.cli.rendering import ordinal
from slameval.core.alignment import AlignOptions
from slameval.core.associate import SyncOptions
from slameval.core.offset_options import OffsetOptions
from slameval.core.time_offset import TimeOffset, estimate_time_offset


def add_parser(p: argparse.ArgumentParser) -> None:
    p.add_argument("ref", metavar="REF", help="reference (ground truth) trajectory")
    p.add_argument("est", metavar="EST", help="estimated trajectory")
    arguments.add_input_options(p)
    groups = {name: p.add_argument_group(name) for name in ("association", "alignment")}
    add_options(p, OffsetOptions, groups, only=("offset.range",), prefix="offset.")
    add_options(p, AlignOptions, groups, only=("align.method",), prefix="align.", defaults=AlignOptions("se3"))
    add_options(p, SyncOptions, groups)
    g = p.add_argument_group("output")
    g.add_argument("--json", action="store_true", help="one JSON object on stdout")
    g.add_argument("-q", "--quiet", action="store_true", help="no warnings")


def run(args: argparse.Namespace) -> int:
    sync = inputs.sync_options(args)
    outputs.check_outputs(args, inputs.metric_inputs(args, [(args.ref, args.est)]))
    ref, ref_info = inputs.load(args.ref, "ref", args)
    est, est_info = inputs.load(args.est, "est", args)
    found = estimate_time_offset(ref, est, offset_range=getattr(args, "offset.range"),
                                 align=getattr(args, "align.method"), sync=sync)
    if args.json:
        outputs.emit_json(dict(found.to_dict(), ref=ref_info, est=est_info))
    else:
        print(render(found))
    return 0


def render(o: TimeOffset) -> str:
    """Two lines: the offset with its interval and the RMSE it gives, then how it was found."""
    lo, hi = o.ci95_s
    coarse = (f"coarse {o.coarse_s:+.4f} s (motion-profile correlation {o.correlation:.3f})"
              if o.correlation is not None else "no coarse search (the range is within the refinement's)")
    sub = f", every {ordinal(o.stride)}" if o.stride > 1 else ""
    return (f"offset: {o.estimated_s:+.5f} s (95 % {lo:+.5f} .. {hi:+.5f}), add it to the estimate's stamps "
            f"(--offset {o.estimated_s:.5f}); RMSE {o.rmse_m:.4f} m at it, {o.rmse_start_m:.4f} m at "
            f"{o.start_s:g}\n"
            f"  from {o.n_used} pose pairs {o.lag_s:g} s apart{sub} ({o.align} fit of their motion) within "
            f"{o.start_s:g} +- {o.range_s:g} s; {coarse}" + (f"\n  warning: {o.distrust()}" if not o.trusted else ""))
