#!/usr/bin/env python3
"""Gathering one topic's messages from MCAP: slameval's index reader against the ``mcap`` package.

slameval reads an indexed, chunked MCAP file through its chunk and message indexes with numpy
(:func:`slameval.formats.mcap_index.read_mcap_topic`). The ``mcap`` package (PyPI, MIT; not a
dependency: ``pip install mcap`` to run this) reads the same through its ``SeekingReader``
(``make_reader(f).iter_messages(topics=[...], log_time_order=True)``), one Python object a
message. Both are timed in-process, best of --repeat, on the same files, and the messages
compared (count, record times, and the bytes of up to 2,000 of them):

- the shared ``nav2_turtlebot.mcap`` (``/odom``, ``/amcl_pose``);
- the 1M-message MCAP bag of ``bench_bag.py`` (written once under perf/out/bags/, or --bag).

    python perf/bench_mcap.py [--messages 1000000] [--repeat 3] [--bag FOLDER]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import bench_bag  # perf/ is on sys.path when run as a script

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "real" / "nav2_turtlebot.mcap"


def with_mcap_package(files: list[Path], topic: str):
    """The messages of ``topic`` read by the mcap package, as slameval holds them."""
    from mcap.reader import make_reader

    from slameval.formats.bag_messages import SerializedMessages

    raws, rec = [], []
    for path in files:
        with open(path, "rb") as f:
            for _, _, message in make_reader(f).iter_messages(topics=[topic], log_time_order=True):
                raws.append(message.data)
                rec.append(message.log_time)
    return SerializedMessages.from_list(raws, rec)


def best(fn, files: list[Path], topic: str, repeat: int):
    """(best seconds, the last result) of ``repeat`` calls."""
    times, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn(files, topic)
        times.append(time.perf_counter() - t)
    return min(times), out


def same_messages(a, b) -> bool:
    import numpy as np

    if len(a) != len(b) or not np.array_equal(a.rec, b.rec):
        return False
    return all(a.raw(i) == b.raw(i) for i in range(0, len(a), max(1, len(a) // 2000)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--messages", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--bag", metavar="FOLDER", help="an MCAP bag of bench_bag.py already written (default: write it)")
    args = ap.parse_args()

    from slameval.formats.mcap_index import read_mcap_topic

    bag = args.bag or bench_bag.make_bags(args.messages)["MCAP"]
    cases = [([SHARED], "/odom"), ([SHARED], "/amcl_pose"),
             (sorted(Path(bag).glob("*.mcap")), bench_bag.TOPIC)]
    print("| file | topic | messages | slameval `read_mcap_topic` | `mcap` package | slower by | same messages |")
    print("|---|---|---|---|---|---|---|")
    for files, topic in cases:
        t_ours, ours = best(read_mcap_topic, files, topic, args.repeat)
        t_pkg, theirs = best(with_mcap_package, files, topic, args.repeat)
        size = sum(os.path.getsize(f) for f in files) / 1e6
        print(f"| {files[0].name} ({size:.0f} MB) | {topic} | {len(ours):,} | {1000 * t_ours:.0f} ms | "
              f"{1000 * t_pkg:.0f} ms | {t_pkg / t_ours:.1f}x | {same_messages(ours, theirs)} |")


if __name__ == "__main__":
    main()
