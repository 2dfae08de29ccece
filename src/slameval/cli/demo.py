"""``slameval demo [DIR]``: write a synthetic ground truth / estimate pair and evaluate it."""

from __future__ import annotations

import argparse
import os
import sys

from slameval.cli import ape as ape_cli
from slameval.core.errors import SlamevalError
from slameval.formats import write_trajectory
from slameval.formats.output_paths import check_paths, is_stdout
from slameval.metrics.absolute import ape
from slameval.output.markup import plain_text
from slameval.synthetic import make_pair

# the demo's jump: 0.3 m against 1 cm of noise per axis, a step a person sees in the error curve
# (make_pair's 0.15 m default is under ten median error steps, which the diagnosis leaves alone)
DEMO_JUMP_M = 0.3
MIN_POSES, MAX_POSES = 10, 10_000_000  # 10M estimate poses: 50M ground-truth poses, ~3 GB of text


def add_parser(p: argparse.ArgumentParser) -> None:
    p.add_argument("dir", nargs="?", default="slameval-demo", metavar="DIR",
                   help="folder for the example files (default ./slameval-demo)")
    p.add_argument("--poses", type=int, default=2000, help="estimate poses (default 2000)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--report", metavar="FILE.html", help="also write the demo's self-contained HTML report")
    p.add_argument("-q", "--quiet", action="store_true", help="no warnings")


def run(args: argparse.Namespace) -> int:
    if not MIN_POSES <= args.poses <= MAX_POSES:
        raise SlamevalError(f"--poses must be {MIN_POSES} .. {MAX_POSES} (the ground truth has 5 times as many), "
                            f"got {args.poses}")
    if not 0 <= args.seed < 2**63:
        raise SlamevalError(f"--seed must be a whole number 0 .. 2**63 - 1, got {args.seed}")
    if os.path.exists(args.dir) and not os.path.isdir(args.dir):
        raise SlamevalError("exists and is not a folder; give another DIR", args.dir)
    ref_path = os.path.join(args.dir, "groundtruth.txt")
    est_path = os.path.join(args.dir, "estimate.txt")
    new = () if os.path.isdir(args.dir) else (args.dir,)
    to_stdout = check_paths([], [("DIR", ref_path), ("DIR", est_path), ("--report", args.report)],
                            stdout_ok=("--report",), new_folders=new)
    if new:
        try:
            os.makedirs(args.dir)
        except OSError as e:
            raise SlamevalError(f"DIR: cannot make the folder: {e.strerror}", args.dir) from None
    out = sys.stderr if to_stdout else sys.stdout
    ref, est, truth = make_pair(args.poses, seed=args.seed, jump_m=DEMO_JUMP_M)
    write_trajectory(ref_path, ref, "tum")
    write_trajectory(est_path, est, "tum")
    shown_ref, shown_est = plain_text(ref_path), plain_text(est_path)  # DIR is the user's: shown, not obeyed
    print(f"wrote {shown_ref} ({len(ref)} poses, 100 Hz) and {shown_est} ({len(est)} poses, 20 Hz: "
          f"{truth.time_offset_s * 1e3:.0f} ms late, noisy, drifting, a {DEMO_JUMP_M:g} m jump at "
          f"{truth.jump_time_s:.1f} s, in a rotated world frame)", file=out)
    print(f"$ slameval ape {shown_ref} {shown_est} --align se3\n", file=out)
    res = ape(ref, est, align="se3")
    ref_info = {"path": ref_path, "format": "tum", "n": len(ref)}
    results = [(res, {"path": est_path, "format": "tum", "n": len(est)})]
    print(ape_cli.render(results, ref_info), file=out)
    if args.report:
        from slameval.output.report import write_report

        # the report records the equivalent ape command, which reproduces its numbers
        write_report(results, args.report, ref_info=ref_info,
                     argv=["ape", ref_path, est_path, "--align", "se3", "--report", args.report], quiet=args.quiet)
        print(f"\nwrote the report {'to the standard output' if is_stdout(args.report) else plain_text(args.report)}",
              file=out)
    return 0
