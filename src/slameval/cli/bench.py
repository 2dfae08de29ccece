"""``slameval bench CONFIG``: every algorithm x sequence x trial x metric, tables, gates, history."""

from __future__ import annotations

import argparse
import math
import os
import sys

from slameval.cli import arguments
from slameval.core.errors import SlamevalError
from slameval.formats.output_paths import atomic_write, check_paths
from slameval.output.markup import plain_text
from slameval.output.progress import is_quiet, set_quiet


def add_parser(p: argparse.ArgumentParser) -> None:
    from slameval.runs.rpg_tree import RPG_EST_TYPES

    p.add_argument("config", metavar="CONFIG", nargs="?", help="benchmark config (.yaml, .yml or .toml)")
    p.add_argument("--rpg-tree", metavar="DIR",
                   help="read an rpg_trajectory_evaluation results tree <platform>/<alg>/<platform>_<alg>_<dataset>/")
    p.add_argument("--rpg-est-type", action="append", metavar="TYPE", choices=tuple(RPG_EST_TYPES),
                   help="with --rpg-tree: the estimates read, as rpg's --est_types: traj_est "
                        "(stamped_traj_estimate*.txt, the default), pose_graph (stamped_pose_graph_estimate*.txt), "
                        "ba_estimate (stamped_ba_estimate*.txt); may repeat: each type is an algorithm, "
                        "FOLDER_TYPE but for traj_est")
    g = p.add_argument_group("execution")
    g.add_argument("-j", "--jobs", type=int, metavar="N", help="worker processes (default: all cores)")
    g.add_argument("--scheduler", metavar="ADDR",
                   help="run on the Dask cluster at tcp://HOST:PORT (or 'local' / 'local:N' for a LocalCluster)")
    g.add_argument("--scheduler-timeout", type=float, default=15.0, metavar="S",
                   help="seconds to wait for the scheduler to answer, 1 to 86400 (default 15)")
    g.add_argument("--max-runs", type=int, metavar="N",
                   help="refuse a benchmark of more runs than this (trials x sequences x metrics; default 100000)")
    g = p.add_argument_group("tables")
    g.add_argument("--format", choices=("md", "csv", "latex", "json"), default="md",
                   help="what is printed on stdout (default md)")
    g.add_argument("-o", "--output", action="append", default=[], metavar="FILE",
                   help="also write the tables to FILE: .md, .csv, .tex or .json (the results, for compare); "
                        "repeatable")
    g.add_argument("--stat", metavar="VALUE", help="value shown (default: rmse, kitti t_err_pct, rel trans_pct.mean)")
    g.add_argument("--cell", choices=("rpg", "mean", "median", "min", "max", "std", "pooled"), default="rpg",
                   help="cell over trials: rpg 'mean, median (min - max)' (default), one statistic, or pooled errors")
    g.add_argument("--digits", type=int, default=4, metavar="N", help="significant digits, 1..17 (default 4)")
    g.add_argument("--plot", metavar="DIR", help="write box plots and overview figures (PNG) into DIR")
    arguments.add_plot_range(g, "the value scale of every box plot")
    g.add_argument("--report", metavar="FILE.html", help="write a self-contained HTML report of the benchmark")
    g = p.add_argument_group("regression gates")
    g.add_argument("--fail-if", action="append", default=[], metavar="EXPR",
                   help="exit 1 when e.g. 'ape.rmse > 0.05', 'fr2_*: kitti.t_err_pct > 1.2', "
                        "'mean(ape.rmse_pct) > 0.5' holds for a run; repeatable")
    g.add_argument("--junit", metavar="FILE.xml", help="JUnit XML: one test case per run and gate")
    g = p.add_argument_group("history")
    g.add_argument("--record", dest="record", action="store_true", default=True,
                   help="store every result in the history database (default)")
    g.add_argument("--no-record", dest="record", action="store_false", help="do not touch the history")
    g.add_argument("--db", metavar="PATH", default="slameval.db", help="history database (default ./slameval.db)")
    g.add_argument("--label", action="append", default=[], metavar="KEY=VALUE",
                   help="free label of this history entry, e.g. commit=abc123; repeatable")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar or warnings")


def check_digits(digits: int) -> None:
    """``--digits`` of bench, compare and history: 1..17 significant digits."""
    from slameval.runs.bench_tables import check_digits as check

    check(digits, "--digits")


def check_count(flag: str, n: int | None, minimum: int = 1) -> None:
    """A count flag (``--jobs``, ``--limit``, ...) is at least ``minimum`` when given."""
    if n is not None and n < minimum:
        raise SlamevalError(f"{flag} must be at least {minimum}, got {n}")


def check_amount(flag: str, x: float) -> None:
    """A number flag is finite and >= 0."""
    if not math.isfinite(x) or x < 0:
        raise SlamevalError(f"{flag} must be a finite number >= 0, got {x}")


