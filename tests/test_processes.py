"""The console script as a process: signals, a closed or full standard output, worker
processes that die with ``bench``, and Dask addresses that are not Dask schedulers.

Every test runs the installed ``slameval`` console script in a subprocess (with timeouts) and
looks at its exit status, its stderr and, through /proc, its processes. A signal is sent once
the process handles signals (its SIGTERM bit in /proc/PID/status SigCgt): before that moment
(the interpreter starting, the script's ``import re``, the ``slameval`` package) the signals
are Python's, out of this package's reach. Only loopback addresses are used.
"""

from __future__ import annotations

import http.server
import os
import signal
import socket
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest

from procfs import alive, descendants, handles_signals, wait_for  # tests/procfs.py
from slameval.core.errors import SlamevalError
from slameval.formats import write_trajectory
from slameval.synthetic import make_pair

LINUX = sys.platform.startswith("linux")
SLAMEVAL = Path(sys.executable).with_name("slameval")
pytestmark = [
    pytest.mark.skipif(not SLAMEVAL.exists(), reason="the slameval console script is not installed beside python"),
    pytest.mark.skipif(not LINUX, reason="reads processes and signal masks from /proc"),
]

INTERRUPTED = "slameval: error: interrupted"
TIMEOUT = 60  # every subprocess: a hung test fails instead of hanging the suite
# How long killed workers may take to be gone. They die with their parent at once (PDEATHSIG); on
# a loaded 2-core machine the kernel may still take seconds to schedule their exit, so the bound
# has room: what it tells apart is "gone" from "left running" (orphans live on for ever).
DIE_S = 15.0
# How long a bench may run past its --scheduler-timeout, counted from the peer's first contact
# (the +1 s the command promises, with room for a loaded machine's scheduling).
PAST_TIMEOUT_S = 1.0 + 3.0


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env.pop("SLAMEVAL_DEBUG", None)
    return env


def start(*args: str, **kw) -> subprocess.Popen:
    kw.setdefault("stdout", subprocess.DEVNULL)
    kw.setdefault("stderr", subprocess.PIPE)
    return subprocess.Popen([str(SLAMEVAL), *args], env=_env(), text=True, **kw)


def run(*args: str, **kw) -> subprocess.CompletedProcess:
    kw.setdefault("capture_output", True)
    return subprocess.run([str(SLAMEVAL), *args], env=_env(), text=True, timeout=TIMEOUT, **kw)


def started(*args: str, **kw) -> subprocess.Popen:
    """The command started and handling signals."""
    p = start(*args, **kw)
    if not wait_for(lambda: handles_signals(p.pid) or p.poll() is not None, 20):
        p.kill()
        pytest.fail("the command never installed its signal handlers")
    assert p.poll() is None, "the command ended before it could be signalled"
    return p


def ended(p: subprocess.Popen) -> tuple[int, list[str]]:
    _, err = p.communicate(timeout=TIMEOUT)
    return p.returncode, err.splitlines()


@pytest.fixture(scope="module")
def big(tmp_path_factory) -> tuple[str, str]:
    """A 300,000-pose ground truth (48 MB) and a 60,000-pose estimate: ``ape`` on them takes
    ~0.3 s, ``convert`` of the ground truth ~2 s (signals come within 0.05 s and 0.5 s of
    their start)."""
    root = tmp_path_factory.mktemp("big")
    ref, est, _ = make_pair(60_000, seed=3)
    gt, es = str(root / "gt.txt"), str(root / "est.txt")
    write_trajectory(gt, ref, "tum")
    write_trajectory(es, est, "tum")
    return gt, es


@pytest.fixture(scope="module")
def many_runs(tmp_path_factory) -> Path:
    """A benchmark config of 240 runs (120 estimates, ape and rpe; ~5 s on two workers): the
    same 20,000-pose estimate under 120 trial names."""
    root = tmp_path_factory.mktemp("bench")
    ref, est, _ = make_pair(20_000, seed=5)
    write_trajectory(str(root / "gt.txt"), ref, "tum")
    (root / "a").mkdir()
    first = root / "a" / "s_0.txt"
    write_trajectory(str(first), est, "tum")
    for t in range(1, 120):
        os.link(first, root / "a" / f"s_{t}.txt")
    (root / "bench.yaml").write_text(textwrap.dedent("""\
        sequences: {s: gt.txt}
        algorithms: {a: {estimate: "a/{sequence}_{trial}.txt"}}
        metrics:
          ape: {align: se3}
          rpe: {delta: 1, delta_unit: m}
        """))
    return root


