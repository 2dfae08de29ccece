#!/usr/bin/env python3
"""Reading a 1M-message pose topic from a ROS 2 bag: slameval against evo on the same files.

Writes (once, kept under perf/out/bags/) two ROS 2 bags holding the same 1,000,000
geometry_msgs/PoseStamped messages on /pose (a 200 Hz random walk, 83 min): one with MCAP
storage, one with sqlite3 storage. Then, for each bag, side by side in one run:

- reading the topic in-process, imports excluded: evo's ``file_interface.read_bag_trajectory``
  (evo 1.38.1, in its venv) against slameval's ``read_trajectory``;
- the command-line job, wall time of the whole process: ``evo_traj bag2 BAG /pose
  --save_as_tum`` against ``slameval convert BAG out.tum --topic /pose`` (read the topic,
  write a TUM file);

and checks the two TUM files agree: positions and quaternions to 1e-12, and how far evo's
stamps (float seconds, %.18e) are from the exact nanoseconds in the bag.

evo is used from --evo-venv (default: $EVO_VENV, else /work/evo-venv when it exists, else
perf/out/evo-venv), which is created from PyPI (``pip install evo==1.38.1``) when missing.

    python perf/bench_bag.py [--messages 1000000] [--repeat 3] [--skip-evo] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time

import evo_env  # perf/ is on sys.path when run as a script

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "out")
TOPIC = "/pose"


def default_evo_venv() -> str:
    if os.environ.get("EVO_VENV"):
        return os.environ["EVO_VENV"]
    return "/work/evo-venv" if os.path.isdir("/work/evo-venv") else os.path.join(OUT, "evo-venv")


def ensure_evo(venv: str) -> str:
    """The bin folder of a venv with evo 1.38.1, created from PyPI when missing (evo_env.py)."""
    return os.path.dirname(evo_env.ensure(venv)["evo_ape"])


def slameval_cmd() -> list[str]:
    cand = os.path.join(os.path.dirname(sys.executable), "slameval")
    if os.path.exists(cand):
        return [cand]
    return [sys.executable, "-c", "import sys; from slameval.cli import main; sys.exit(main())"]


def cdr_pose_stamped(stamps_ns, values, frame: bytes = b"map"):
    """CDR (little endian) geometry_msgs/PoseStamped messages, one row of bytes each, built
    with numpy: header stamp, frame_id, then x y z qx qy qz qw."""
    import numpy as np

    n = len(stamps_ns)
    head = 16 + len(frame) + 1
    pad = (-(head - 4)) % 8
    buf = np.zeros((n, head + pad + 56), dtype=np.uint8)
    buf[:, 1] = 1  # encapsulation 00 01 00 00: CDR little endian
    sec, nsec = np.divmod(stamps_ns, 10**9)
    buf[:, 4:8] = sec.astype("<i4").view(np.uint8).reshape(n, 4)
    buf[:, 8:12] = nsec.astype("<u4").view(np.uint8).reshape(n, 4)
    buf[:, 12:16] = np.frombuffer(np.uint32(len(frame) + 1).tobytes(), dtype=np.uint8)
    buf[:, 16:16 + len(frame)] = np.frombuffer(frame, dtype=np.uint8)
    buf[:, head + pad:] = np.ascontiguousarray(values, dtype="<f8").view(np.uint8).reshape(n, 56)
    return buf


def make_bags(n: int) -> dict[str, str]:
    """{'MCAP': folder, 'sqlite3': folder} with n PoseStamped on /pose, written once."""
    import numpy as np
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    root = os.path.join(OUT, "bags")
    os.makedirs(root, exist_ok=True)
    out = {}
    rng = np.random.default_rng(42)
    stamps = 1_700_000_000_123_456_789 + np.arange(n, dtype=np.int64) * 5_000_000 + rng.integers(0, 1000, n)
    pos = np.cumsum(rng.normal(scale=0.005, size=(n, 3)), axis=0)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    rows = None
    for storage in ("MCAP", "sqlite3"):
        path = os.path.join(root, f"pose_{n}_{storage.lower()}")
        out[storage] = path
        if os.path.exists(os.path.join(path, "metadata.yaml")):
            continue
        shutil.rmtree(path, ignore_errors=True)
        if rows is None:
            rows = cdr_pose_stamped(stamps, np.hstack([pos, q]))
        print(f"writing {path} ({n} messages) ...", file=sys.stderr)
        ts = get_typestore(Stores.LATEST)
        plugin = StoragePlugin.MCAP if storage == "MCAP" else StoragePlugin.SQLITE3
        with Writer(path, version=8, storage_plugin=plugin) as w:
            conn = w.add_connection(TOPIC, "geometry_msgs/msg/PoseStamped", typestore=ts)
            record = (stamps + 1_000_000).tolist()
            for i in range(n):
                w.write(conn, record[i], rows[i].tobytes())
    return out


def timed(argv: list[str], cwd: str, output: str) -> float:
    """Wall time of one run of ``argv`` writing ``output`` (removed first: evo asks before
    overwriting a file)."""
    if os.path.exists(output):
        os.remove(output)
    t0 = time.perf_counter()
    p = subprocess.run(argv, cwd=cwd, capture_output=True, text=True, stdin=subprocess.DEVNULL)
    dt = time.perf_counter() - t0
    if p.returncode != 0 or not os.path.exists(output):
        raise SystemExit(f"failed ({p.returncode}): {' '.join(argv)}\n{p.stdout[-2000:]}{p.stderr[-2000:]}")
    return dt


READ_SLAMEVAL = """
import sys, time
from slameval.formats import read_trajectory
import slameval.formats.bag, rosbags.highlevel  # imported lazily on the first bag: not timed, as evo's imports
t = time.perf_counter()
traj = read_trajectory(sys.argv[1], "bag2", topic=sys.argv[2])
sys.stdout.write(repr(time.perf_counter() - t))
"""
READ_EVO = """
import sys, time
from rosbags.rosbag2 import Reader
from evo.tools import file_interface
t = time.perf_counter()
with Reader(sys.argv[1]) as reader:
    traj = file_interface.read_bag_trajectory(reader, sys.argv[2])
