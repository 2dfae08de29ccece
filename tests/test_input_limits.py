"""The inputs of issue 15 (points 2 and 3): huge values (F1, F2), a huge sparse file (F4), a
file that changes while it is read (F10), streams, FIFOs and the line locations of odd
spellings (F17, F3). Each finding as the audit reproduced it, through the command line."""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from slameval import SlamevalError, read_trajectory
from slameval.cli import main

EXE = str(Path(sys.executable).with_name("slameval"))
FIXTURES = Path(__file__).parent / "data"
EST = FIXTURES / "euroc_estimate.txt"  # a TUM file of 150 poses

# the audit's file: the quaternion of line 2 has components of 1e200 (|q|^2 overflows)
F1_TEXT = "1.0 0 0 0 0 0 0 1\n2.0 1 0 0 1e200 1e200 1e200 1e200\n3.0 2 0 0 0 0 0 1\n4.0 3 1 0 0 0 0 1\n"


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def run_exe(args, **kw):
    return subprocess.run([EXE, *map(str, args)], capture_output=True, timeout=120, **kw)


def strict_json(text: str):
    """json.loads that refuses NaN and Infinity (Python's accepts them)."""
    def refuse(name):
        raise AssertionError(f"{name} in the JSON output")

    return json.loads(text, parse_constant=refuse)


def finite_numbers(obj) -> list[float]:
    if isinstance(obj, dict):
        return [x for v in obj.values() for x in finite_numbers(v)]
    if isinstance(obj, list):
        return [x for v in obj for x in finite_numbers(v)]
    if isinstance(obj, float):
        assert math.isfinite(obj), obj
        return [obj]
    return []


def angle_deg(q_a, q_b) -> float:
    """The rotation angle between two quaternions (x y z w), from rotation matrices."""
    def matrix(q):
        s = np.asarray(q, float) / max(map(abs, q))  # scaled first: 1e200 squared overflows
        x, y, z, w = s / math.sqrt(float(s @ s))
        return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                         [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                         [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])

    c = (np.trace(matrix(q_a).T @ matrix(q_b)) - 1) / 2
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


# ------------------------------------------------------------------------- F1: huge quaternions


def test_f1_huge_quaternion_converts_to_its_rotation_not_zeros(tmp_path, capsys):
    (tmp_path / "q.txt").write_text(F1_TEXT)
    code, out, err = run(["convert", tmp_path / "q.txt", tmp_path / "out.tum"], capsys)
    assert code == 0
    assert "q.txt:2: 1 quaternion(s) not of unit norm (first: 2e+200); normalised" in err
    rows = np.loadtxt(tmp_path / "out.tum")
    assert rows[1, 4:].tolist() == [0.5, 0.5, 0.5, 0.5]  # 1e200 (1, 1, 1, 1) / 2e200
    assert np.abs(np.linalg.norm(rows[:, 4:], axis=1) - 1).max() < 1e-15


def test_f1_ape_rot_gives_the_true_angle_of_the_huge_quaternion(tmp_path, capsys):
    (tmp_path / "q.txt").write_text(F1_TEXT)
    # references: identity orientations, and ones turned about an oblique axis
    turned = [0.3, -0.5, 0.2, 0.7]
    for name, ref_q in [("identity.txt", [0, 0, 0, 1]), ("turned.txt", turned)]:
        rows = [f"{t:.1f} {p} {' '.join(map(str, ref_q))}" for t, p in
                [(1.0, "0 0 0"), (2.0, "1 0 0"), (3.0, "2 0 0"), (4.0, "3 1 0")]]
        (tmp_path / name).write_text("\n".join(rows) + "\n")
        code, out, err = run(["ape", tmp_path / name, tmp_path / "q.txt", "--relation", "rot", "--json"], capsys)
        assert code == 0, err
        stats = strict_json(out)["stats"]
        errors = [angle_deg(ref_q, q) for q in ([0, 0, 0, 1], [1e200] * 4, [0, 0, 0, 1], [0, 0, 0, 1])]
        assert errors[1] > 100  # the audit's run read 0 deg for that pose
        assert stats["max"] == pytest.approx(max(errors), abs=1e-9)
        assert stats["rmse"] == pytest.approx(math.sqrt(sum(e * e for e in errors) / 4), abs=1e-9)


