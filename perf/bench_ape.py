#!/usr/bin/env python3
"""``slameval ape`` against ``evo_ape`` (evo 1.38.1), whole commands side by side.

Synthetic pairs from ``slameval.synthetic.make_pair(n_est)`` (ground truth at 100 Hz, estimate
at 20 Hz, so 5 * n_est + 1 ground-truth poses), written as TUM files into perf/out/ (kept
between runs). Cases:

- 2k, 100k and 1M estimate poses: ``slameval ape GT EST --align se3`` vs ``evo_ape tum GT EST -a``
- 100k: ``slameval ape GT EST --align se3 --relation rot`` vs ``evo_ape tum GT EST -a -r angle_deg``

Each command is timed as a subprocess (wall clock, best of a few runs) with its peak RSS; the
peak is also given as a multiple of the parsed arrays (N * (8 + 24 + 32) bytes over both files).
Both tools' RMSEs are compared (evo's printed 6 decimals). A markdown table goes to stdout and
the raw numbers to perf/out/bench_ape.json.

    python perf/bench_ape.py [--quick] [--no-evo-1m] [--evo-timeout 900] [--repeats 3]

``--quick`` leaves out the 1M case; ``--no-evo-1m`` runs slameval at 1M but not evo (which
takes minutes there).
"""

from __future__ import annotations

import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import _common as C  # noqa: E402
import evo_env  # noqa: E402

CASES = [
    # name, n_est, slameval extra args, evo extra args, target evo/slameval ratio
    ("ape se3, 2k poses", 2_000, ["--align", "se3"], ["-a"], 5.0),
    ("ape se3, 100k poses", 100_000, ["--align", "se3"], ["-a"], 20.0),
    ("ape rot se3, 100k poses", 100_000, ["--align", "se3", "--relation", "rot"], ["-a", "-r", "angle_deg"], 50.0),
    ("ape se3, 1M poses", 1_000_000, ["--align", "se3"], ["-a"], None),
]
TARGET_1M_S = 3.0
TARGET_1M_MEM = 3.0  # peak RSS / parsed arrays


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="skip the 1M case")
    ap.add_argument("--no-evo-1m", action="store_true", help="do not run evo at 1M poses")
    ap.add_argument("--evo-timeout", type=float, default=900.0, help="seconds before evo is given up (default 900)")
    ap.add_argument("--repeats", type=int, default=3, help="runs of each slameval command (best taken)")
    ap.add_argument("--evo-repeats", type=int, default=2, help="runs of each evo command below 1M (best taken)")
    ap.add_argument(
        "--wait-quiet",
        type=float,
        default=0.0,
        metavar="LOAD",
        help="before each case wait (up to 60 s) for the load average to fall below LOAD",
    )
    args = ap.parse_args()

    evo = evo_env.ensure()
    print(f"machine: {C.machine()}", file=sys.stderr)
    rows, raw = [], []
    for name, n, s_args, e_args, target in CASES:
        if n >= 1_000_000 and args.quick:
            continue
        gt, est, n_gt, n_est = C.tum_pair(n)
        load = C.wait_quiet(args.wait_quiet) if args.wait_quiet else C.load_1min()
        s_cmd = [C.slameval_bin(), "ape", gt, est] + s_args
        e_cmd = [evo["evo_ape"], "tum", gt, est] + e_args
        e = None
        if n >= 1_000_000 and args.no_evo_1m:
            print(f"{name}: slameval...", file=sys.stderr, flush=True)
            s = C.run_best(s_cmd, args.repeats)
        else:
            print(f"{name}: slameval and evo, runs interleaved...", file=sys.stderr, flush=True)
            both = C.run_side_by_side(
                {"s": (s_cmd, args.repeats), "e": (e_cmd, 1 if n >= 1_000_000 else args.evo_repeats)}, args.evo_timeout
            )
            s, e = both["s"], both["e"]
        s_rmse = C.rmse_of(C.slameval_json(s_cmd))
        e_time = None if e is None else e["time"]
        e_rmse = None if e is None or e["timeout"] else C.evo_stat(e["out"])
        parsed_mb = (n_gt + n_est) * C.BYTES_PER_POSE / 1e6
        mem_ratio = s["rss_mb"] / parsed_mb
        ratio = None if e_time is None else e_time / s["time"]
        if target is not None:
            verdict = "-" if ratio is None else ("ok" if ratio >= target else "MISSED")
            goal = f">= {target:g}x"
        else:
            ok = s["time"] < TARGET_1M_S and mem_ratio < TARGET_1M_MEM
            verdict = "ok" if ok else "MISSED"
            goal = f"< {TARGET_1M_S:g} s, mem < {TARGET_1M_MEM:g}x"
        evo_txt = "timeout" if e is not None and e["timeout"] else ("not run" if e is None else C.fmt_s(e_time))
        rows.append(C.result_row(name, n_gt, n_est, s, e, e_time, evo_txt, goal, verdict, s_rmse, e_rmse, load))
        raw.append(
            {
                "case": name,
                "n_gt": n_gt,
                "n_est": n_est,
                "slameval_s": s["times"],
                "evo_s": None if e is None else e["times"],
                "slameval_rss_mb": s["rss_mb"],
                "evo_rss_mb": None if e is None else e.get("rss_mb"),
                "parsed_mb": parsed_mb,
                "rmse_slameval": s_rmse,
                "rmse_evo": e_rmse,
                "load": load,
                "slameval_cmd": s_cmd,
                "evo_cmd": e_cmd,
            }
        )
        print(f"  slameval {C.fmt_s(s['time'])} s, evo {evo_txt} s", file=sys.stderr, flush=True)
    print(f"machine: {C.machine()}\n")
    print(C.markdown(C.RESULT_HEADERS, rows))
    print(f"\nraw numbers: {C.save_json('bench_ape.json', raw)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
