#!/usr/bin/env python3
"""Throughput of ``slameval bench``: 1,000 fr2_desk-sized (ground truth, estimate) pairs, each
evaluated with APE (SE(3) aligned) and RPE over 1 m, three ways side by side:

1. ``slameval bench`` on a process pool (all cores),
2. ``slameval bench --scheduler tcp://...`` on a Dask ``LocalCluster`` (one worker process per
   core, started before the timing: a cluster is normally already up), once as ``--scheduler
   local`` sets it up (without Dask's MALLOC_TRIM_THRESHOLD_=65536 for workers, which slows
   numpy work on arrays above 128 KiB) and once with Dask's default worker settings,
3. a shell loop over ``evo_ape`` + ``evo_rpe`` (evo 1.38.1), timed on ``--evo-pairs`` pairs and
   extrapolated to all of them (the full loop takes far too long); it also checks that evo's
   RMSEs equal slameval's for those pairs.

The data is synthetic (slameval.synthetic.make_pair with fr2_desk's sizes: 20,960 ground-truth
poses, 2,893 estimate poses over ~100 s), laid out as a paper table: 10 algorithms x 10
sequences x 10 trials, under perf/out/runs/ (kept between runs). evo is used from
--evo-venv, which is created from PyPI when missing.

slameval's timings are the best of --repeat runs, each a whole ``slameval bench`` command
(start-up, validation, recording the history, writing the results file included).

    python perf/bench_runs.py [--pairs 1000] [--repeat 3] [--evo-pairs 10] [--skip-evo] [--skip-dask]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import time

import evo_env  # perf/ is on sys.path when run as a script

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
N_REF, N_EST, REF_HZ, EST_HZ = 20960, 2893, 210.0, 29.0


def slameval_bin() -> str:
    """The slameval of the running venv, not perf/out/venv (_common.slameval_bin): Dask, which
    this benchmark needs, is a test extra that a plain install lacks."""
    cand = os.path.join(os.path.dirname(sys.executable), "slameval")
    return cand if os.path.exists(cand) else "slameval"


def make_data(out: str, pairs: int) -> str:
    """The trees and config for ``pairs`` pairs (10 x 10 x pairs/100); returns the config path."""
    from slameval.formats import write_trajectory
    from slameval.synthetic import make_pair

    n_alg = n_seq = 10
    trials = max(1, pairs // (n_alg * n_seq))
    cfg = os.path.join(out, f"bench_{n_alg * n_seq * trials}.yaml")
    if os.path.exists(cfg):
        return cfg
    os.makedirs(out, exist_ok=True)
    t0 = time.perf_counter()
    for s in range(n_seq):
        start = 1_700_000_000.0 + 1000.0 * s
        gt_path = os.path.join(out, f"gt_seq{s:02d}.txt")
        for a in range(n_alg):
            os.makedirs(os.path.join(out, f"alg{a}"), exist_ok=True)
            for t in range(trials):
                ref, est, _ = make_pair(N_EST, REF_HZ, EST_HZ, start_s=start, seed=1000 * s + 100 * a + t,
                                        noise_m=0.005 * (1 + a), drift_m_per_m=0.002 * (1 + a))
                if not os.path.exists(gt_path):
                    write_trajectory(gt_path, ref, "tum")
                write_trajectory(os.path.join(out, f"alg{a}", f"seq{s:02d}_{t}.txt"), est, "tum")
    lines = ["title: throughput benchmark", "sequences:"]
    lines += [f"  seq{s:02d}: gt_seq{s:02d}.txt" for s in range(n_seq)]
    lines += ["algorithms:"] + [f"  alg{a}: {{estimate: 'alg{a}/{{sequence}}_{{trial}}.txt'}}" for a in range(n_alg)]
    lines += ["metrics:", "  ape: {align: se3}", "  rpe: {delta: 1, delta_unit: m}", ""]
    with open(cfg, "w") as f:
        f.write("\n".join(lines))
    print(f"wrote {n_alg * n_seq * trials} pairs under {out} in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return cfg


def timed(cmd: list[str], **kw) -> tuple[float, subprocess.CompletedProcess]:
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, **kw)
    dt = time.perf_counter() - t0
    if p.returncode not in (0, 1):
        sys.exit(f"{' '.join(cmd)} failed ({p.returncode}):\n{p.stderr}")
    return dt, p


def ensure_evo(venv: str) -> str:
    """The bin folder of a venv with evo 1.38.1, created from PyPI when missing (evo_env.py)."""
    return os.path.dirname(evo_env.ensure(venv)["evo_ape"])


def evo_loop(cfg: str, n: int, venv: str, results_json: str) -> dict:
    """Time the shell loop on the first n pairs; check its RMSEs against slameval's."""
    bindir = ensure_evo(venv)
    data = json.load(open(results_json))
    runs = [r for r in data["runs"] if r["metric"] == "ape" and r["status"] == "ok"][:n]
    ours = {(r["ref"], r["est"], m["metric"]): m["values"]["rmse"]
            for r in runs for m in data["runs"] if (m["ref"], m["est"]) == (r["ref"], r["est"]) and m["status"] == "ok"}
    script = "set -e\n"
    for r in runs:
        script += (f"{bindir}/evo_ape tum '{r['ref']}' '{r['est']}' -a --no_warnings\n"
                   f"{bindir}/evo_rpe tum '{r['ref']}' '{r['est']}' --delta 1 --delta_unit m --no_warnings\n")
    env = dict(os.environ, MPLBACKEND="Agg")
    t0 = time.perf_counter()
    p = subprocess.run(["bash", "-c", script], capture_output=True, text=True, env=env)
    dt = time.perf_counter() - t0
    if p.returncode != 0:
        sys.exit(f"evo loop failed:\n{p.stderr[-2000:]}")
    evo_rmse = [float(x) for x in re.findall(r"^\s*rmse\s+([0-9.eE+-]+)", p.stdout, re.M)]
    worst = 0.0
    for i, r in enumerate(runs):
        for j, metric in enumerate(("ape", "rpe")):
            worst = max(worst, abs(evo_rmse[2 * i + j] - ours[(r["ref"], r["est"], metric)]))
    return {"pairs": len(runs), "seconds": dt, "per_pair": dt / len(runs), "max_abs_diff_rmse": worst}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--pairs", type=int, default=1000)
    ap.add_argument("--out", default=os.path.join(HERE, "out", "runs"))
    ap.add_argument("--jobs", type=int, default=os.cpu_count())
    ap.add_argument("--repeat", type=int, default=3, help="slameval runs: the best of this many (default 3)")
    ap.add_argument("--evo-pairs", type=int, default=10, help="pairs the evo loop is timed on (default 10)")
    ap.add_argument("--evo-venv", default=os.environ.get("EVO_VENV", "/work/evo-venv"),
                    help="virtual environment with evo (default $EVO_VENV or /work/evo-venv; created when missing)")
    ap.add_argument("--skip-evo", action="store_true")
    ap.add_argument("--skip-dask", action="store_true")
    args = ap.parse_args()

    cfg = make_data(args.out, args.pairs)
    n_pairs = int(re.search(r"_(\d+)\.yaml$", cfg).group(1))
    exe = slameval_bin()
    work = os.path.join(args.out, "work")
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    rows = []

    def bench(name: str, extra: list[str]) -> tuple[float, dict]:
        """Best of --repeat runs (a fresh history database each), and its results."""
        best = float("inf")
        for k in range(args.repeat):
            out = os.path.join(work, f"{name}{k}.json")
            dt, _ = timed([exe, "bench", cfg, "-q", "--db", os.path.join(work, f"{name}{k}.db"), "-o", out,
                           "--format", "csv", *extra])
            best = min(best, dt)
        res = json.load(open(out))
        assert res["n_runs"] == 2 * n_pairs and res["n_failed"] == 0, (res["n_runs"], res["n_failed"])
        return best, res

    dt, pool = bench("pool", ["--jobs", str(args.jobs)])
    rows.append((f"slameval bench, process pool ({args.jobs} processes), recording the history", dt, n_pairs))

    if not args.skip_dask:
        from distributed import LocalCluster

        from slameval.runs.dask_cluster import local_cluster

        for label, make in (("--scheduler local settings: no MALLOC_TRIM_THRESHOLD_", local_cluster),
                            ("Dask's default worker settings",
                             lambda n: LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                                    host="127.0.0.1", dashboard_address=None))):
            t0 = time.perf_counter()
            with make(args.jobs) as cluster:
                startup = time.perf_counter() - t0
                dt, dask = bench("dask", ["--scheduler", cluster.scheduler_address])
            same = all(a["values"] == b["values"] for a, b in zip(pool["runs"], dask["runs"]))
            rows.append((f"slameval bench --scheduler, Dask LocalCluster of {args.jobs} workers, {label} "
                         f"(start {startup:.1f} s not counted){'' if same else ' RESULTS DIFFER'}", dt, n_pairs))

    evo = None
    if not args.skip_evo:
        evo = evo_loop(cfg, args.evo_pairs, args.evo_venv, os.path.join(work, "pool0.json"))
        rows.append((f"shell loop evo_ape + evo_rpe (evo {evo_env.EVO_VERSION}), timed on {evo['pairs']} pairs, "
                     f"extrapolated", evo["per_pair"] * n_pairs, n_pairs))

    print(f"\n{n_pairs} pairs ({N_REF} ground-truth and {N_EST} estimate poses each), ape se3 + rpe 1 m, "
          f"{os.cpu_count()} cores\n")
    width = max(len(r[0]) for r in rows)
    print(f"| {'method':<{width}} | {'seconds':>8} | {'pairs/s':>8} |")
    print(f"|{'-' * (width + 2)}|{'-' * 10}|{'-' * 10}|")
    for name, sec, n in rows:
        print(f"| {name:<{width}} | {sec:8.1f} | {n / sec:8.1f} |")
    if evo:
        d = evo["max_abs_diff_rmse"]
        print(f"\nevo vs slameval RMSE on the {evo['pairs']} timed pairs: largest difference {d:.2g} m "
              f"({'equal' if d <= 5e-7 else 'NOT equal'} to the 6 decimals evo prints)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
