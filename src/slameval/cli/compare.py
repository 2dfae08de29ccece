"""``slameval compare BASELINE CURRENT``: per run, how each metric changed, and what got worse;
or two saved results (``--save-results``) compared with each other."""

from __future__ import annotations

import argparse
import json
import sys

from slameval.core.errors import SlamevalError


def add_parser(p: argparse.ArgumentParser) -> None:
    p.add_argument("baseline", metavar="BASELINE",
                   help="results file (slameval bench -o FILE.json), history entry @ID (@-1: the latest), or a "
                        "saved result (ape|rpe|kitti|rel --save-results FILE.json, evo_ape|evo_rpe --save_results "
                        "FILE.zip)")
    p.add_argument("current", metavar="CURRENT", help="the same, to compare with the baseline")
    p.add_argument("--db", metavar="PATH", default="slameval.db",
                   help="history database for @ID (default ./slameval.db)")
    p.add_argument("--value", action="append", default=[], metavar="KEY",
                   help="value to compare, e.g. rmse, median, t_err_pct; repeatable (default: each metric's "
                        "headline values: ape rmse and rmse_pct, rpe rmse, kitti t_err_pct and r_err_deg_per_100m, "
                        "rel trans_pct.mean and rot_per_m.mean)")
    p.add_argument("--rel-tol", type=float, default=0.05, metavar="F",
                   help="worse when the value grew by more than this fraction of the baseline (default 0.05)")
    p.add_argument("--abs-tol", type=float, default=0.0, metavar="X",
                   help="... and by more than this absolute amount (default 0)")
    p.add_argument("--changes-only", action="store_true", help="leave out the rows that stayed the same")
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.add_argument("--fail-on-worse", action="store_true",
                   help="exit 1 when a run got worse, newly failed or is missing")
    p.add_argument("--significant", action="store_true",
                   help="worse (better) only when, beyond the tolerances, the confidence intervals (ape --ci) do "
                        "not overlap; values without intervals are 'untested'; exit 2 when no value has them")
    p.add_argument("--digits", type=int, default=4, metavar="N", help="significant digits, 1..17 (default 4)")


def run(args: argparse.Namespace) -> int:
    from slameval.cli.bench import check_amount, check_digits
    from slameval.runs.compare import compare, load_source, render

    check_amount("--rel-tol", args.rel_tol)
    check_amount("--abs-tol", args.abs_tol)
    check_digits(args.digits)
    base_name, base, base_what = load_source(args.baseline, args.db)
    cur_name, cur, cur_what = load_source(args.current, args.db)
    if base_what != cur_what:
        raise SlamevalError(f"compare takes two bench results or two saved results: {args.baseline} is a "
                            f"{'saved result' if base_what == 'result' else 'bench result'}, {args.current} "
                            f"{'is not' if base_what == 'result' else 'is a saved result'}")
    if base_what == "result" and base[0]["kind"] != cur[0]["kind"]:
        raise SlamevalError(f"the baseline is a saved {base[0]['kind']} result, the current a saved "
                            f"{cur[0]['kind']} result: compare results of one metric")
    known = {k for r in base + cur if isinstance(r.get("values"), dict) for k in r["values"]}
    unknown = [v for v in args.value if v not in known]
    if unknown and known:
        raise SlamevalError(f"--value {unknown[0]}: no run of either results has that value; they have "
                            f"{', '.join(sorted(known))}")
    changes = compare(base, cur, args.value or None, args.rel_tol, args.abs_tol, args.significant)
    if args.significant and not any(c.baseline_ci and c.current_ci for c in changes):
        raise SlamevalError("--significant: no compared value has a confidence interval in both results "
                            "(evaluate with --ci LEVEL, e.g. ape --ci 95)")
    regressions = [c for c in changes if c.is_regression]
    if args.json:
        json.dump({"baseline": base_name, "current": cur_name, "rel_tol": args.rel_tol, "abs_tol": args.abs_tol,
                   "significant": args.significant,
                   "n_regressions": len(regressions), "changes": [c.to_dict() for c in changes]},
                  sys.stdout, indent=1, allow_nan=False)
        sys.stdout.write("\n")
    else:
        sys.stdout.write(render(changes, base_name, cur_name, args.digits, args.changes_only))
    return 1 if (args.fail_on_worse and regressions) else 0
