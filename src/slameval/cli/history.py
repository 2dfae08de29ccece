"""``slameval history``: the recorded results over time, as a table, a figure or a report."""

from __future__ import annotations

import argparse
import csv
import io
import json
import sys
import time

from slameval.core.errors import SlamevalError
from slameval.output.markup import csv_text, markdown_grid


def add_parser(p: argparse.ArgumentParser) -> None:
    p.add_argument("--db", metavar="PATH", default="slameval.db", help="history database (default ./slameval.db)")
    p.add_argument("--algorithm", metavar="A", help="only this algorithm (shell pattern)")
    p.add_argument("--sequence", metavar="S", help="only this sequence (shell pattern)")
    p.add_argument("--metric", metavar="METRIC.VALUE", default="ape.rmse",
                   help="the value followed: a metric name or kind and one of its values (default ape.rmse)")
    p.add_argument("--label", action="append", default=[], metavar="KEY=VALUE",
                   help="only entries with this label; repeatable")
    p.add_argument("--list", action="store_true", help="list the history entries instead (for compare @ID)")
    p.add_argument("--limit", type=int, metavar="N", help="with --list: the N newest entries")
    p.add_argument("--format", choices=("md", "csv", "json"), default="md", help="stdout format (default md)")
    p.add_argument("--plot", metavar="FILE", help="draw the trend into FILE (.png, .svg or .pdf)")
    p.add_argument("--report", metavar="FILE.html", help="write the trend as an HTML report section")
    p.add_argument("--digits", type=int, default=4, metavar="N", help="significant digits, 1..17 (default 4)")


def _when(t: float | None) -> str:
    return "-" if t is None else time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(t))


def _labels(d: dict) -> str:
    return " ".join(f"{k}={v}" for k, v in sorted(d.items()))


def _emit(rows: list[list[str]], objs: list[dict], fmt: str) -> None:
    if fmt == "json":
        json.dump(objs, sys.stdout, indent=1, allow_nan=False)
        sys.stdout.write("\n")
    elif fmt == "csv":
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerows([csv_text(c) for c in r] for r in rows)
        sys.stdout.write(buf.getvalue())
    else:
        sys.stdout.write((markdown_grid(rows) if len(rows) > 1 else "(no entries)") + "\n")


def run(args: argparse.Namespace) -> int:
    from slameval.cli.bench import check_count, check_digits, parse_labels
    from slameval.formats.output_paths import atomic_write, check_paths  # the formats package: numpy
    from slameval.runs.bench_tables import fmt
    from slameval.runs.history import History

    check_digits(args.digits)
    check_count("--limit", args.limit)
    check_paths([("--db", args.db)], [("--plot", args.plot), ("--report", args.report)])
    labels = parse_labels(args.label)
    with History(args.db, create=False) as h:
        if args.list:
            entries = h.benches(args.limit, labels)
            rows = [["entry", "time", "status", "runs", "failed", "labels", "title", "version"]]
            rows += [[str(e["id"]), _when(e["created"]), e["status"], str(e["n_runs"] or 0), str(e["n_failed"] or 0),
                      _labels(e["labels"]), e["title"] or "", e["version"]] for e in entries]
            _emit(rows, entries, args.format)
            return 0
        points = h.trend(args.metric, args.algorithm, args.sequence, labels)
    if not points and args.format == "md":
        raise SlamevalError(f"the history has no {args.metric} for these filters", args.db)
    if any(p["n_trials"] > p["n_failed"] for p in points) and not any(p["n"] for p in points):
        name, _, key = args.metric.partition(".")
        raise SlamevalError(f"--metric {args.metric}: no recorded {name} result has a number for {key!r}", args.db)
    rows = [["entry", "time", "labels", "algorithm", "sequence", "metric", "trials", args.metric.split(".", 1)[1],
             "min", "max"]]
    for p in points:
        ok = p["n"]
        value = "failed" if p["mean"] is None else fmt(p["mean"], args.digits)
        rows.append([str(p["bench_id"]), _when(p["created"]), _labels(p["labels"]), p["algorithm"], p["sequence"],
                     p["metric"], f"{ok}/{p['n_trials']}", value, fmt(p["min"], args.digits),
                     fmt(p["max"], args.digits)])
    _emit(rows, points, args.format)
    if args.plot:
        from slameval.runs.figures import write_trend_plot

        write_trend_plot(points, args.metric, args.plot)
    if args.report:
        from slameval.runs.report import trend_page

        atomic_write(args.report, trend_page(points, args.metric, rows).html())
    return 0
