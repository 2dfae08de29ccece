#!/usr/bin/env python3
"""``slameval rpe`` against ``evo_rpe`` (evo 1.38.1), and ``slameval kitti`` / ``slameval rel``
on large inputs, whole commands side by side.

- 2k and 100k estimate poses (``make_pair``: ground truth 100 Hz, estimate 20 Hz, TUM files):
  ``slameval rpe GT EST --delta 1 --delta-unit m`` vs ``evo_rpe tum GT EST -d 1 -u m``
- 100k: ``slameval rpe ... --relation rot`` vs ``evo_rpe ... -r angle_deg``
- ``slameval kitti GT EST`` on a 100k-frame KITTI pair (evo has no KITTI segment metric: timed
  alone; ``--evo-analogue`` adds ``evo_rpe kitti GT EST -d 100 -u m --all_pairs``, one of the
  eight lengths, for scale only)
- ``slameval rel GT EST`` on the 100k TUM pair (rpg_trajectory_evaluation's metric: timed alone)

A subcommand that slameval does not have yet is skipped with a note. A markdown table goes to
stdout and the raw numbers to perf/out/bench_rpe.json.

    python perf/bench_rpe.py [--quick] [--evo-analogue] [--evo-timeout 900] [--repeats 3]

``--quick`` leaves out kitti and rel.
"""

from __future__ import annotations

import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import _common as C  # noqa: E402
import evo_env  # noqa: E402

RPE_CASES = [
    # name, n_est, slameval args, evo args, target evo/slameval
    ("rpe 1 m, 2k poses", 2_000, ["--delta", "1", "--delta-unit", "m"], ["-d", "1", "-u", "m"], None),
    ("rpe 1 m, 100k poses", 100_000, ["--delta", "1", "--delta-unit", "m"], ["-d", "1", "-u", "m"], 50.0),
    (
        "rpe rot 1 m, 100k poses",
        100_000,
        ["--delta", "1", "--delta-unit", "m", "--relation", "rot"],
        ["-d", "1", "-u", "m", "-r", "angle_deg"],
        None,
    ),
]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="rpe only (no kitti, rel)")
    ap.add_argument(
        "--evo-analogue",
        action="store_true",
        help="also time evo_rpe --all_pairs -d 100 -u m on the KITTI pair (not the same metric)",
    )
    ap.add_argument("--evo-timeout", type=float, default=900.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--evo-repeats", type=int, default=2)
    ap.add_argument("--wait-quiet", type=float, default=0.0, metavar="LOAD")
    args = ap.parse_args()

    evo = evo_env.ensure()
    print(f"machine: {C.machine()}", file=sys.stderr)
    rows, raw, notes = [], [], []

    def case(name, s_cmd, e_cmd, target, n_gt, n_est, limit_s=None):
        load = C.wait_quiet(args.wait_quiet) if args.wait_quiet else C.load_1min()
        e = None
        if e_cmd is None:
            print(f"{name}: slameval...", file=sys.stderr, flush=True)
            s = C.run_best(s_cmd, args.repeats)
        else:
            print(f"{name}: slameval and evo, runs interleaved...", file=sys.stderr, flush=True)
            both = C.run_side_by_side({"s": (s_cmd, args.repeats), "e": (e_cmd, args.evo_repeats)}, args.evo_timeout)
            s, e = both["s"], both["e"]
        s_rmse = C.rmse_of(C.slameval_json(s_cmd))
        e_time = None if e is None or e["timeout"] else e["time"]
        e_rmse = None if e_time is None else C.evo_stat(e["out"])
        ratio = None if e_time is None else e_time / s["time"]
        verdict = "" if target is None or ratio is None else ("ok" if ratio >= target else "MISSED")
        evo_txt = "timeout" if e is not None and e["timeout"] else ("-" if e is None else C.fmt_s(e_time))
        goal = "-" if target is None else f">= {target:g}x"
        if limit_s is not None:  # an absolute target (no evo counterpart)
            goal, verdict = f"< {limit_s:g} s", ("ok" if s["time"] < limit_s else "MISSED")
        rows.append(C.result_row(name, n_gt, n_est, s, e, e_time, evo_txt, goal, verdict, s_rmse, e_rmse, load))
        raw.append(
            {
                "case": name,
                "slameval_s": s["times"],
                "evo_s": None if e is None else e["times"],
                "slameval_rss_mb": s["rss_mb"],
                "evo_rss_mb": None if e_time is None else e["rss_mb"],
                "rmse_slameval": s_rmse,
                "rmse_evo": e_rmse,
                "load": load,
                "slameval_cmd": s_cmd,
                "evo_cmd": e_cmd,
            }
        )
        print(f"  slameval {C.fmt_s(s['time'])} s, evo {evo_txt}", file=sys.stderr, flush=True)

    if C.has_subcommand("rpe"):
        for name, n, s_args, e_args, target in RPE_CASES:
            gt, est, n_gt, n_est = C.tum_pair(n)
            case(
                name,
                [C.slameval_bin(), "rpe", gt, est] + s_args,
                [evo["evo_rpe"], "tum", gt, est] + e_args,
                target,
                n_gt,
                n_est,
            )
    else:
        notes.append("`slameval rpe` is not there yet: rpe cases skipped")
    if not args.quick:
        if C.has_subcommand("kitti"):
            gt, est = C.kitti_pair(100_000)
            e_cmd = None
            if args.evo_analogue:
                e_cmd = [evo["evo_rpe"], "kitti", gt, est, "-d", "100", "-u", "m", "--all_pairs"]
            case("kitti segments, 100k frames", [C.slameval_bin(), "kitti", gt, est], e_cmd, None, 100_000, 100_000,
                 limit_s=1.0)
            if e_cmd:
                notes.append(
                    "evo on the kitti row: `evo_rpe --all_pairs -d 100 -u m`, one segment "
                    "length of the eight, an analogue for scale, not the same numbers"
                )
        else:
            notes.append("`slameval kitti` is not there yet: skipped")
        if C.has_subcommand("rel"):
            gt, est, n_gt, n_est = C.tum_pair(100_000)
            case("rel (rpg), 100k poses", [C.slameval_bin(), "rel", gt, est], None, None, n_gt, n_est, limit_s=1.0)
        else:
            notes.append("`slameval rel` is not there yet: skipped")
    print(f"machine: {C.machine()}\n")
    print(C.markdown(C.RESULT_HEADERS, rows))
    for n in notes:
        print(f"\nnote: {n}")
    print(f"\nraw numbers: {C.save_json('bench_rpe.json', raw)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
