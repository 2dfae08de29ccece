"""Shared pieces of the benchmark scripts: synthetic data, timing whole commands, peak memory,
reading the RMSE each tool prints, and markdown tables.

Every measurement is of a whole command run as a subprocess (start-up, imports, reading the
files, the metric, printing), wall clock, best of a few repeats; peak memory is the child's
maximum resident set size from ``os.wait4``.
"""

from __future__ import annotations

import json
import os
import platform
import re
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
OUT = os.path.join(HERE, "out")  # gitignored
BYTES_PER_POSE = 8 + 24 + 32  # int64 stamp, 3 float64 position, 4 float64 quaternion


_SLAMEVAL: list[str] = []


def slameval_bin() -> str:
    """The ``slameval`` of a venv holding this checkout and its core dependencies only (see
    slameval_env.py), installed afresh on the first call."""
    if not _SLAMEVAL:
        import slameval_env  # perf/ is on sys.path when run as a script

        _SLAMEVAL.append(slameval_env.ensure())
    return _SLAMEVAL[0]


def has_subcommand(name: str) -> bool:
    r = subprocess.run([slameval_bin(), name, "--help"], capture_output=True, text=True)
    return r.returncode == 0


def machine() -> str:
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    import numpy

    return (
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}, numpy {numpy.__version__}; load average before: "
        f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f}"
    )


def load_1min() -> float:
    return os.getloadavg()[0] if hasattr(os, "getloadavg") else 0.0


def wait_quiet(limit: float = 0.5, max_wait: float = 60.0) -> float:
    """Wait (up to ``max_wait`` s) until the 1-minute load average is below ``limit``;
    returns the load average then (other processes may share the machine)."""
    t0 = time.time()
    while load_1min() > limit and time.time() - t0 < max_wait:
        time.sleep(2.0)
    return load_1min()


# ------------------------------------------------------------------------------------ data


def _write_if_missing(path: str, make) -> None:
    if os.path.exists(path):
        return
    tmp = path + ".part"
    make(tmp)
    os.replace(tmp, path)


def tum_pair(n_est: int) -> tuple[str, str, int, int]:
    """(gt path, est path, gt poses, est poses) of ``make_pair(n_est)`` as TUM files: ground
    truth at 100 Hz, estimate at 20 Hz (5 * n_est + 1 and n_est poses). Kept in perf/out/."""
    gt, est = (os.path.join(OUT, f"pair_{n_est}_{k}.txt") for k in ("gt", "est"))
    if not (os.path.exists(gt) and os.path.exists(est)):
        _in_child("_make_tum_pair", n_est)
    return gt, est, count_lines(gt), count_lines(est)


def kitti_pair(n: int) -> tuple[str, str]:
    """(gt, est) KITTI pose files of ``n`` frames each, index-matched: the ground truth of
    ``make_pair(n)`` taken at every 5th pose (20 Hz) and the estimate."""
    gt, est = (os.path.join(OUT, f"kitti_{n}_{k}.txt") for k in ("gt", "est"))
    if not (os.path.exists(gt) and os.path.exists(est)):
        _in_child("_make_kitti_pair", n)
    return gt, est


def _in_child(maker: str, n: int) -> None:
    """Make a pair in a child process, never in this one: on Linux a child's peak RSS
    (``ru_maxrss`` from wait4) is at least its parent's peak when it was started, so a
    harness that had made the 1M pair itself (~4 GB) reported ~4 GB for every command it ran."""
    code = f"import sys; sys.path.insert(0, {HERE!r}); import _common; _common.OUT = {OUT!r}; _common.{maker}({n})"
    subprocess.run([sys.executable, "-c", code], check=True)