def test_f1_quaternion_beyond_float64_is_refused_with_its_line(tmp_path, capsys):
    (tmp_path / "q.txt").write_text("1 0 0 0 0 0 0 1\n2 0 0 0 1.5e308 1.5e308 0 0\n")
    for argv in (["convert", tmp_path / "q.txt", tmp_path / "out.tum"], ["info", "--json", tmp_path / "q.txt"]):
        code, out, err = run(argv, capsys)
        assert code == 2 and "q.txt:2: quaternion" in err and "beyond float64" in err, err
    assert not (tmp_path / "out.tum").exists()


def test_f1_tiny_and_huge_quaternions_normalise_like_their_scaled_selves():
    from slameval.core.rotations import quat_norm, quat_normalize

    rng = np.random.default_rng(3)
    unit = quat_normalize(rng.normal(size=(200, 4)))
    for scale in (1e-300, 1e-160, 1e155, 1e200, 1e300):
        got = quat_normalize(unit * scale)
        assert np.isfinite(got).all() and np.abs(got - unit).max() < 1e-15
        assert np.allclose(quat_norm(unit * scale) / scale, 1.0, rtol=1e-15, atol=0)
    q = rng.normal(size=(1000, 4))
    assert (quat_normalize(q) == q / np.linalg.norm(q, axis=1, keepdims=True)).all()  # bits kept
    assert (quat_norm(q) == np.linalg.norm(q, axis=1)).all()


# ------------------------------------------------------------------------- F2: info on huge values


def test_f2_info_on_a_huge_position_refuses_it_with_its_line(tmp_path, capsys):
    (tmp_path / "p.txt").write_text("1.0 0 0 0 0 0 0 1\n2.0 1e300 0 0 0 0 0 1\n3.0 2 0 0 0 0 0 1\n")
    for argv in (["info", tmp_path / "p.txt"], ["info", "--json", tmp_path / "p.txt"]):
        code, out, err = run(argv, capsys)
        assert code == 2 and "p.txt:2: position [1e+300, 0.0, 0.0] is beyond 1e+10 m" in err, err
        assert not re.search(r"\binf\b", out)


def test_f2_info_on_the_huge_quaternion_gives_finite_numbers(tmp_path, capsys):
    (tmp_path / "q.txt").write_text(F1_TEXT)
    code, out, err = run(["info", "--json", tmp_path / "q.txt"], capsys)
    assert code == 0, err
    info = strict_json(out)["trajectories"][0]["info"]
    finite_numbers(info)
    nq = info["checks"]["non_unit_quaternions"]
    assert nq["count"] == 1 and nq["first_index"] == 1 and nq["max_norm_error"] == pytest.approx(2e200)
    assert info["path_length_m"] == pytest.approx(2 + math.sqrt(2))
    code, out, err = run(["info", tmp_path / "q.txt"], capsys)
    assert code == 0 and not re.search(r"\binf\b", out) and "largest error 2e+200" in out


def test_f2_info_on_stamps_beyond_int64_differences_refuses_them(tmp_path, capsys):
    (tmp_path / "s.txt").write_text("-9000000000.0 0 0 0 0 0 0 1\n9000000000.0 1 0 0 0 0 0 1\n")
    for argv in (["info", "--json", tmp_path / "s.txt"], ["convert", tmp_path / "s.txt", tmp_path / "o.tum"]):
        code, out, err = run(argv, capsys)
        assert code == 2 and "s.txt:2: timestamps span 1.8e+10 s" in err, err


# ------------------------------------------------------------------------- F4: a huge sparse file

_MEASURE = r"""
import json, resource, sys
import pyarrow.csv  # imported before the measure, as a warm command has it
from slameval.cli import main

def rchar():
    with open("/proc/self/io") as f:
        return int(next(line for line in f if line.startswith("rchar")).split()[1])

main(["info", "-q", sys.argv[1]])  # every module the command needs, imported
before = rchar()
code = main(sys.argv[2:])
read = rchar() - before
print(json.dumps({"code": code, "read": read, "maxrss_kb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}))
"""


def _measured(argv):
    if not os.path.exists("/proc/self/io"):
        pytest.skip("no /proc/self/io to count the bytes read")
    r = subprocess.run([sys.executable, "-c", _MEASURE, str(EST), *map(str, argv)], capture_output=True, text=True,
                       timeout=120)
    return json.loads(r.stdout.strip().splitlines()[-1]), r.stderr


