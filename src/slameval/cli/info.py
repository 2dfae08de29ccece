"""``slameval info FILE...``: what a trajectory file or recording holds, and what is wrong with it.

For a text file: the statistics and checks of :mod:`slameval.metrics.inspection` on the poses as stored
(file order, quaternions unnormalised), so that what the readers would silently fix shows; with
``--duplicates first`` or ``last``, on the poses as the metric commands read them with it (sorted, one
pose per stamp, quaternions normalised). ``--ignore-covariances`` reads a file without its
covariances (those that are not covariances stop the reading otherwise).
For a bag or MCAP: its topics, the statistics of every pose topic (or of ``--topic``), and the
TF tree; ``--topics`` lists the topics only.
"""

from __future__ import annotations

import argparse
import os
from dataclasses import replace

import numpy as np

from slameval.cli import arguments, inputs, outputs
from slameval.core.errors import SlamevalError
from slameval.core.timestamps import ns_to_seconds_text
from slameval.core.trajectory import Trajectory
from slameval.formats import BAG_FORMATS, detect_format, read_trajectory
from slameval.formats.options import ReadOptions
from slameval.formats.validation import checked_trajectory
from slameval.metrics.inspection import JUMP_FACTOR, TrajectoryInfo, inspect_trajectory
from slameval.output.markup import plain_text

FORMAT_NAMES = {"tum": "TUM", "kitti": "KITTI", "euroc": "EuRoC CSV", "bag": "ROS 1 bag", "bag2": "ROS 2 bag",
                "mcap": "MCAP"}


def add_parser(p: argparse.ArgumentParser) -> None:
    p.add_argument("files", metavar="FILE", nargs="+",
                   help="trajectory files, ROS 1 bags, ROS 2 bag folders or MCAP files")
    g = arguments.add_single_input_options(p)
    g.add_argument("--topics", action="store_true",
                   help="bag/MCAP: list the topics with their types and message counts, nothing else")
    c = p.add_argument_group("checks")
    c.add_argument("--jump-factor", type=float, default=JUMP_FACTOR, metavar="X",
                   help=f"a jump is a step X times beyond the usual speed (default {JUMP_FACTOR:g})")
    c.add_argument("--strict", action="store_true", help="exit status 1 when a check finds a problem")
    o = p.add_argument_group("output")
    o.add_argument("--json", action="store_true", help="one JSON object on stdout")
    o.add_argument("-q", "--quiet", action="store_true", help="no warnings")


def run(args: argparse.Namespace) -> int:
    if not args.jump_factor > 0 or args.jump_factor == float("inf"):
        raise SlamevalError(f"--jump-factor must be > 0, got {args.jump_factor}")
    results = [describe(path, args) for path in args.files]
    if args.json:
        outputs.emit_json(results[0] if len(results) == 1 else {"results": results})
    else:
        print("\n\n".join(render(r) for r in results))
    bad = any(not t["info"]["ok"] for r in results for t in r.get("trajectories", []))
    return 1 if args.strict and bad else 0


# ---------------------------------------------------------------------------------- reading


def describe(path: str, args: argparse.Namespace) -> dict:
    """The JSON-ready description of one input."""
    reading = inputs.read_options(args)
    fmt = reading.format or detect_format(path)
    out: dict = {"path": path, "format": fmt}
    frames, topic = reading.frames, reading.topic
    if fmt not in BAG_FORMATS:
        if args.topics or topic or frames:
            raise SlamevalError(f"--topics, --topic and --frames are for bags and MCAP files; this is a "
                                f"{FORMAT_NAMES[fmt]} file", path)
        traj = read_raw(path, replace(reading, format=fmt))
        out["trajectories"] = [{"info": _inspect(traj, args).to_dict()}]
        return out
    from slameval.formats.bag import list_topics, read_bag_columns, read_tf_tree

    topics = list_topics(path, fmt)
    out["topics"] = [t.to_dict() for t in topics]
    if args.topics:
        return out
    if topic or frames:
        wanted = [(topic, frames)]
    else:
        wanted = [(t.name, None) for t in topics if t.kind in ("pose", "position") and t.count]
    out["trajectories"] = []
    duplicates = reading.duplicates
    for name, fr in wanted:
        cols = read_bag_columns(path, fmt, name, fr, reading.use_record_time)
        # as stored, but values beyond what the statistics can hold are refused, as for text files
        traj = checked_trajectory(cols.positions, cols.quats_xyzw, cols.stamps_ns, path, lambda row: row + 1,
                                  f"{_base(path)}:{cols.topic}", as_stored=duplicates == "keep", duplicates=duplicates)
        out["trajectories"].append({"topic": cols.topic, "type": cols.msgtype, "frame_id": cols.frame_id,
                                    "child_frame_id": cols.child_frame_id, "info": _inspect(traj, args).to_dict()})
    if not (topic or frames):
        tf_topics = [t.name for t in topics if t.kind == "tf" and t.count and not t.name.endswith("_static")]
        out["tf"] = []
        for name in tf_topics:
            tree = read_tf_tree(path, fmt, name, reading.use_record_time)
            edges = []
            for e in sorted(tree.edges.values(), key=lambda e: (e.parent, e.child)):
                edges.append({"parent": e.parent, "child": e.child, "static": e.static, "count": len(e),
                              "start_s": float(e.stamps_ns[0]) / 1e9, "end_s": float(e.stamps_ns[-1]) / 1e9})
            out["tf"].append({"topic": name, "frames": tree.frames, "edges": edges,
                              "conflicts": {k: list(v) for k, v in tree.conflicts.items()}})
    return out