def parse_labels(items: list[str]) -> dict:
    out = {}
    for item in items:
        k, sep, v = item.partition("=")
        if not sep or not k.strip():
            raise SlamevalError(f"--label takes KEY=VALUE, got {item!r}")
        out[k.strip()] = v.strip()
    return out


def output_format(path: str) -> str:
    from slameval.runs.bench_tables import EXTENSIONS

    ext = os.path.splitext(path)[1].lower()
    if ext not in EXTENSIONS:
        raise SlamevalError(f"-o: cannot tell the table format from {ext or 'no extension'!r}; name it .md, .csv, "
                            ".tex or .json", path)
    return EXTENSIONS[ext]


def run(args: argparse.Namespace) -> int:
    before = is_quiet()
    if args.quiet:
        set_quiet(True)
    try:
        return _run(args)
    finally:
        set_quiet(before)


def _run(args: argparse.Namespace) -> int:
    from slameval.runs import load_config, run_bench
    from slameval.runs.bench_tables import render
    from slameval.runs.dask_cluster import check_scheduler, check_timeout
    from slameval.runs.gates import failed_table, junit_xml
    from slameval.runs.history import database_files

    check_count("--jobs", args.jobs)
    check_count("--max-runs", args.max_runs)
    check_timeout(args.scheduler_timeout)
    if args.scheduler is not None:
        check_scheduler(args.scheduler)
    check_digits(args.digits)
    labels = parse_labels(args.label)
    formats = [(p, output_format(p)) for p in args.output]
    db_files = database_files(args.db) if args.record else []
    outputs = [("-o", p) for p in args.output] + [("--junit", args.junit), ("--report", args.report)] + [
        ("--db" if k == 0 else "--db's SQLite side file", p) for k, p in enumerate(db_files)]
    check_paths([("CONFIG", args.config), ("--rpg-tree", args.rpg_tree)], outputs)
    more = {} if args.max_runs is None else {"max_runs": args.max_runs}
    if args.rpg_est_type is not None:
        if args.rpg_tree is None:
            raise SlamevalError("--rpg-est-type chooses the estimates of an rpg tree: give --rpg-tree DIR too")
        more["rpg_est_types"] = tuple(args.rpg_est_type)
    config = load_config(args.config, args.rpg_tree, extra_gates=args.fail_if, **more)  # all, before any work
    named = {(role, path) for task in config.tasks for role, path in (
        ("REF", task.ref), ("EST", task.est), ("times", task.ref_read.times), ("times", task.est_read.times)) if path}
    check_paths(sorted(named), outputs)  # nor any file the config names
    if args.stat:
        from slameval.runs.metric_specs import STAT_KEYS

        if not any(m.metric.knows(args.stat) for m in config.metrics) and args.stat not in STAT_KEYS:
            raise SlamevalError(f"--stat {args.stat}: no metric of this benchmark has that value; "
                                f"{config.metrics[0].name} has {', '.join(config.metrics[0].metric.value_names)}")
    results = run_bench(config, jobs=args.jobs, scheduler=args.scheduler, db=args.db if args.record else None,
                        labels=labels, argv=sys.argv[1:], progress=not args.quiet,
                        scheduler_timeout=args.scheduler_timeout)
    if not args.quiet:
        seen = set()
        for o in results.outcomes:
            for w in o.warnings:
                if w not in seen:
                    seen.add(w)
                    print(f"slameval: warning: {plain_text(w)}", file=sys.stderr)

    for path, fmt in formats:
        atomic_write(path, render(results, fmt, args.stat, args.cell, args.digits))
    if args.junit:
        atomic_write(args.junit, junit_xml(results.checks, results.runs, seconds=results.seconds))
    pngs = None
    if args.plot or args.report:
        from slameval.runs.figures import figure_pngs

        pngs = figure_pngs(results, args.stat, args.plot_range)
    if args.plot:
        from slameval.runs.figures import write_plots

        write_plots(results, args.plot, args.stat, pngs)
    if args.report:
        from slameval.runs.report import write_bench_report

        write_bench_report(results, args.report, stat=args.stat, cell=args.cell, digits=args.digits,
                           argv=sys.argv[1:], pngs=pngs)
    sys.stdout.write(render(results, args.format, args.stat, args.cell, args.digits))
    bad = results.failed_checks
    if results.checks:
        gate_out = sys.stdout if args.format == "md" else sys.stderr
        if bad:
            print(f"\n### Regression gates: {len(bad)} of {len(results.checks)} checks failed\n", file=gate_out)
            print(failed_table(results.checks), file=gate_out)
        else:
            print(f"\nRegression gates: all {len(results.checks)} checks passed.", file=gate_out)
    if results.n_failed and args.format != "md":
        print(f"slameval: {results.n_failed} of {len(results.outcomes)} runs failed (see the results)",
              file=sys.stderr)
    if results.bench_id is not None and not args.quiet:
        print(f"slameval: recorded as history entry {results.bench_id} in {plain_text(args.db)}", file=sys.stderr)
    return 1 if bad else 0