@pytest.mark.parametrize("fmt", [None, "tum"], ids=["detected", "given"])
def test_f4_sparse_2gb_file_is_refused_reading_at_most_a_head(tmp_path, fmt):
    path = tmp_path / "sparse.txt"
    with open(path, "wb") as f:
        f.truncate(2 << 30)  # 2 GiB of zeros that take no disk
    got, err = _measured(["info", *(["--format", fmt] if fmt else []), path])
    assert got["code"] == 2 and "sparse.txt: binary data, not a text trajectory file" in err, err
    assert got["read"] < 4 << 20, f"read {got['read']} bytes of a 2 GiB file"  # the head: 64 KiB each look
    assert got["maxrss_kb"] < 400_000, got  # the audit's run: 4.3 GB


def test_f4_no_line_end_in_the_first_mib_is_refused_at_once(tmp_path, capsys):
    path = tmp_path / "long.txt"
    path.write_bytes(b"1 " * (3 << 20))  # 6 MiB, no line end
    got, err = _measured(["info", path])
    assert got["code"] == 2 and "long.txt: no complete data line in the first 1 MiB" in err, err
    assert got["read"] < 3 << 20, got


def test_the_head_is_read_only_up_to_its_limit(tmp_path, monkeypatch):
    import slameval.formats.text.scan as scan

    path = tmp_path / "comments.txt"
    path.write_text("# comment\n" * 300_000 + "1 0 0 0 0 0 0 1\n")  # the data starts after 3 MB
    reads = []
    real_open = open

    class Counting:
        def __init__(self, f):
            self.f = f

        def read(self, n=-1):
            data = self.f.read(n)
            reads.append(len(data))
            return data

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.f.close()

    monkeypatch.setattr(scan, "open", lambda p, mode="r": Counting(real_open(p, mode)), raising=False)
    with pytest.raises(SlamevalError, match="no complete data line in the first 1 MiB"):
        scan.read_bytes(str(path), head_only=True)
    assert sum(reads) <= scan.HEAD_BYTES + 1
    # the readers themselves read all of it when the format is given
    monkeypatch.undo()
    assert len(read_trajectory(str(path), "tum")) == 1


# ------------------------------------------------------------------------- F10: changed while read


def _big_tum(path: Path, n: int = 120_000) -> Path:
    rng = np.random.default_rng(5)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    rows = np.hstack([(1.7e9 + np.arange(n) * 0.01)[:, None], rng.normal(size=(n, 3)), q])
    np.savetxt(path, rows, fmt=["%.6f"] + ["%.9f"] * 7)
    os.utime(path, (1e9, 1e9))  # long unchanged: the old reader mapped such a file
    return path


_SHRINK = r"""
import os, sys
import slameval.formats.text.arrow as ta
from slameval.cli import main

path = sys.argv[1]
ta.PIECE_BYTES = 1 << 20
real = ta._Read


class Shrinking(real):
    # the file is cut to half its size once the first piece has been read
    def __init__(self, f, start, size):
        super().__init__(f, start, size)
        pieces = self.pieces

        def cut():
            for i, piece in enumerate(pieces):
                if i == 0:
                    os.truncate(path, size // 2)
                yield piece

        self.pieces = cut()


ta._Read = Shrinking
sys.exit(main(["info", path]))
"""