def read_raw(path: str, reading: ReadOptions) -> Trajectory:
    """The poses of a text file as stored (file order, quaternions not normalised), or, with
    ``reading.duplicates`` first or last, as the readers give them with it."""
    if reading.times is not None and reading.format != "kitti":
        raise SlamevalError("--times is for KITTI files", path)
    return read_trajectory(path, reading, name=_base(path), as_stored=reading.duplicates == "keep")


def _inspect(traj: Trajectory, args: argparse.Namespace) -> TrajectoryInfo:
    return inspect_trajectory(traj, jump_factor=args.jump_factor)


def _base(path: str) -> str:
    return os.path.basename(path.rstrip("/"))


# ---------------------------------------------------------------------------------- text


def _stamp(ns: int | None) -> str:
    return "-" if ns is None else ns_to_seconds_text(np.array([ns], dtype=np.int64))[0] + " s"


def _g(x: float | None, unit: str = "", digits: int = 4) -> str:
    return "-" if x is None else f"{x:.{digits}g}{unit}"


def render(r: dict) -> str:
    """The text of one input's description (:func:`describe`); every name from the file (its
    path, topics, types, frames) as :func:`~slameval.output.markup.plain_text`."""
    lines = []
    path = plain_text(r["path"])
    if "topics" in r:
        lines.append(f"{path} ({FORMAT_NAMES[r['format']]}): {len(r['topics'])} topics")
        names = [plain_text(t["name"]) for t in r["topics"]]
        types = [plain_text(t["type"].replace("/msg/", "/")) for t in r["topics"]]
        w = max([len("topic")] + [len(n) for n in names])
        tw = max([len("type")] + [len(t) for t in types])
        lines.append(f"  {'topic':<{w}}  {'type':<{tw}}  {'messages':>8}  slameval reads")
        for t, name, kind in zip(r["topics"], names, types):
            reads = {"pose": "poses", "position": "positions", "tf": "TF (as /tf:PARENT.CHILD)"}.get(t["reads"], "-")
            lines.append(f"  {name:<{w}}  {kind:<{tw}}  {t['count']:>8}  {reads}")
    for t in r.get("trajectories", []):
        label = f"{path}:{plain_text(t['topic'])}" if "topic" in t else f"{path} ({FORMAT_NAMES[r['format']]})"
        if lines:
            lines.append("")
        lines.extend(render_info(t["info"], label, t))
    for tf in r.get("tf", []):
        lines.append("")
        lines.extend(render_tf(tf))
    return "\n".join(lines)


