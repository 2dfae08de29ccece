"""``slameval convert IN OUT [--to tum|kitti|euroc]``: any readable input, bags included, to a
trajectory file, optionally in another world or body frame.

Lossless: stamps stay exact nanoseconds and numbers are written with round-trip precision
(``repr``), so converting back gives the same values. ``--transform-left`` / ``--transform-right``
change the world / body frame: every pose T becomes L T R (see
:mod:`slameval.formats.transform` for the accepted files).
"""

from __future__ import annotations

import argparse
import sys

from slameval.cli import arguments, inputs, outputs
from slameval.core.errors import SlamevalError, warn
from slameval.core.timestamps import ns_to_seconds_text
from slameval.formats import detect_format, read_trajectory, write_trajectory
from slameval.formats.output_paths import atomic_write, check_paths, is_stdout
from slameval.formats.transform import read_transform, transform_trajectory
from slameval.output.markup import plain_text

OUT_FORMATS = ("tum", "kitti", "euroc")


def add_parser(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", metavar="IN", help="trajectory file, ROS 1 bag, ROS 2 bag folder or MCAP file")
    p.add_argument("output", metavar="OUT", help="the file to write")
    p.add_argument("--to", choices=OUT_FORMATS,
                   help="output format (default: euroc for a .csv OUT, kitti for .kitti, else tum)")
    arguments.add_single_input_options(p)
    t = p.add_argument_group("frames")
    t.add_argument("--transform-left", metavar="FILE",
                   help="new world frame: each pose T becomes L T (a 4x4 or 3x4 matrix, 'x y z qx qy qz qw', or a "
                        "YAML T_... entry; a file or the numbers in quotes)")
    t.add_argument("--transform-right", metavar="FILE",
                   help="new body frame: each pose T becomes T R, R = the new body frame in the old one (e.g. "
                        "EuRoC's T_BS of cam0 turns IMU-frame poses into camera poses)")
    t.add_argument("--invert-left", action="store_true", help="use the inverse of the --transform-left transform")
    t.add_argument("--invert-right", action="store_true", help="use the inverse of the --transform-right transform")
    o = p.add_argument_group("output")
    o.add_argument("--save-times", metavar="FILE", help="with --to kitti: write the stamps to FILE (KITTI times.txt)")
    o.add_argument("--json", action="store_true", help="one JSON object on stdout")
    o.add_argument("-q", "--quiet", action="store_true", help="no warnings, no summary line")


def run(args: argparse.Namespace) -> int:
    to = args.to or outputs.trajectory_format(args.output)
    if args.save_times and to != "kitti":
        raise SlamevalError(f"--save-times is for --to kitti (a {to} file keeps its stamps)")
    if (args.invert_left and not args.transform_left) or (args.invert_right and not args.transform_right):
        raise SlamevalError("--invert-left / --invert-right need --transform-left / --transform-right")
    to_stdout = check_paths(  # before anything is read: no output replaces an input or another output
        [("IN", args.input), ("--times", args.times), ("--transform-left", args.transform_left),
         ("--transform-right", args.transform_right)],
        [("OUT", args.output), ("--save-times", args.save_times), ("--json", "-" if args.json else None)],
        stdout_ok=("OUT", "--save-times", "--json"))
    reading = inputs.read_options(args)
    fmt = reading.format or detect_format(args.input)
    left = read_transform(args.transform_left) if args.transform_left else None
    right = read_transform(args.transform_right) if args.transform_right else None
    left = left.inverse() if left is not None and args.invert_left else left
    right = right.inverse() if right is not None and args.invert_right else right
    traj = read_trajectory(args.input, reading, format=fmt)
    traj = transform_trajectory(traj, left, right)
    outputs.require_writable(traj, to, args.input)
    if to == "kitti" and traj.has_stamps and not args.save_times:
        warn("KITTI pose files have no timestamps: the stamps are not written (--save-times FILE keeps them)",
             args.output)
    stamps = traj.stamps_ns
    if args.save_times:
        if stamps is None:
            raise SlamevalError("--save-times: the input has no timestamps", args.input)
    write_trajectory(args.output, traj, to)
    if args.save_times and stamps is not None:
        atomic_write(args.save_times, "\n".join(ns_to_seconds_text(stamps)) + "\n")
    summary = {"input": args.input, "input_format": fmt, "output": args.output, "format": to, "n": len(traj),
               "transform_left": left.matrix if left is not None else None,
               "transform_right": right.matrix if right is not None else None}
    if args.json:
        outputs.emit_json(summary)
    elif not args.quiet:
        what = " (transformed)" if left is not None or right is not None else ""
        where = "the standard output" if is_stdout(args.output) else plain_text(args.output)
        print(f"wrote {where}: {len(traj)} poses as {to}{what}", file=sys.stderr if to_stdout else sys.stdout)
    return 0