# --------------------------------------------------------------------------------------
# F11: the workers die with bench


def _kill_9_leaves_nothing(p: subprocess.Popen, n_workers: int, ready: float) -> None:
    """Once ``bench`` has ``n_workers`` descendants and ran ``ready`` s more, kill -9 it:
    within DIE_S none of them runs and nothing holds its stderr pipe any more."""
    assert wait_for(lambda: len(descendants(p.pid)) >= n_workers or p.poll() is not None, 30, every=0.02)
    time.sleep(ready)
    kids = descendants(p.pid)
    assert p.poll() is None and len(kids) >= n_workers, "bench ended before the kill: give it more work"
    p.kill()
    p.wait(timeout=TIMEOUT)
    assert wait_for(lambda: not any(alive(k) for k in kids), DIE_S, every=0.02), \
        f"still running {DIE_S} s after kill -9 of bench: {[k for k in kids if alive(k)]}"
    # the workers held bench's stderr (F11: whoever read it hung); now it ends at once
    done = threading.Event()
    threading.Thread(target=lambda: (p.stderr.read(), done.set()), daemon=True).start()
    assert done.wait(DIE_S), "bench's stderr pipe is still held open"


def test_kill_9_of_bench_kills_its_pool_workers(many_runs):
    p = start("bench", "bench.yaml", "-q", "--no-record", "-j", "2", cwd=many_runs)
    try:
        _kill_9_leaves_nothing(p, 2, ready=0.5)
    finally:
        p.kill()


def test_kill_9_of_bench_kills_its_workers_at_once_too(many_runs):
    """Killed as soon as the pool exists, its workers maybe still starting."""
    p = start("bench", "bench.yaml", "-q", "--no-record", "-j", "2", cwd=many_runs)
    try:
        _kill_9_leaves_nothing(p, 1, ready=0.0)
    finally:
        p.kill()


def test_kill_9_of_a_process_whose_pool_has_a_fork_server_kills_its_workers(many_runs):
    """With another thread running the pool forks its workers from a fork server, which lives
    as long as they do: they watch the process that made the pool themselves."""
    script = textwrap.dedent(f"""
        import threading, time
        from slameval.runs import load_config, run_bench
        threading.Thread(target=time.sleep, args=(60,), daemon=True).start()  # a thread: a fork server
        run_bench(load_config({str(many_runs / "bench.yaml")!r}), jobs=2, progress=False)
    """)
    p = subprocess.Popen([sys.executable, "-c", script], env=_env(), stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE, text=True)
    try:
        _kill_9_leaves_nothing(p, 3, ready=0.5)  # the fork server and two workers (and a resource tracker)
    finally:
        p.kill()


def test_kill_9_of_bench_kills_its_dask_local_cluster(many_runs):
    pytest.importorskip("distributed")
    p = start("bench", "bench.yaml", "-q", "--no-record", "--scheduler", "local:2", cwd=many_runs)
    try:
        _kill_9_leaves_nothing(p, 2, ready=1.5)
    finally:
        p.kill()


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_a_signal_to_bench_stops_its_workers_with_one_line(many_runs, tmp_path, sig):
    db = tmp_path / "h.db"
    p = started("bench", "bench.yaml", "-q", "--db", str(db), "-j", "2", cwd=many_runs)
    assert wait_for(lambda: len(descendants(p.pid)) >= 2, 20, every=0.02)
    time.sleep(0.3)
    kids = descendants(p.pid)
    p.send_signal(getattr(signal, sig))
    status, err = ended(p)
    assert status == 128 + getattr(signal, sig)
    assert err == [INTERRUPTED if sig == "SIGINT" else f"slameval: error: terminated by {sig}"]
    assert wait_for(lambda: not any(alive(k) for k in kids), DIE_S, every=0.02)


@pytest.mark.parametrize("sig, after", [("SIGINT", 0.0), ("SIGINT", 0.3), ("SIGHUP", 0.3)])
def test_a_signal_to_the_process_group_of_bench_is_one_line(many_runs, sig, after):
    """Ctrl-C at the terminal (or a closed terminal's SIGHUP) reaches bench and its workers:
    the workers, started or starting, say nothing; bench says its one line."""
    p = started("bench", "bench.yaml", "-q", "--no-record", "-j", "2", cwd=many_runs, start_new_session=True)
    assert wait_for(lambda: len(descendants(p.pid)) >= 1, 20, every=0.001)
    time.sleep(after)
    kids = descendants(p.pid)
    os.killpg(p.pid, getattr(signal, sig))
    status, err = ended(p)
    assert (status, err) == (128 + getattr(signal, sig),
                             [INTERRUPTED if sig == "SIGINT" else f"slameval: error: terminated by {sig}"])
    assert wait_for(lambda: not any(alive(k) for k in kids), DIE_S, every=0.02)