def render_info(d: dict, label: str, meta: dict | None = None) -> list[str]:
    what = "poses" if d["has_orientations"] else "positions (no orientations)"
    head = f"{label}: {d['n_poses']} {what}"
    if meta and meta.get("type"):
        frames = plain_text(meta.get("frame_id") or "")
        if meta.get("child_frame_id"):
            frames += f" -> {plain_text(meta['child_frame_id'])}"
        head += f" ({plain_text(meta['type'].replace('/msg/', '/'))}" + (f", frame {frames}" if frames else "") + ")"
    out = [head]
    if d["has_stamps"]:
        out.append(f"  time      {_stamp(d['start_ns'])} .. {_stamp(d['end_ns'])}  ({_g(d['duration_s'], ' s', 6)})")
        if d["rate_hz"] is not None:
            out.append(f"  rate      {_g(d['rate_hz'], ' Hz')} (median interval {_g(d['median_dt_s'] * 1e3, ' ms')}); "
                       f"largest gap {_g(d['max_gap_s'], ' s')} after {_stamp(d['max_gap_after_ns'])}")
    else:
        out.append("  time      no timestamps (poses by index)")
    out.append(f"  path      {_g(d['path_length_m'], ' m', 6)}")
    lo, hi, ex = d["bbox_min"], d["bbox_max"], d["extent"]
    box = "  ".join(f"{a} {_g(lo[i])} .. {_g(hi[i])}" for i, a in enumerate("xyz"))
    out.append(f"  box       {box} m  (extent {' x '.join(_g(e) for e in ex)} m)")
    c = d["checks"]
    problems = []
    ni, du, nq, jm = c["stamps_not_increasing"], c["duplicate_stamps"], c["non_unit_quaternions"], c["jumps"]
    if ni["count"]:
        problems.append(f"{ni['count']} stamp(s) earlier than the one before (first: pose #{ni['first_index'] + 1} at "
                        f"{_stamp(ni['first_stamp_ns'])}); the readers sort them")
    if du["count"]:
        problems.append(f"{du['count']} pose(s) repeat the stamp before (first: pose #{du['first_index'] + 1} at "
                        f"{_stamp(du['first_stamp_ns'])}); --duplicates first or last keeps one pose of each stamp")
    if nq["count"]:
        at = f" at {_stamp(nq['first_stamp_ns'])}" if nq["first_stamp_ns"] is not None else ""
        problems.append(f"{nq['count']} quaternion(s) not of unit norm (largest error {nq['max_norm_error']:.3g}; "
                        f"first: pose #{nq['first_index'] + 1}{at}); the readers normalise them")
    if jm["count"]:
        speed = "m/s" if d["has_stamps"] else "m per pose"
        problems.append(f"{jm['count']} jump(s), steps over {jm['factor']:g}x the usual speed "
                        f"({_g(jm['usual_speed'])} {speed}" + (f", {_g(jm['usual_angular_speed'])} "
                                                               f"{'deg/s' if d['has_stamps'] else 'deg per pose'}"
                                                               if jm["usual_angular_speed"] is not None else "") + "):")
        for j in jm["listed"]:
            dt = f" in {_g(j['dt_s'])} s" if j["dt_s"] is not None else ""
            at = f" at {_stamp(j['stamp_ns'])}" if j["stamp_ns"] is not None else ""
            problems.append(f"    pose #{j['index'] + 1}{at}: {j['kind']} {_g(j['size'])} {j['unit']}{dt} "
                            f"({j['ratio']:.3g}x)")
        if jm["count"] > len(jm["listed"]):
            problems.append(f"    ... {jm['count'] - len(jm['listed'])} more (--json lists the first "
                            f"{len(jm['listed'])})")
    mj = c.get("motion_jumps", {"count": 0, "listed": []})
    if mj["count"]:
        problems.append(f"{mj['count']} motion jump(s): a step departs from the velocity of the steps around it, "
                        "far more than the others nearby and by more than two usual steps:")
        start = d["start_ns"]
        for j in mj["listed"]:
            at = ""
            if j["stamp_ns"] is not None:
                since = f"{(j['stamp_ns'] - start) / 1e9:.2f} s from the start, " if start is not None else ""
                at = f" at {since}stamp {_stamp(j['stamp_ns'])}"
            problems.append(f"    pose #{j['index'] + 1}{at}: {_g(j['size_m'])} m ({j['ratio']:.3g}x the median "
                            "step residual)")
        if mj["count"] > len(mj["listed"]):
            problems.append(f"    ... {mj['count'] - len(mj['listed'])} more (--json lists the first "
                            f"{len(mj['listed'])})")
    if not d["has_orientations"]:
        done = "stamps increasing and unique, no jumps" if d["has_stamps"] else "no jumps"
    else:
        done = ("stamps increasing and unique, " if d["has_stamps"] else "") + "no jumps, unit quaternions"
    if problems:
        out.append(f"  checks    {len(problems) - sum(p.startswith('    ') for p in problems)} problem(s):")
        out.extend(("  ! " + p) if not p.startswith("    ") else ("    " + p) for p in problems)
    else:
        out.append(f"  checks    ok: {done}")
    return out


def render_tf(tf: dict) -> list[str]:
    edges = tf["edges"]
    topic = plain_text(tf["topic"])
    out = [f"TF tree of {topic} (+ static): {len(tf['frames'])} frames, {len(edges)} transforms; "
           f"read one with --topic {topic}:PARENT.CHILD"]
    children: dict[str, list[dict]] = {}
    for e in edges:
        children.setdefault(e["parent"], []).append(e)
    has_parent = {e["child"] for e in edges}
    roots = sorted(f for f in tf["frames"] if f not in has_parent)

    def walk(frame: str, depth: int, edge: dict | None, seen: set) -> None:
        if edge is None:
            desc = ""
        elif edge["static"]:
            desc = "  (static)"
        else:
            span = edge["end_s"] - edge["start_s"]
            rate = f", {_g((edge['count'] - 1) / span, ' Hz', 3)}" if span > 0 and edge["count"] > 1 else ""
            desc = f"  ({edge['count']} transforms{rate})"
        out.append("  " + "  " * depth + plain_text(frame) + desc)
        if frame in seen:
            return
        seen.add(frame)
        for e in sorted(children.get(frame, []), key=lambda e: e["child"]):
            walk(e["child"], depth + 1, e, seen)

    seen: set = set()
    for root in roots:
        walk(root, 0, None, seen)
    for frame, parents in tf.get("conflicts", {}).items():
        out.append(f"  ! frame {plain_text(frame)} has more than one parent: {plain_text(', '.join(parents))}")
    return out
