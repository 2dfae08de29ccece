#!/usr/bin/env python3
"""What slameval's additions to evo cost: ``slameval ape`` at 100k estimate poses with each
addition on, side by side with the same command without it, and with ``evo_ape`` for the ratio.

Cases (all ``--align se3`` on ``make_pair(100_000)``, written by ``_common.tum_pair``):

- ``--no-diagnosis``: evo's job alone (the baseline of the others);
- the default (diagnosis on): issue 13's budget is at most +10 % over the baseline;
- ``--ci 95``: the RMSE's bootstrap interval, budget < 1 s over the default;
- ``--estimate-offset``: the time offset estimated first, budget < 1 s over the default;
- ``evo_ape tum GT EST -a``: the reference tool, for the default's ratio.

Every command's runs are interleaved (``_common.run_side_by_side``): best wall time of
``--repeats`` runs, peak RSS. A markdown table goes to stdout, the raw numbers to
perf/out/bench_additions.json.

    python perf/bench_additions.py [--repeats 7] [--evo-repeats 2] [--n 100000]
"""

from __future__ import annotations

import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import _common as C  # noqa: E402
import evo_env  # noqa: E402

# key, title, extra slameval args, budget over the compared case: (compared key, ratio or seconds)
CASES = [
    ("base", "ape se3 --no-diagnosis (evo's job)", ["--no-diagnosis"], None),
    ("default", "ape se3 (diagnosis on: the default)", [], ("base", "ratio", 1.10)),
    ("ci", "ape se3 --ci 95", ["--ci", "95"], ("default", "seconds", 1.0)),
    ("offset", "ape se3 --estimate-offset", ["--estimate-offset"], ("default", "seconds", 1.0)),
]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100_000, help="estimate poses (default 100000)")
    ap.add_argument("--repeats", type=int, default=7, help="runs of each slameval command (best taken)")
    ap.add_argument("--evo-repeats", type=int, default=2, help="runs of evo (best taken)")
    args = ap.parse_args()

    evo = evo_env.ensure()
    gt, est, n_gt, n_est = C.tum_pair(args.n)
    commands = {key: ([C.slameval_bin(), "ape", gt, est, "--align", "se3", *extra], args.repeats)
                for key, _, extra, _ in CASES}
    commands["evo"] = ([evo["evo_ape"], "tum", gt, est, "-a"], args.evo_repeats)
    print(f"machine: {C.machine()}; {n_est} estimate poses, {n_gt} reference poses; runs interleaved...",
          file=sys.stderr, flush=True)
    load = C.load_1min()
    best = C.run_side_by_side(commands)
    rows, raw = [], []
    for key, title, _, budget in CASES:
        t = best[key]["time"]
        verdict, against = "-", "-"
        if budget is not None:
            other, kind, limit = budget
            t0 = best[other]["time"]
            if kind == "ratio":
                against = f"x{t / t0:.3f} of {other}"
                verdict = "ok" if t / t0 <= limit else "MISSED"
                goal = f"<= x{limit:g}"
            else:
                against = f"+{t - t0:.3f} s over {other}"
                verdict = "ok" if t - t0 < limit else "MISSED"
                goal = f"< +{limit:g} s"
        else:
            goal = "-"
        rmse = C.rmse_of(C.slameval_json(commands[key][0] + ["--json"]))
        rows.append([title, C.fmt_s(t), f"{best[key]['rss_mb']:.0f}", C.fmt_ratio(t, best["evo"]["time"]), against,
                     goal, verdict, f"{rmse:.6f}"])
        raw.append({"case": key, "cmd": commands[key][0], "times_s": best[key]["times"], "rss_mb": best[key]["rss_mb"],
                    "rmse": rmse, "load": load})
    raw.append({"case": "evo", "cmd": commands["evo"][0], "times_s": best["evo"]["times"],
                "rss_mb": best["evo"]["rss_mb"], "rmse": C.evo_stat(best["evo"]["out"])})
    print(f"machine: {C.machine()}; load {load:.2f}; evo_ape {C.fmt_s(best['evo']['time'])} s\n")
    print(C.markdown(["case", "slameval s", "peak MB", "evo / slameval", "against", "goal", "verdict", "rmse m"],
                     rows))
    print(f"\nraw numbers: {C.save_json('bench_additions.json', raw)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