# --------------------------------------------------------------------------------------
# F9, F8: signals are one line and their exit status, whenever they come


@pytest.mark.parametrize("after", [0.0, 0.005, 0.02, 0.05])
def test_ctrl_c_at_start_is_one_line_and_130(big, after):
    """From the first moment the command handles signals (its imports follow): exit 130,
    ``slameval: error: interrupted``, no traceback."""
    gt, est = big
    p = started("ape", gt, est)
    time.sleep(after)
    assert p.poll() is None, "ape ended before the signal"
    p.send_signal(signal.SIGINT)
    assert ended(p) == (130, [INTERRUPTED])


@pytest.mark.parametrize("after", [0.1, 0.25, 0.5])
def test_ctrl_c_while_converting_is_one_line_and_leaves_no_file(big, tmp_path, after):
    gt, _ = big
    out = tmp_path / "out" / "gt.kitti"
    out.parent.mkdir()
    p = started("convert", gt, str(out))
    time.sleep(after)
    assert p.poll() is None, "convert ended before the signal"
    p.send_signal(signal.SIGINT)
    assert ended(p) == (130, [INTERRUPTED])
    assert list(out.parent.iterdir()) == [], "a partial or temporary file was left"


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGHUP"])
def test_sigterm_and_sighup_are_one_line_and_128_plus_n(big, tmp_path, sig):
    gt, _ = big
    out = tmp_path / "gt.txt"
    p = started("convert", gt, str(out))
    time.sleep(0.3)
    assert p.poll() is None, "convert ended before the signal"
    p.send_signal(getattr(signal, sig))
    assert ended(p) == (128 + getattr(signal, sig), [f"slameval: error: terminated by {sig}"])
    assert list(tmp_path.iterdir()) == [], "a partial or temporary file was left"


def test_an_ignored_sighup_stays_ignored(big, tmp_path):
    """``nohup slameval ...``: a signal the parent ignores is not taken over."""
    gt, est = big
    p = subprocess.Popen([str(SLAMEVAL), "ape", gt, est], env=_env(), text=True, stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE, preexec_fn=lambda: signal.signal(signal.SIGHUP, signal.SIG_IGN))
    assert wait_for(lambda: handles_signals(p.pid) or p.poll() is not None, 20)
    p.send_signal(signal.SIGHUP)
    assert ended(p) == (0, [])


def test_a_signal_swallowed_by_the_code_still_ends_the_command(synthetic):
    """Some code catches the KeyboardInterrupt and goes on (a reader that declines on any
    error, an import inside numpy that turns it into an ImportError): the command still ends
    with 130 and its one line, not with success."""
    script = textwrap.dedent(f"""
        import os, signal, sys, time
        from slameval.cli import info, main, startup
        startup.handle_signals()
        real = info.run

        def run(args):
            try:
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(1)
            except KeyboardInterrupt:
                pass  # swallowed
            return real(args)

        info.run = run
        sys.exit(main(["info", {synthetic("tum_estimate.txt")!r}]))
    """)
    r = subprocess.run([sys.executable, "-c", script], env=_env(), capture_output=True, text=True, timeout=TIMEOUT)
    assert (r.returncode, r.stderr.splitlines()) == (130, [INTERRUPTED])


def test_a_signal_raised_where_python_can_only_print_it_is_raised_again(synthetic):
    """The handler's KeyboardInterrupt raised in a ``__del__`` (or a weakref callback of the
    import system, as in ~1 of 150 Ctrl-C during the imports) is not printed as "Exception
    ignored" and lost: the signal comes again and ends the command where its code runs."""
    script = textwrap.dedent(f"""
        import os, signal, sys, time
        from slameval.cli import info, main, startup
        startup.handle_signals()

        class Finalized:
            def __del__(self):
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.5)  # the handler raises in here, where nothing can catch it

        def run(args):
            Finalized()
            time.sleep(120)  # the signal again: KeyboardInterrupt here
            print("not interrupted")
            return 0

        info.run = run
        sys.exit(main(["info", {synthetic("tum_estimate.txt")!r}]))
    """)
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, "-c", script], env=_env(), capture_output=True, text=True, timeout=TIMEOUT)
    assert (r.returncode, r.stderr.splitlines(), r.stdout) == (130, [INTERRUPTED], "")
    assert time.monotonic() - t0 < 60  # it did not sleep its 120 s (a bound with room for a loaded machine)