sys.stdout.write(repr(time.perf_counter() - t))
"""


def read_time(python: str, code: str, bag: str, repeat: int) -> float:
    """Best in-process time of reading the topic (imports excluded), each run a fresh process."""
    best = float("inf")
    for _ in range(repeat):
        p = subprocess.run([python, "-c", code, bag, TOPIC], capture_output=True, text=True)
        if p.returncode != 0:
            raise SystemExit(f"reading failed with {python}:\n{p.stderr[-2000:]}")
        best = min(best, float(p.stdout))
    return best


def compare_tum(ours: str, evo: str) -> dict:
    """Agreement of the two TUM files: poses, and evo's stamps against the exact ones."""
    import numpy as np

    from slameval.formats import read_trajectory

    a = read_trajectory(ours, "tum")
    b = np.loadtxt(evo)
    d_pose = float(np.abs(np.hstack([a.positions, a.orientations_xyzw]) - b[:, 1:8]).max())
    evo_ns = np.round(b[:, 0] * 1e9)  # what evo's seconds mean, to the nearest ns
    d_stamp = float(np.abs(evo_ns - a.stamps_ns.astype(np.float64)).max())
    return {"n_ours": len(a), "n_evo": int(b.shape[0]), "max_pose_diff": d_pose, "max_evo_stamp_error_ns": d_stamp}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--messages", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=3, help="runs of each command; the best is reported")
    ap.add_argument("--evo-venv", default=default_evo_venv())
    ap.add_argument("--skip-evo", action="store_true")
    ap.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    args = ap.parse_args()

    from importlib.metadata import version

    import numpy

    import slameval

    bags = make_bags(args.messages)
    evo_bin = None if args.skip_evo else ensure_evo(args.evo_venv)
    results = {"messages": args.messages, "repeat": args.repeat, "machine": {
        "python": platform.python_version(), "platform": platform.platform(), "cpu": platform.processor() or
        platform.machine(), "cpus": os.cpu_count(), "slameval": slameval.__version__, "rosbags": version("rosbags"),
        "numpy": numpy.__version__, "evo": None if args.skip_evo else evo_env.EVO_VERSION}, "bags": {}}
    for storage, bag in bags.items():
        size = sum(os.path.getsize(os.path.join(bag, f)) for f in os.listdir(bag))
        row = {"path": bag, "size_mb": size / 1e6}
        with tempfile.TemporaryDirectory() as tmp:
            ours = os.path.join(tmp, "ours.tum")
            cmd = slameval_cmd() + ["convert", bag, ours, "--topic", TOPIC, "-q"]
            row["slameval_convert_s"] = min(timed(cmd, tmp, ours) for _ in range(args.repeat))
            row["slameval_read_s"] = read_time(sys.executable, READ_SLAMEVAL, bag, args.repeat)
            if evo_bin:
                cmd = [os.path.join(evo_bin, "evo_traj"), "bag2", bag, TOPIC, "--save_as_tum"]
                theirs = os.path.join(tmp, TOPIC.strip("/") + ".tum")
                row["evo_traj_s"] = min(timed(cmd, tmp, theirs) for _ in range(args.repeat))
                row["speedup"] = row["evo_traj_s"] / row["slameval_convert_s"]
                row["evo_read_s"] = read_time(os.path.join(evo_bin, "python"), READ_EVO, bag, args.repeat)
                row["read_speedup"] = row["evo_read_s"] / row["slameval_read_s"]
                row["agreement"] = compare_tum(ours, theirs)
        results["bags"][storage] = row
        print(f"{storage}: {json.dumps(row)}", file=sys.stderr)

    m = results["machine"]
    print(f"\n{args.messages:,} geometry_msgs/PoseStamped on {TOPIC}; best of {args.repeat}; "
          f"{m['cpu']}, {m['cpus']} cpus, Python {m['python']}, slameval {m['slameval']}, rosbags {m['rosbags']}"
          + (f", evo {evo_env.EVO_VERSION}" if evo_bin else "") + "\n")
    print("| ROS 2 bag storage | size | reading: evo `read_bag_trajectory` | reading: slameval `read_trajectory` "
          "| speed-up | `evo_traj bag2 BAG /pose --save_as_tum` | `slameval convert BAG out.tum --topic /pose` "
          "| speed-up |")
    print("|---|---|---|---|---|---|---|---|")
    def cell(r: dict, key: str, unit: str = " s", digits: int = 2) -> str:
        return f"{r[key]:.{digits}f}{unit}" if key in r else "-"

    for storage, r in results["bags"].items():
        print(f"| {storage} | {r['size_mb']:.0f} MB | {cell(r, 'evo_read_s')} | {cell(r, 'slameval_read_s')} | "
              f"{cell(r, 'read_speedup', 'x', 1)} | {cell(r, 'evo_traj_s')} | {cell(r, 'slameval_convert_s')} | "
              f"{cell(r, 'speedup', 'x', 1)} |")
    for storage, r in results["bags"].items():
        if "agreement" in r:
            a = r["agreement"]
            print(f"\n{storage}: {a['n_ours']} poses (evo {a['n_evo']}); largest pose difference "
                  f"{a['max_pose_diff']:.3g}; evo's stamps off the exact ones by up to "
                  f"{a['max_evo_stamp_error_ns']:.0f} ns")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=1)


if __name__ == "__main__":
    main()
