"""``slameval calibrate REF EST``: the estimate's body frame in the reference's (the extrinsic)
and the clock offset, fitted jointly, with their 95 % intervals."""

from __future__ import annotations

import argparse

from slameval.cli import arguments, inputs, outputs
from slameval.cli.options import add_options, options_from
from slameval.cli.rendering import ordinal
from slameval.core.associate import SyncOptions
from slameval.core.calibration import CalibrateOptions, Calibration, calibrate


def add_parser(p: argparse.ArgumentParser) -> None:
    p.add_argument("ref", metavar="REF", help="reference (ground truth) trajectory")
    p.add_argument("est", metavar="EST", help="estimated trajectory")
    arguments.add_input_options(p)
    groups = {name: p.add_argument_group(name) for name in ("association", "alignment")}
    add_options(p, CalibrateOptions, groups)
    add_options(p, SyncOptions, groups)
    g = p.add_argument_group("output")
    g.add_argument("--json", action="store_true", help="one JSON object on stdout")
    g.add_argument("-q", "--quiet", action="store_true", help="no warnings")


def run(args: argparse.Namespace) -> int:
    options = options_from(CalibrateOptions, args)
    sync = inputs.sync_options(args)
    outputs.check_outputs(args, inputs.metric_inputs(args, [(args.ref, args.est)]))
    ref, ref_info = inputs.load(args.ref, "ref", args)
    est, est_info = inputs.load(args.est, "est", args)
    found = calibrate(ref, est, options, sync=sync)
    if args.json:
        outputs.emit_json(dict(found.to_dict(), ref=ref_info, est=est_info))
    else:
        print(render(found, args.quiet))
    return 0


def render(c: Calibration, quiet: bool = False) -> str:
    """The offset (jointly fitted) and the extrinsic, each with its 95 % interval, the fit's
    residuals, then its warnings."""
    x = c.extrinsic
    lines = []
    if x.offset_s is not None and x.offset_ci95_s is not None:
        lo, hi = x.offset_ci95_s
        alone = (f" (alone: {c.time_offset.estimated_s:+.5f} s)" if c.time_offset is not None else "")
        lines.append(f"offset: {x.offset_s:+.5f} s (95 % {lo:+.5f} .. {hi:+.5f}), add it to the estimate's stamps "
                     f"(--offset {x.offset_s:.5f}){alone}")
    q, t = x.rotation_xyzw, x.translation_m
    rot_ci = " / ".join("held" if h is None else f"+-{h:.3g}" for h in x.rotation_ci95_deg or ())
    lev_ci = " / ".join("held" if h is None else f"+-{h:.3g}" for h in x.translation_ci95_m or ())
    lines.append(f"extrinsic rotation: {x.rotation_deg:.4f} deg, q xyzw {q[0]:.6f} {q[1]:.6f} {q[2]:.6f} {q[3]:.6f} "
                 f"(95 % {rot_ci} deg about the estimate body's x / y / z)")
    lines.append(f"extrinsic lever arm: {t[0]:+.4f} {t[1]:+.4f} {t[2]:+.4f} m (95 % {lev_ci} m along the reference "
                 "body's x / y / z; held: an axis an unobservable part leans on, X being 0 along that part)")
    every = f" (every {ordinal(x.stride)})" if x.stride > 1 else ""
    lines.append(f"  apply it: --extrinsic \"{t[0]:.6g} {t[1]:.6g} {t[2]:.6g} {q[0]:.6g} {q[1]:.6g} {q[2]:.6g} "
                 f"{q[3]:.6g}\"; est = W ref X, from {x.n_used} poses{every}"
                 f", {x.method} world fit (scale {x.scale:.6g}); residuals {x.residual_rms_m:.4g} m, "
                 f"{x.residual_rms_deg:.4g} deg RMS")
    if not quiet:
        lines += [f"  warning: {w.message}" for w in x.warnings]
    return "\n".join(lines)