# --------------------------------------------------------------------------------------
# F15: a closed or full standard output


def _closed_stdout(*args: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run(["sh", "-c", 'exec "$0" "$@" >&-', str(SLAMEVAL), *args], env=_env(), cwd=cwd,
                          capture_output=True, text=True, timeout=TIMEOUT)


@pytest.mark.parametrize("command", ["ape", "rpe", "info", "bench", "history", "--version", "--help"])
def test_a_closed_stdout_is_exit_2_and_one_line(synthetic, tmp_path, command):
    gt, est = synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt")
    (tmp_path / "b.yaml").write_text(f"sequences: {{s: {gt}}}\nalgorithms: {{orb: {est}}}\nmetrics: [ape]\n")
    args = {"ape": ["ape", gt, est], "rpe": ["rpe", gt, est], "info": ["info", est],
            "bench": ["bench", "b.yaml", "-q", "--no-record"], "history": ["history", "--db", "h.db"],
            "--version": ["--version"], "--help": ["--help"]}[command]
    if command == "history":
        assert run("bench", "b.yaml", "-q", "--db", "h.db", cwd=tmp_path).returncode == 0
    r = _closed_stdout(*args, cwd=tmp_path)
    assert (r.returncode, r.stderr.splitlines()) == \
        (2, ["slameval: error: cannot write the output: the standard output is closed"])


def test_a_closed_stdout_is_fine_when_nothing_is_printed(synthetic, tmp_path):
    r = _closed_stdout("convert", synthetic("tum_estimate.txt"), str(tmp_path / "o.txt"), "-q")
    assert (r.returncode, r.stderr) == (0, "")
    assert (tmp_path / "o.txt").exists()


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="no /dev/full")
@pytest.mark.parametrize("unbuffered", ["1", ""])
def test_a_full_stdout_is_exit_2_and_one_line(synthetic, unbuffered):
    gt, est = synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt")
    env = {**_env(), "PYTHONUNBUFFERED": unbuffered}
    with open("/dev/full", "w") as full:
        r = subprocess.run([str(SLAMEVAL), "ape", gt, est], env=env, stdout=full, stderr=subprocess.PIPE,
                           text=True, timeout=TIMEOUT)
    assert (r.returncode, r.stderr.splitlines()) == \
        (2, ["slameval: error: cannot write the output: No space left on device"])


def test_a_pipe_closed_early_is_a_quiet_success(synthetic):
    """``slameval info ... | head -1`` on 160 kB of output: exit 0, nothing on stderr."""
    p = start("info", *[synthetic("tum_estimate.txt")] * 400, stdout=subprocess.PIPE)
    assert p.stdout is not None
    first = p.stdout.readline()
    p.stdout.close()
    assert first.startswith(synthetic("tum_estimate.txt"))
    assert ended(p) == (0, [])


# --------------------------------------------------------------------------------------
# F14: Dask addresses and timeouts


def _small_config(tmp_path, synthetic) -> Path:
    cfg = tmp_path / "b.yaml"
    cfg.write_text(f"sequences: {{s: {synthetic('tum_groundtruth.txt')}}}\n"
                   f"algorithms: {{orb: {synthetic('tum_estimate.txt')}}}\nmetrics: [ape]\n")
    return cfg


BAD_VALUES = [
    (["--scheduler", "local:0"], "--scheduler local:N takes a number of workers from 1 to"),
    (["--scheduler", "local:-1"], "--scheduler local:N takes a number of workers from 1 to"),
    (["--scheduler", "local:two"], "--scheduler local:N takes a number of workers from 1 to"),
    (["--scheduler", "garbage"], "--scheduler takes tcp://HOST:PORT"),
    (["--scheduler", "tcp://127.0.0.1:99999"], "--scheduler takes tcp://HOST:PORT"),
    (["--scheduler", "tcp://127.0.0.1:9", "--scheduler-timeout", "-1"], "--scheduler-timeout must be a finite number"),
    (["--scheduler", "tcp://127.0.0.1:9", "--scheduler-timeout", "nan"], "--scheduler-timeout must be a finite number"),
    (["--scheduler", "tcp://127.0.0.1:9", "--scheduler-timeout", "0"], "--scheduler-timeout must be a finite number"),
]