def test_f10_file_shortened_while_read_is_exit_2_not_a_signal(tmp_path):
    path = _big_tum(tmp_path / "big.txt")
    assert path.stat().st_size > 4 << 20  # the pyarrow reader's size
    r = subprocess.run([sys.executable, "-c", _SHRINK, str(path)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, (r.returncode, r.stderr)  # -7 was SIGBUS
    assert r.stderr.strip() == f"slameval: error: {path}: changed while reading (is it still being written?); " \
                               "read it again once it is complete"


def test_f10_the_large_file_reader_never_maps_the_file(tmp_path, monkeypatch):
    import mmap

    import slameval.formats.text as tx

    path = _big_tum(tmp_path / "big.txt", 80_000)
    maps = []
    real_mmap = mmap.mmap
    monkeypatch.setattr(mmap, "mmap", lambda fileno, *a, **kw: maps.append(fileno) or real_mmap(fileno, *a, **kw))
    monkeypatch.setattr(tx, "read_fast", lambda *a: pytest.fail("declined by pyarrow"))
    traj = read_trajectory(str(path), "tum")
    assert len(traj) == 80_000 and set(maps) <= {-1}  # no file mapped (anonymous memory would be)


@pytest.mark.parametrize("reader", ["read_fast", "read_table_loadtxt"])
def test_f10_file_growing_while_read_by_the_numpy_readers(tmp_path, monkeypatch, reader):
    import slameval.formats.text as tx

    path = tmp_path / "small.txt"
    path.write_text("".join(f"{i}.0 {i} 0 0 0 0 0 1\n" for i in range(1, 100)))
    real = getattr(tx, reader)

    def appending(p, *a):
        with open(p, "a") as f:
            f.write("100.0 100 0 0 0 0 0 1\n")  # a running estimator writes on
        return real(p, *a)

    if reader == "read_table_loadtxt":
        monkeypatch.setattr(tx, "read_fast", lambda *a: None)
    monkeypatch.setattr(tx, reader, appending)
    with pytest.raises(SlamevalError, match=r"small.txt: changed while reading"):
        read_trajectory(str(path), "tum")
    monkeypatch.undo()
    assert len(read_trajectory(str(path), "tum")) == 100  # once complete it reads


def test_f10_mcap_is_read_by_offset_and_a_shortened_one_is_refused(tmp_path, monkeypatch):
    pytest.importorskip("rosbags")
    import mmap
    import shutil

    from slameval.formats.mcap_index import ByOffset

    path = tmp_path / "poses.mcap"
    shutil.copy(FIXTURES / "poses.mcap", path)
    maps = []
    real_mmap = mmap.mmap
    monkeypatch.setattr(mmap, "mmap", lambda fileno, *a, **kw: maps.append(fileno) or real_mmap(fileno, *a, **kw))
    whole = read_trajectory(str(path), "mcap", topic="/odom")
    assert len(whole) == 49 and [m for m in maps if m != -1] == []  # the file is never mapped
    real_get = ByOffset.__getitem__
    reads = []

    def shortening(self, key):
        reads.append(key)
        if len(reads) == 3:  # the footer and the summary read, then the file loses its second half
            os.truncate(path, self.size // 2)
        return real_get(self, key)

    monkeypatch.setattr(ByOffset, "__getitem__", shortening)
    with pytest.raises(SlamevalError, match=r"poses.mcap: changed while reading"):
        read_trajectory(str(path), "mcap", topic="/odom")


# ------------------------------------------------------------------------- F17 and F3: streams


def _ape_json(args, **kw):
    r = run_exe(["ape", *args, "--json"], **kw)
    assert r.returncode == 0, r.stderr
    return strict_json(r.stdout)


def test_f17_stdin_as_dev_stdin_and_dash(tmp_path):
    data = EST.read_bytes()
    for name in ("/dev/stdin", "-"):
        r = run_exe(["info", "--json", name], input=data)
        assert r.returncode == 0, r.stderr
        info = strict_json(r.stdout)["trajectories"][0]["info"]
        assert info["n_poses"] == 150 and strict_json(r.stdout)["format"] == "tum"
    # an estimate from a pipe gives the numbers the file gives
    ref = FIXTURES / "euroc_groundtruth.csv"
    from_file = _ape_json([ref, EST])
    from_pipe = _ape_json([ref, "-"], input=data)
    assert from_pipe["stats"] == from_file["stats"]


def test_f17_stdin_with_the_format_given_and_binary_refused():
    r = run_exe(["info", "--format", "tum", "-"], input=EST.read_bytes())
    assert r.returncode == 0 and b"150 poses" in r.stdout, r.stderr
    r = run_exe(["info", "-"], input=bytes(range(256)) * 1000)
    assert r.returncode == 2 and r.stderr.strip() == b"slameval: error: -: binary data, not a text trajectory " \
                                                     b"file (wrong file or format?)"
    r = run_exe(["info", "-"], input=b"")
    assert r.returncode == 2 and b"-: no data rows" in r.stderr


def test_f17_process_substitution(tmp_path):
    bash = "/bin/bash"
    if not os.path.exists(bash):
        pytest.skip("no bash for <(...)")
    r = subprocess.run([bash, "-c", f'"{EXE}" info --json <(cat "{EST}")'], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    assert strict_json(r.stdout)["trajectories"][0]["info"]["n_poses"] == 150


def _feed(fifo: Path, data: bytes) -> threading.Thread:
    def feed():
        with open(fifo, "wb") as f:  # waits until the reader opens it
            f.write(data)

    os.mkfifo(fifo)
    writer = threading.Thread(target=feed, daemon=True)
    writer.start()
    return writer


def _in_thread(job, timeout=60):
    """job() on a daemon thread: a reader that opened the FIFO a second time would wait for a
    writer for ever (as the old readers did), and fails the test instead."""
    got = []
    t = threading.Thread(target=lambda: got.append(job()), daemon=True)
    t.start()
    t.join(timeout)
    assert not t.is_alive(), "the reader waits on the FIFO: it opened it more than once"
    return got[0]


def test_f3_fifo_fed_by_a_thread(tmp_path, capsys):
    writer = _feed(tmp_path / "est.fifo", EST.read_bytes())
    traj = _in_thread(lambda: read_trajectory(str(tmp_path / "est.fifo")))  # detected from the head, then read
    writer.join(timeout=60)
    ref = read_trajectory(str(EST))
    assert np.array_equal(traj.positions, ref.positions) and np.array_equal(traj.stamps_ns, ref.stamps_ns)
    assert np.array_equal(traj.orientations_xyzw, ref.orientations_xyzw)
    # and through the command line, whose messages name the FIFO (a stream is read once per
    # process, its path then standing for what it gave: so another FIFO)
    writer = _feed(tmp_path / "est2.fifo", EST.read_bytes())
    code, out, err = _in_thread(lambda: run(["info", tmp_path / "est2.fifo"], capsys))
    writer.join(timeout=60)
    assert code == 0 and f"{tmp_path / 'est2.fifo'} (TUM): 150 poses" in out, err


def test_f17_underscore_token_is_an_error_with_its_line(tmp_path, capsys):
    (tmp_path / "u.txt").write_text("1.0 0 0 0 0 0 0 1\n2.0 1_0 0 0 0 0 0 1\n3.0 2 0 0 0 0 0 1\n")
    code, out, err = run(["info", tmp_path / "u.txt"], capsys)
    assert code == 2 and "u.txt:2: column 2: '1_0' is not a number" in err, err
    # also where a line of them looks like column names (no token is a number)
    (tmp_path / "v.txt").write_text("1_0 1_0 1_0 1_0 1_0 1_0 1_0 1_0\n" * 3)
    with pytest.raises(SlamevalError, match=r"v.txt:2: column 1: '1_0' is not a number"):
        read_trajectory(str(tmp_path / "v.txt"), "tum")


def test_f17_euroc_trailing_commas_are_errors_with_their_line(tmp_path, capsys):
    head = "#timestamp [ns],p_x,p_y,p_z,q_w,q_x,q_y,q_z\n"
    ok = "1403636579758555392,1,2,3,1,0,0,0\n"
    for body, line, what in [
        (ok + "1403636579768555392,1,2,3,1,0,0,0,\n", 3, "column 9 is empty (a comma at the end of the line)"),
        ("1403636579758555392,1,2,3,1,0,0,0,\n" + ok, 2, "column 9 is empty (a comma at the end of the line)"),
        (ok + "1403636579768555392,1,2,,1,0,0,0\n", 3, "column 4 is empty (two commas in a row)"),
        (ok + "  \n1403636579768555392,1,2,3,1,0,0,0\n", 3, "blanks alone on a line"),
    ]:
        (tmp_path / "e.csv").write_text(head + body)
        code, out, err = run(["info", tmp_path / "e.csv"], capsys)
        assert code == 2 and f"e.csv:{line}: {what}" in err, (body, err)


@pytest.mark.parametrize("comment", ["# a leading comment\r", "", "# c\r\r"], ids=["comment", "none", "blank"])
def test_f17_lone_cr_ends_a_line(tmp_path, capsys, comment):
    rows = EST.read_text().splitlines()
    (tmp_path / "lf.txt").write_text(comment.replace("\r", "\n") + "\n".join(rows) + "\n")
    (tmp_path / "cr.txt").write_bytes((comment + "\r".join(rows) + "\r").encode())
    lf, cr = read_trajectory(str(tmp_path / "lf.txt")), read_trajectory(str(tmp_path / "cr.txt"))
    assert len(cr) == 150
    assert np.array_equal(lf.positions, cr.positions) and np.array_equal(lf.stamps_ns, cr.stamps_ns)
    # and its errors name the line that lone CRs count
    bad = rows[:]
    bad[9] = bad[9].replace(" ", " x", 1)
    (tmp_path / "bad.txt").write_bytes((comment + "\r".join(bad) + "\r").encode())
    code, out, err = run(["info", tmp_path / "bad.txt"], capsys)
    assert code == 2 and f"bad.txt:{10 + comment.count(chr(13))}: column 2" in err, err