def _make_tum_pair(n_est: int) -> None:
    from slameval.formats import write_trajectory
    from slameval.synthetic import make_pair

    os.makedirs(OUT, exist_ok=True)
    gt, est = (os.path.join(OUT, f"pair_{n_est}_{k}.txt") for k in ("gt", "est"))
    t0 = time.time()
    print(f"  generating the {n_est}-pose pair (write_trajectory, TUM)...", file=sys.stderr, flush=True)
    ref, e, _ = make_pair(n_est)
    _write_if_missing(gt, lambda p: write_trajectory(p, ref, "tum"))
    _write_if_missing(est, lambda p: write_trajectory(p, e, "tum"))
    print(f"  ... {time.time() - t0:.0f} s", file=sys.stderr, flush=True)


def _make_kitti_pair(n: int) -> None:
    from slameval.formats import write_trajectory
    from slameval.synthetic import make_pair

    os.makedirs(OUT, exist_ok=True)
    gt, est = (os.path.join(OUT, f"kitti_{n}_{k}.txt") for k in ("gt", "est"))
    print(f"  generating the {n}-frame KITTI pair...", file=sys.stderr, flush=True)
    ref, e, _ = make_pair(n)
    ref = ref.subset(slice(2, 2 + 5 * n, 5))
    _write_if_missing(gt, lambda p: write_trajectory(p, ref, "kitti"))
    _write_if_missing(est, lambda p: write_trajectory(p, e, "kitti"))


def count_lines(path: str) -> int:
    n = 0
    with open(path, "rb") as f:
        while True:
            block = f.read(1 << 24)
            if not block:
                return n
            n += block.count(b"\n")


# ------------------------------------------------------------------------------------ runs


def bench_env() -> dict:
    """The environment of the timed commands: as a user's shell has it, except that Python's
    bytecode cache is allowed (some sandboxes set PYTHONDONTWRITEBYTECODE, which would make
    every slameval start compile its sources while evo's venv has its .pyc from pip)."""
    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def run_rusage(cmd: list[str], timeout: float | None = None) -> dict:
    """Run ``cmd`` with its output to temporary files and wait4 for it (blocking, so the
    parent does not compete for a core): wall time and the child's peak RSS (ru_maxrss, KB
    on Linux: at least this process's own peak when it starts the child, so this process
    stays small: see :func:`_in_child`). A timer kills it after ``timeout`` seconds."""
    import tempfile
    import threading

    with tempfile.TemporaryFile() as fo, tempfile.TemporaryFile() as fe:
        t0 = time.perf_counter()
        p = subprocess.Popen(cmd, stdout=fo, stderr=fe, env=bench_env())
        killed = threading.Event()

        def kill():
            killed.set()
            p.kill()

        timer = threading.Timer(timeout, kill) if timeout else None
        if timer:
            timer.start()
        _, status, ru = os.wait4(p.pid, 0)
        wall = time.perf_counter() - t0
        if timer:
            timer.cancel()
        p.returncode = os.waitstatus_to_exitcode(status)
        if killed.is_set():
            return {"time": None, "rss_mb": None, "rc": None, "out": "", "err": "timeout", "timeout": True}
        fo.seek(0)
        fe.seek(0)
        scale = 1.0 if sys.platform == "darwin" else 1024.0  # bytes on macOS, KB elsewhere
        return {
            "time": wall,
            "rss_mb": ru.ru_maxrss * scale / 1e6,
            "rc": p.returncode,
            "out": fo.read().decode(errors="replace"),
            "err": fe.read().decode(errors="replace"),
            "timeout": False,
        }


def run_best(cmd: list[str], repeats: int = 3, timeout: float | None = None) -> dict:
    """Best (smallest) wall time of ``repeats`` runs and the largest peak RSS among them."""
    return run_side_by_side({"cmd": (cmd, repeats)}, timeout)["cmd"]