@pytest.mark.parametrize("flags, message", BAD_VALUES)
def test_bad_scheduler_values_are_exit_2_and_one_line(tmp_path, synthetic, flags, message):
    pytest.importorskip("distributed")
    r = run("bench", str(_small_config(tmp_path, synthetic)), "-q", "--no-record", *flags)
    assert r.returncode == 2 and len(r.stderr.splitlines()) == 1, r.stderr
    assert r.stderr.startswith(f"slameval: error: {message}")


@pytest.mark.parametrize("scheduler, timeout", [("local:0", 15.0), ("local:-1", 15.0), ("garbage", 15.0),
                                                ("tcp://127.0.0.1:9", -1.0), ("tcp://127.0.0.1:9", float("nan")),
                                                ("tcp://127.0.0.1:9", float("inf"))])
def test_the_runner_checks_scheduler_values_itself(tmp_path, synthetic, scheduler, timeout):
    """The library (runs.execute), not only the command line, refuses them before any work."""
    from slameval.runs import execute, load_config

    config = load_config(str(_small_config(tmp_path, synthetic)))
    with pytest.raises(SlamevalError, match="--scheduler"):
        execute(config, scheduler=scheduler, scheduler_timeout=timeout, progress=False)


class _Peer:
    """A TCP server on 127.0.0.1 that is not a Dask scheduler: ``http`` (a real HTTP server,
    which waits for a request line), ``http400`` (answers 400 to whatever it gets), ``silent``
    (accepts and never replies), ``garbage`` (sends random bytes), ``close`` (closes at once)."""

    def __init__(self, kind: str):
        self.kind = kind
        self.conns: list[socket.socket] = []
        self.contacted: float | None = None  # time.monotonic() of the first connection
        if kind == "http":
            peer = self

            class Quiet(http.server.BaseHTTPRequestHandler):
                def setup(self):
                    if peer.contacted is None:
                        peer.contacted = time.monotonic()
                    super().setup()

                def log_message(self, *args):
                    pass

            self.http = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Quiet)
            self.port = self.http.server_address[1]
            threading.Thread(target=self.http.serve_forever, daemon=True).start()
            return
        self.sock = socket.create_server(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self) -> None:
        while True:
            try:
                c, _ = self.sock.accept()
            except OSError:
                return
            if self.contacted is None:
                self.contacted = time.monotonic()
            self.conns.append(c)
            if self.kind == "http400":
                c.recv(1024)
                c.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\nConnection: close\r\n\r\n")
                c.close()
            elif self.kind == "garbage":
                c.sendall(os.urandom(200))
            elif self.kind == "close":
                c.close()

    def close(self) -> None:
        if self.kind == "http":
            self.http.shutdown()
            self.http.server_close()
            return
        self.sock.close()
        for c in self.conns:
            c.close()


# what the peer answered is what distributed's handshake made of it (a message length of
# exabytes for HTTP's first bytes): the answer itself is not shown
@pytest.mark.parametrize("kind, said", [("http", "it sent nothing within 2 s"),
                                        ("http400", "it answered what is not Dask's handshake (MemoryError: "),
                                        ("silent", "it sent nothing within 2 s"),
                                        ("garbage", "it answered what is not Dask's handshake ("),
                                        ("close", "it closed the connection")])
def test_a_peer_that_is_not_a_dask_scheduler_is_exit_2_within_the_timeout(tmp_path, synthetic, kind, said):
    pytest.importorskip("distributed")
    peer = _Peer(kind)
    try:
        address = f"tcp://127.0.0.1:{peer.port}"
        r = run("bench", str(_small_config(tmp_path, synthetic)), "-q", "--no-record", "--scheduler", address,
                "--scheduler-timeout", "2")
        ended = time.monotonic()
    finally:
        peer.close()
    assert r.returncode == 2 and r.stderr.splitlines() == [r.stderr.rstrip("\n")], r.stderr
    assert r.stderr.startswith(f"slameval: error: {address} is not a Dask scheduler: {said}")
    assert peer.contacted is not None
    # the timeout + 1 s from the first contact (the command's start, imports included, is not timed)
    assert ended - peer.contacted < 2 + PAST_TIMEOUT_S, f"{ended - peer.contacted:.1f} s"


def test_a_bare_host_port_reaches_a_real_scheduler(tmp_path, synthetic):
    """HOST:PORT without tcp:// passes the check, the probe and Dask's handshake."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp",
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        from slameval.runs import load_config, run_bench

        address = cluster.scheduler_address.removeprefix("tcp://")
        res = run_bench(load_config(str(_small_config(tmp_path, synthetic))), scheduler=address, progress=False)
    assert [o.status for o in res.outcomes] == ["ok"]
