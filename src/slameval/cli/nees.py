"""``slameval nees REF EST [EST ...]``: is the estimator's covariance honest, over N runs?

The ESTs are N runs of one system with covariances (ov_eval's 20-column files, or bag topics of
PoseWithCovarianceStamped / Odometry); each is associated and aligned as ape does, and the
average NEES per reference timestep is judged against the chi-square bounds for N runs
(:mod:`slameval.metrics.consistency`).
"""

from __future__ import annotations

import argparse
import os

from slameval.cli import arguments, inputs, outputs, rendering
from slameval.cli.options import add_options, options_from
from slameval.core.associate import SyncOptions
from slameval.core.errors import SlamevalError
from slameval.core.trajectory import Trajectory
from slameval.formats.output_paths import check_paths
from slameval.metrics.consistency import ConsistencyOptions, ConsistencyResult, nees_consistency
from slameval.output.markup import plain_text
from slameval.output.progress import iterate


def add_parser(p: argparse.ArgumentParser) -> None:
    p.add_argument("ref", metavar="REF", help="reference (ground truth) trajectory")
    p.add_argument("est", metavar="EST", nargs="+", help="the runs: estimates of one system with covariances")
    arguments.add_input_options(p, several_topics=True)
    groups = {name: p.add_argument_group(name) for name in ("association", "alignment", "consistency")}
    add_options(p, ConsistencyOptions, groups)
    add_options(p, SyncOptions, groups)
    g = p.add_argument_group("output")
    g.add_argument("--label", action="append", metavar="NAME", help="each run's name, once per run, in order")
    g.add_argument("--json", action="store_true", help="one JSON object on stdout")
    g.add_argument("--plot", metavar="FILE", help="draw the ANEES over time with its bounds to FILE (.png, .pdf, .svg)")
    g.add_argument("--plot-envelope", metavar="FILE",
                   help="draw one run's error per axis (x y z roll pitch yaw) with the +-3 sigma envelope of its "
                        "covariance to FILE (.png, .pdf, .svg)")
    g.add_argument("--envelope-run", type=int, default=1, metavar="I",
                   help="the run --plot-envelope draws (1 for the first EST; default 1)")
    g.add_argument("-q", "--quiet", action="store_true", help="no warnings or progress")


def run(args: argparse.Namespace) -> int:
    specs = inputs.estimate_specs(args)
    if not 1 <= args.envelope_run <= len(specs):
        raise SlamevalError(f"--envelope-run {args.envelope_run}: there are {len(specs)} runs; give 1 .. {len(specs)}")
    named = inputs.metric_inputs(args, [(args.ref, e) for e in args.est])
    written = [("--plot", args.plot), ("--plot-envelope", args.plot_envelope),
               ("--json", "-" if args.json else None)]
    check_paths(named, written, stdout_ok=("--json",))
    for path in (args.plot, args.plot_envelope):
        if path:
            from slameval.output.figures import figure_format

            figure_format(path)
    seen = [(os.path.realpath(s.path), s.topic) for s in specs]
    twice = next((s for s, key in zip(specs, seen) if seen.count(key) > 1), None)
    if twice is not None:  # one run counted twice would tighten the bounds as an independent one
        raise SlamevalError(f"the run {twice.path}{' topic ' + twice.topic if twice.topic else ''} is given twice: "
                            "the runs must be independent; give each once")
    ref, ref_info = inputs.load(args.ref, "ref", args)
    runs: list[Trajectory] = []
    infos: list[dict] = []
    for spec in iterate(specs, "runs", enabled=len(specs) > 1):
        est, info = inputs.load(spec.path, "est", args, spec.topic)
        if not est.has_covariances:
            raise SlamevalError(f"run {len(runs) + 1}{' topic ' + spec.topic if spec.topic else ''} has no "
                                "covariances: give estimates with covariances (ov_eval's 20-column files, "
                                "PoseWithCovarianceStamped or Odometry topics)", spec.path)
        info["label"] = spec.label
        runs.append(est)
        infos.append(info)
    result = nees_consistency(ref, runs, options_from(ConsistencyOptions, args), sync=inputs.sync_options(args))
    if args.plot or args.plot_envelope:
        from slameval.output.consistency_figures import plot_anees, plot_envelope

        if args.plot:
            plot_anees(result, args.plot, quiet=args.quiet)
        if args.plot_envelope:
            i = args.envelope_run - 1
            plot_envelope(result.runs[i], args.plot_envelope, infos[i]["label"], quiet=args.quiet)
    if args.json:
        obj = result.to_dict()
        obj["ref"] = ref_info
        for run_obj, info in zip(obj["runs"], infos):
            run_obj["est"] = info
        outputs.emit_json(obj)
    else:
        print(render(result, ref_info, infos, quiet=args.quiet))
    return 0


def render(result: ConsistencyResult, ref_info: dict, infos: list[dict], quiet: bool = False) -> str:
    """The text output: the verdict, each part's ANEES against its bounds, and each run's NEES
    (and the warnings, unless ``quiet``)."""
    first = result.runs[0]
    lines = [f"NEES over {result.n_runs} run{'s' if result.n_runs > 1 else ''}, {first.alignment.title}; reference "
             f"{plain_text(ref_info['path'])} ({ref_info['format']}, {ref_info['n']} poses): {result.verdict}"]
    if not quiet:
        lines += [f"  warning: {plain_text(w.message)}" for w in result.warnings]
    titles = {"planar": "planar (x, y, yaw)"}
    for name, part in result.parts.items():
        lo, hi = part.bounds
        lines.append(f"  {titles.get(name, name)}: ANEES mean {part.mean:.4g} (consistent: {part.dof}) over "
                     f"{part.anees.size} timesteps; 95 % bounds for {part.n_runs} run{'s' if part.n_runs > 1 else ''} "
                     f"{lo:.4g} .. {hi:.4g}; "
                     f"{100 * part.frac_outside:.1f} % outside ({100 * part.frac_above:.1f} % above, "
                     f"{100 * part.frac_below:.1f} % below; at most {100 * result.max_outside:g} % for consistent): "
                     f"{part.verdict}")
    label_w = max([len("run")] + [len(rendering.row_label(i)) for i in infos])
    names = [n for n in ("position", "orientation", "planar") if any(
        r.nees is not None and n in r.nees.parts() for r in result.runs)]
    lines.append(f"{'run':<{label_w}}  {'pairs':>7}" + "".join(f"  {n + ' NEES':>16}" for n in names))
    for res, info in zip(result.runs, infos):
        parts = {} if res.nees is None else res.nees.parts()
        cells = "".join(f"  {parts[n].mean:>16.4g}" if n in parts else f"  {'-':>16}" for n in names)
        lines.append(f"{rendering.row_label(info):<{label_w}}  {res.sync.n_matched:>7d}{cells}")
    for res, info in zip(result.runs, infos if not quiet else []):
        lines += [f"  {rendering.row_label(info)}: {line.strip()}" for line in rendering.warning_lines(res)]
    return "\n".join(lines)
