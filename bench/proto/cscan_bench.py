#!/usr/bin/env python3
"""Measure the compiled option for the text parser: a plain C loop (bench/proto/cscan.c,
the same arithmetic as formats/text.py: Clinger's fast path, one x87 extended operation with
the half-way check, glibc's strtod otherwise) built with the system C compiler into
bench/out/, loaded with ctypes, against the numpy reader on the same file.

    python bench/proto/cscan_bench.py [FILE]   (default: the 100k ground truth of bench_ape.py)

A prototype for the decision in bench/README.md, not part of slameval: it handles only
whitespace-separated rows without comments and declines anything else.
"""

from __future__ import annotations

import ctypes
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

import _common as C  # noqa: E402
import numpy as np  # noqa: E402


def build() -> str:
    lib = os.path.join(C.OUT, "cscan.so")
    src = os.path.join(HERE, "cscan.c")
    if not os.path.exists(lib) or os.path.getmtime(lib) < os.path.getmtime(src):
        os.makedirs(C.OUT, exist_ok=True)
        subprocess.run(["cc", "-O2", "-shared", "-fPIC", "-o", lib, src], check=True)
    return lib


def main() -> int:
    path = sys.argv[1] if len(sys.argv) > 1 else C.tum_pair(100_000)[0]
    t0 = time.perf_counter()
    lib = ctypes.CDLL(build())
    load_ms = (time.perf_counter() - t0) * 1e3
    lib.parse.restype = ctypes.c_long
    data = open(path, "rb").read()
    rows = data.count(b"\n") + 1
    out = np.empty((rows, 8))
    ns = np.empty(rows, np.int64)
    best = 1e9
    for _ in range(3):
        t = time.perf_counter()
        n = lib.parse(data, len(data), 8, out.ctypes.data_as(ctypes.c_void_p), ns.ctypes.data_as(ctypes.c_void_p), rows)
        best = min(best, time.perf_counter() - t)
    from slameval.formats import text as tx

    ref = tx._read_table_loadtxt(path, (8, 4), True, "TUM")
    same = n == ref.values.shape[0] and np.array_equal(out[:n].view(np.uint64), ref.values.view(np.uint64))
    fast = 1e9
    tx._cores = lambda: 1  # one thread, to compare the cost per core
    for _ in range(3):
        t = time.perf_counter()
        tx._read_fast(path, (8, 4), True)
        fast = min(fast, time.perf_counter() - t)
    print(f"{path}: {n} rows")
    print(
        f"C loop (1 thread): {best:.3f} s, {best / max(n * 8, 1) * 1e9:.1f} ns/number; library load {load_ms:.2f} ms;"
        f" values bit-identical to loadtxt: {same}; stamps identical: {np.array_equal(ns[:n], ref.stamps_ns)}"
    )
    print(f"numpy reader (1 thread): {fast:.3f} s, {fast / max(n * 8, 1) * 1e9:.1f} ns/number")
    return 0


if __name__ == "__main__":
    sys.exit(main())
