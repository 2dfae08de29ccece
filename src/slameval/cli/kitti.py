"""``slameval kitti REF EST``: the KITTI odometry benchmark's segment errors (devkit-exact)."""

from __future__ import annotations

import argparse
import os
import sys

from slameval.cli import arguments, inputs, outputs
from slameval.cli.options import options_from
from slameval.core.errors import SlamevalError
from slameval.formats import default_label
from slameval.formats.output_paths import atomic_write
from slameval.metrics.kitti import KittiOptions, KittiResult, kitti_odometry_pooled
from slameval.output.markup import csv_field, plain_text


def add_parser(p: argparse.ArgumentParser) -> None:
    p.add_argument("inputs", metavar="REF EST", nargs="*",
                   help="ground truth and estimate files, or two folders in the devkit's layout "
                        "(GT/[poses/]NN.txt and EST/[data/]NN.txt, paired by name)")
    p.add_argument("--pairs", nargs="+", metavar="FILE",
                   help="several sequences pooled as the devkit pools them: GT1 EST1 GT2 EST2 ...")
    out = arguments.add_metric_arguments(p, KittiOptions)
    out.add_argument("--label", metavar="NAME",
                     help="the result's name in the text, JSON (each inputs[].est.label) and --save-results file "
                          "(default: the (first) estimate's file name)")


def _devkit_pairs(gt_dir: str, est_dir: str) -> list[tuple[str, str]]:
    gt = os.path.join(gt_dir, "poses") if os.path.isdir(os.path.join(gt_dir, "poses")) else gt_dir
    est = os.path.join(est_dir, "data") if os.path.isdir(os.path.join(est_dir, "data")) else est_dir
    names = sorted(n for n in os.listdir(gt) if n.endswith(".txt"))
    if not names:
        raise SlamevalError(f"no sequence file NN.txt in {gt}")
    missing = [n for n in names if not os.path.isfile(os.path.join(est, n))]
    if missing:
        raise SlamevalError(f"no estimate for {', '.join(missing)} (ground truth in {gt}); the devkit needs one "
                            "per sequence: give --pairs to evaluate only some", est)
    return [(os.path.join(gt, n), os.path.join(est, n)) for n in names]


def input_pairs(args: argparse.Namespace) -> list[tuple[str, str]]:
    if args.pairs:
        if args.inputs:
            raise SlamevalError("give either REF EST or --pairs, not both")
        if len(args.pairs) % 2:
            raise SlamevalError(f"--pairs takes GT EST pairs, got an odd number of files ({len(args.pairs)})")
        return list(zip(args.pairs[::2], args.pairs[1::2]))
    if len(args.inputs) != 2:
        raise SlamevalError(f"kitti takes REF EST (or --pairs), got {len(args.inputs)} input(s)")
    ref, est = args.inputs
    if os.path.isdir(ref) and os.path.isdir(est):
        return _devkit_pairs(ref, est)
    return [(ref, est)]


def run(args: argparse.Namespace) -> int:
    paths = input_pairs(args)  # lists the folders of the devkit's layout; reads no file
    to_stdout = outputs.check_outputs(args, inputs.metric_inputs(args, paths))
    loaded, infos = [], []
    for ref_path, est_path in paths:
        ref, ref_info = inputs.load(ref_path, "ref", args)
        est, est_info = inputs.load(est_path, "est", args)
        loaded.append((ref, est))
        infos.append((ref_info, est_info))
    res = kitti_odometry_pooled(loaded, options_from(KittiOptions, args), sync=inputs.sync_options(args))
    label = args.label if args.label is not None else default_label(infos[0][1])
    for _, est_info in infos:  # the pooled result's name, as each per-estimate command's est.label
        est_info["label"] = label
    if args.save_errors:
        save_errors(args.save_errors, res, [p for p, _ in paths])
    if args.save_results:
        outputs.save_results(args.save_results, res, [r for r, _ in infos], [e for _, e in infos], label,
                            outputs.result_options(args, res))
    obj = dict(res.to_dict(), inputs=[{"ref": r, "est": e} for r, e in infos])
    outputs.draw(args, [(res, infos[0][1])], infos[0][0], obj)
    if args.json:
        outputs.emit_json(obj)
    else:
        print(render(res, infos, args.label), file=sys.stderr if to_stdout else sys.stdout)
    return 0


def save_errors(path: str, res: KittiResult, paths: list[str]) -> None:
    s = res.segments
    names = [csv_field(p) for p in paths]
    rows = [
        f"{names[q]},{f},{L!r},{t!r},{r!r},{v!r}"
        for q, f, L, t, r, v in zip(s.sequence.tolist(), s.first_frame.tolist(), s.length.tolist(),
                                     s.t_err.tolist(), s.r_err.tolist(), s.speed.tolist())
    ]
    atomic_write(path, "sequence,first_frame,length_m,t_err_m_per_m,r_err_rad_per_m,speed_m_per_s\n"
                 + "\n".join(rows) + "\n")


def render(res: KittiResult, infos: list[tuple[dict, dict]], label: str | None = None) -> str:
    if res.is_kitti_protocol:
        proto = "KITTI odometry protocol (devkit): segments of 100..800 m starting every 10 frames"
    else:
        proto = (f"CUSTOM protocol (not the KITTI benchmark's numbers): segments of "
                 f"{', '.join(f'{x:g}' for x in res.segment_lengths)} m every {res.step} frames")
    named = f"; label {plain_text(label)}" if label is not None else ""
    lines = [proto, f"no alignment (as the devkit){named}"]
    for ref_info, est_info in infos:
        lines.append(f"  {plain_text(est_info['path'])} against {plain_text(ref_info['path'])} "
                     f"({ref_info['n']} poses)")
    lines.append(f"t_err {res.t_err_pct:.4f} %   r_err {res.r_err_deg_per_100m:.4f} deg/100 m   "
                 f"over {res.n_segments} segments")
    lines.append(f"{'length m':>9}  {'t_err %':>8}  {'r_err deg/100m':>14}  {'n':>5}")
    for g in res.lengths:
        t = f"{g.t_err_pct:8.4f}" if g.t_err_pct is not None else f"{'-':>8}"
        r = f"{g.r_err_deg_per_100m:14.4f}" if g.r_err_deg_per_100m is not None else f"{'-':>14}"
        lines.append(f"{g.key:9g}  {t}  {r}  {g.n:5d}")
    return "\n".join(lines)