def run_side_by_side(commands: dict[str, tuple[list[str], int]], timeout: float | None = None) -> dict:
    """{key: (cmd, repeats)} -> {key: best run}: the runs of the commands interleaved (each
    command's runs spread evenly over the whole time), so that a slow spell of a shared
    machine weighs on every command alike; per command the smallest wall time and the largest
    peak RSS. A command that times out is run no more."""
    slots = sorted((i / repeats, key) for key, (_, repeats) in commands.items() for i in range(max(1, repeats)))
    runs: dict[str, list] = {key: [] for key in commands}
    stopped: dict[str, dict] = {}
    for _, key in slots:
        if key in stopped:
            continue
        cmd = commands[key][0]
        r = run_rusage(cmd, timeout)
        if r["timeout"]:
            stopped[key] = dict(r, times=[])
            continue
        if r["rc"] != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed ({r['rc']}): {r['err'].strip()[-500:]}")
        runs[key].append(r)
    out = dict(stopped)
    for key, rs in runs.items():
        if key not in stopped:
            best = min(rs, key=lambda r: r["time"])
            out[key] = dict(best, times=[r["time"] for r in rs], rss_mb=max(r["rss_mb"] for r in rs))
    return out


# ------------------------------------------------------------------------------------ numbers


def evo_stat(text: str, key: str = "rmse") -> float | None:
    """A statistic from evo's printed table (``      rmse\t3.748364``)."""
    m = re.search(rf"^\s*{key}\s+([-+0-9.eE]+|nan|inf)\s*$", text, re.M)
    return float(m.group(1)) if m else None


def slameval_json(cmd: list[str]) -> dict:
    r = subprocess.run(cmd + ["--json"], capture_output=True, text=True, check=True, env=bench_env())
    return json.loads(r.stdout)


def rmse_of(obj: dict) -> float | None:
    """The RMSE in a slameval --json result (first estimate)."""
    if "results" in obj:
        obj = obj["results"][0]
    stats = obj.get("stats") or {}
    return stats.get("rmse")


def agree(a: float | None, b: float | None, printed_decimals: int = 6) -> bool | None:
    """Equal to within the precision evo prints (%f: 6 decimals) and 1e-6 relative."""
    if a is None or b is None:
        return None
    return abs(a - b) <= 0.5 * 10.0**-printed_decimals + 1e-6 * max(abs(a), abs(b))


def fmt_s(x: float | None) -> str:
    if x is None:
        return "-"
    return f"{x:.3f}" if x < 10 else f"{x:.1f}"


def fmt_ratio(a: float | None, b: float | None) -> str:
    if a is None or b is None or a <= 0:
        return "-"
    return f"{b / a:.1f}x"


def markdown(headers: list[str], rows: list[list]) -> str:
    lines = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" for _ in headers) + "|"]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def save_json(name: str, obj) -> str:
    os.makedirs(OUT, exist_ok=True)
    path = os.path.join(OUT, name)
    with open(path, "w") as f:
        json.dump(obj, f, indent=1)
    return path


# the columns of bench_ape.py's and bench_rpe.py's result tables
RESULT_HEADERS = [
    "case", "poses (gt + est)", "slameval s", "evo s", "evo/slameval", "target", "", "slameval MB", "evo MB",
    "slameval MB / parsed", "rmse slameval", "rmse evo", "agree", "load",
]


def result_row(name: str, n_gt: int, n_est: int, s: dict, e: dict | None, e_time: float | None, evo_txt: str,
               goal: str, verdict: str, s_rmse: float | None, e_rmse: float | None, load: float) -> list[str]:
    """One row under RESULT_HEADERS: slameval's run ``s`` beside evo's ``e`` (None: not run)."""
    parsed_mb = (n_gt + n_est) * BYTES_PER_POSE / 1e6
    return [
        name,
        f"{n_gt:,} + {n_est:,}",
        fmt_s(s["time"]),
        evo_txt,
        fmt_ratio(s["time"], e_time),
        goal,
        verdict,
        f"{s['rss_mb']:.0f}",
        "-" if e is None or e["timeout"] else f"{e['rss_mb']:.0f}",
        f"{s['rss_mb'] / parsed_mb:.2f}x",
        "-" if s_rmse is None else f"{s_rmse:.6f}",
        "-" if e_rmse is None else f"{e_rmse:.6f}",
        {True: "yes", False: "NO", None: "-"}[agree(s_rmse, e_rmse)],
        f"{load:.2f}",
    ]
