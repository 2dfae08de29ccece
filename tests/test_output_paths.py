"""One output-path policy for every writer (slameval.formats.output_paths): an output never replaces an
input or another output; a regular file is replaced atomically (through a symlink, its target);
a FIFO, a device or ``-`` is written as a stream; a missing folder is named; no temporary file
outlives an interrupted or killed write."""

from __future__ import annotations

import os
import shutil
import signal
import stat
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from slameval.cli import main
from slameval.core.errors import SlamevalError
from slameval.formats import output_paths as write
from slameval.process_state import STATE

DEVNULL = os.devnull


@pytest.fixture
def files(tmp_path, synthetic):
    """Copies of the fixtures in tmp_path: gt.txt, est.txt, est2.txt (TUM), kgt.txt, kest.txt,
    times.txt (KITTI)."""
    for name, src in (("gt.txt", "tum_groundtruth.txt"), ("est.txt", "tum_estimate.txt"),
                      ("est2.txt", "tum_estimate_drift.txt"), ("kgt.txt", "kitti_groundtruth.txt"),
                      ("kest.txt", "kitti_estimate.txt"), ("times.txt", "kitti_times.txt")):
        shutil.copyfile(synthetic(src), tmp_path / name)
    return tmp_path


def cli(argv, capsys, cwd=None):
    old = os.getcwd()
    if cwd is not None:
        os.chdir(cwd)
    try:
        code = main([str(a) for a in argv])
    finally:
        os.chdir(old)
    out, err = capsys.readouterr()
    return code, out, err


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file() and not p.is_symlink()}


def one_error(argv, capsys, cwd=None) -> str:
    code, out, err = cli(argv, capsys, cwd)
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith("slameval: error: "), err
    assert out == ""
    return lines[0][len("slameval: error: "):]


def temps(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith(".slameval-"))


# --------------------------------------------------------------------------- an output is never an input


@pytest.mark.parametrize("argv, message", [
    (["ape", "gt.txt", "est.txt", "--save-errors", "est.txt"],
     "est.txt: --save-errors is the input EST; an output never replaces an input"),
    (["ape", "gt.txt", "est.txt", "--report", "gt.txt"],
     "gt.txt: --report is the input REF; an output never replaces an input"),
    (["convert", "est.txt", "est.txt"], "est.txt: OUT is the input IN; an output never replaces an input"),
    (["convert", "est.txt", "out.tum", "--to", "kitti", "--save-times", "est.txt"],
     "est.txt: --save-times is the input IN; an output never replaces an input"),
    (["rpe", "gt.txt", "est.txt", "est2.txt", "--plot", "est2.txt.png", "--report", "est2.txt"],
     "est2.txt: --report is the input EST; an output never replaces an input"),
    (["rel", "gt.txt", "est.txt", "--report", "est.txt"],
     "est.txt: --report is the input EST; an output never replaces an input"),
    (["kitti", "kgt.txt", "kest.txt", "--save-errors", "kgt.txt"],
     "kgt.txt: --save-errors is the input REF; an output never replaces an input"),
    (["kitti", "kgt.txt", "kest.txt", "--ref-times", "times.txt", "--est-times", "times.txt", "--report", "times.txt"],
     "times.txt: --report is the input --ref-times; an output never replaces an input"),
    (["convert", "kest.txt", "out.tum", "--times", "times.txt", "--save-times", "times.txt", "--to", "kitti"],
     "times.txt: --save-times is the input --times; an output never replaces an input"),
    (["convert", "est.txt", "left.txt", "--transform-left", "left.txt"],
     "left.txt: OUT is the input --transform-left; an output never replaces an input"),
])
def test_an_output_equal_to_an_input_is_refused_before_anything_is_read(files, capsys, argv, message):
    (files / "left.txt").write_text("1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n")
    before = snapshot(files)
    assert one_error(argv, capsys, cwd=files) == message
    assert snapshot(files) == before, "every input byte-identical, no output written"
    assert temps(files) == []


def test_an_output_reaching_an_input_through_a_symlink_or_hard_link_is_refused(files, capsys):
    os.symlink("est.txt", files / "link.csv")
    os.link(files / "gt.txt", files / "hard.txt")
    os.mkdir(files / "sub")
    os.symlink("..", files / "sub" / "up")  # a folder link on the way
    before = snapshot(files)
    assert one_error(["ape", "gt.txt", "est.txt", "--save-errors", "link.csv"], capsys, files) == (
        "link.csv: --save-errors is the input EST (est.txt, the same file); an output never replaces an input")
    assert one_error(["convert", "gt.txt", "hard.txt"], capsys, files) == (
        "hard.txt: OUT is the input IN (gt.txt, the same file); an output never replaces an input")
    assert one_error(["ape", "gt.txt", "est.txt", "--report", "sub/up/est.txt"], capsys, files) == (
        "sub/up/est.txt: --report is the input EST (est.txt, the same file); an output never replaces an input")
    assert snapshot(files) == before
    assert os.path.islink(files / "link.csv")


def test_an_output_in_an_input_folder_is_refused(tmp_path, capsys):
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    with pytest.raises(SlamevalError) as e:
        write.check_paths([("IN", str(bag))], [("OUT", str(bag / "metadata.yaml"))])
    assert str(e.value) == (f"{bag / 'metadata.yaml'}: OUT is a file of the input folder IN ({bag}); "
                            "an output never replaces an input")
    assert write.check_paths([("IN", str(bag))], [("OUT", str(tmp_path / "out.tum"))]) is False
    with pytest.raises(SlamevalError, match=r"OUT is a folder; give a file name"):
        write.check_paths([("IN", str(bag))], [("OUT", str(bag))])


# --------------------------------------------------------------------------- two outputs on one file


@pytest.mark.parametrize("argv, message", [
    (["ape", "gt.txt", "est.txt", "--save-errors", "x.csv", "--report", "x.csv"],
     "x.csv: --save-errors and --report write the same file; give each its own path"),
    (["ape", "gt.txt", "est.txt", "--save-errors", "x.csv", "--report", "./x.csv"],
     "./x.csv: --save-errors and --report write the same file; give each its own path"),
    (["ape", "gt.txt", "est.txt", "est2.txt", "--save-errors", "e.csv", "--report", "e_2_est2.csv"],
     "e_2_est2.csv: --save-errors and --report write the same file; give each its own path"),
    (["convert", "kest.txt", "o.kitti", "--times", "times.txt", "--save-times", "o.kitti"],
     "o.kitti: OUT and --save-times write the same file; give each its own path"),
    (["ape", "gt.txt", "est.txt", "--save-errors", "-", "--json"],
     "-: --save-errors and --json both write to the standard output; give one of them a file name"),
    (["convert", "est.txt", "-", "--json"],
     "-: OUT and --json both write to the standard output; give one of them a file name"),
    (["ape", "gt.txt", "est.txt", "--save-errors", "/dev/stdout", "--report", "-"],
     "-: --save-errors and --report both write to the standard output; give one of them a file name"),
    (["demo", "d", "--report", "d/estimate.txt"],
     "d/estimate.txt: DIR and --report write the same file; give each its own path"),
])
def test_two_outputs_on_one_file_are_refused(files, capsys, argv, message):
    before = snapshot(files)
    assert one_error(argv, capsys, cwd=files) == message
    assert snapshot(files) == before
    assert not (files / "d").exists(), "demo made no folder"


def test_two_outputs_through_a_symlink_are_refused(files, capsys):
    os.symlink("x.csv", files / "alias.csv")  # dangling: x.csv does not exist yet
    assert one_error(["ape", "gt.txt", "est.txt", "--save-errors", "x.csv", "--report", "alias.csv"], capsys,
                     files) == "alias.csv: --save-errors and --report write the same file; give each its own path"
    assert not (files / "x.csv").exists()


def test_devices_may_take_several_outputs(files, capsys):
    code, out, err = cli(["ape", "gt.txt", "est.txt", "--save-errors", DEVNULL, "--report", DEVNULL, "-q"],
                         capsys, files)
    assert code == 0, err
    assert out.startswith("APE translation") and err == ""
    assert stat.S_ISCHR(os.stat(DEVNULL).st_mode)


# --------------------------------------------------------------------------- regular files and symlinks


def test_a_symlink_output_keeps_the_link_and_replaces_its_target(files, capsys):
    code, _, err = cli(["ape", "gt.txt", "est.txt", "--save-errors", "direct.csv"], capsys, files)
    assert code == 0, err
    expected = (files / "direct.csv").read_bytes()
    (files / "store").mkdir()
    (files / "store" / "target.csv").write_text("old\n")
    os.symlink("store/target.csv", files / "link.csv")
    os.symlink("store/new.csv", files / "dangling.csv")
    for name in ("link.csv", "dangling.csv"):
        code, _, err = cli(["ape", "gt.txt", "est.txt", "--save-errors", name], capsys, files)
        assert code == 0, err
        assert os.path.islink(files / name), "the link is kept"
    assert os.readlink(files / "link.csv") == "store/target.csv"
    assert (files / "store" / "target.csv").read_bytes() == expected
    assert (files / "store" / "new.csv").read_bytes() == expected
    assert not (files / "store" / "target.csv").is_symlink()
    assert temps(files) == [] and temps(files / "store") == []


def test_a_regular_file_is_replaced_keeping_its_permissions(tmp_path):
    p = tmp_path / "out.txt"
    p.write_text("old")
    os.chmod(p, 0o640)
    inode = os.stat(p).st_ino
    write.atomic_write(str(p), "new\n")
    assert p.read_text() == "new\n"
    assert stat.S_IMODE(os.stat(p).st_mode) == 0o640
    assert os.stat(p).st_ino != inode, "replaced (renamed over), not rewritten in place"
    umask = os.umask(0o022)
    try:
        write.atomic_write(str(tmp_path / "fresh.txt"), b"\x00\x01")
    finally:
        os.umask(umask)
    assert (tmp_path / "fresh.txt").read_bytes() == b"\x00\x01"
    assert stat.S_IMODE(os.stat(tmp_path / "fresh.txt").st_mode) == 0o644
    assert temps(tmp_path) == []


@pytest.mark.parametrize("anonymous", [True, False], ids=["O_TMPFILE", "named-temp"])
def test_both_ways_of_replacing_give_the_same_file(tmp_path, monkeypatch, anonymous):
    monkeypatch.setattr(STATE.temporary, "anonymous", anonymous and STATE.temporary.anonymous)
    p = tmp_path / "x.txt"
    write.atomic_write(str(p), "one\n")
    write.atomic_write(str(p), "two\n" * 100_000)
    assert p.read_text() == "two\n" * 100_000
    assert temps(tmp_path) == []


# --------------------------------------------------------------------------- streams


def _read_in_thread(path: Path):
    got: dict[str, bytes] = {}

    def read():
        with open(path, "rb") as f:
            got["data"] = f.read()

    t = threading.Thread(target=read, daemon=True)
    t.start()
    return t, got


def test_a_fifo_output_is_streamed_and_stays_a_fifo(files, capsys):
    code, _, err = cli(["convert", "est.txt", "plain.tum", "-q"], capsys, files)
    assert code == 0, err
    fifo = files / "pipe.tum"
    os.mkfifo(fifo)
    reader, got = _read_in_thread(fifo)
    code, out, err = cli(["convert", "est.txt", "pipe.tum"], capsys, files)
    reader.join(30)
    assert code == 0, err
    assert not reader.is_alive()
    assert got["data"] == (files / "plain.tum").read_bytes()
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode), "still a FIFO"
    assert out == "wrote pipe.tum: 200 poses as tum\n"
    code, _, err = cli(["ape", "gt.txt", "est.txt", "--save-errors", "plain.csv"], capsys, files)
    assert code == 0, err
    reader, got = _read_in_thread(fifo)
    code, _, err = cli(["ape", "gt.txt", "est.txt", "--save-errors", "pipe.tum"], capsys, files)
    reader.join(30)
    assert code == 0, err
    assert got["data"] == (files / "plain.csv").read_bytes()
    assert got["data"].startswith(b"stamp_s,ape_trans_m\n") and got["data"].count(b"\n") == 191  # 190 pairs
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert temps(files) == []


def test_a_stream_cannot_take_one_file_per_estimate(files, capsys):
    os.mkfifo(files / "pipe.csv")
    for target in ("pipe.csv", "-", DEVNULL):
        assert one_error(["ape", "gt.txt", "est.txt", "est2.txt", "--save-errors", target], capsys, files) == (
            f"{target}: --save-errors writes one file per estimate (2 estimates); give a file name, not a stream")


def test_dev_null_works(files, capsys):
    for argv in (["convert", "est.txt", DEVNULL], ["convert", "est.txt", DEVNULL, "--to", "kitti", "--save-times",
                                                    DEVNULL], ["ape", "gt.txt", "est.txt", "--save-errors", DEVNULL]):
        before = snapshot(files)
        code, _, err = cli(argv, capsys, files)
        assert code == 0, err
        assert snapshot(files) == before
    assert stat.S_ISCHR(os.stat(DEVNULL).st_mode)


@pytest.mark.skipif(os.geteuid() != 0, reason="making device nodes needs root")
def test_a_device_is_written_never_replaced(tmp_path, files, capsys):
    full = tmp_path / "full"
    os.mknod(full, 0o666 | stat.S_IFCHR, os.makedev(1, 7))  # a private /dev/full
    assert one_error(["convert", "est.txt", str(full)], capsys, files) == (
        f"{full}: cannot write: No space left on device")
    assert stat.S_ISCHR(os.lstat(full).st_mode), "the device node stays"
    assert temps(tmp_path) == []


def test_dash_writes_to_stdout(files, capsys):
    code, _, err = cli(["convert", "est.txt", "plain.tum", "-q"], capsys, files)
    assert code == 0, err
    code, out, err = cli(["convert", "est.txt", "-"], capsys, files)
    assert code == 0, err
    assert out.encode() == (files / "plain.tum").read_bytes()
    assert err == "wrote the standard output: 200 poses as tum\n", "the summary goes to stderr"
    code, _, err = cli(["ape", "gt.txt", "est.txt", "--save-errors", "plain.csv"], capsys, files)
    assert code == 0, err
    for target in ("-", "/dev/stdout"):
        code, out, err = cli(["ape", "gt.txt", "est.txt", "--save-errors", target], capsys, files)
        assert code == 0, err
        assert out.encode() == (files / "plain.csv").read_bytes()
        assert err.startswith("APE translation"), "the table goes to stderr"
    assert not (files / "-").exists()


def test_dash_is_refused_where_a_file_is_needed(files, capsys):
    assert one_error(["ape", "gt.txt", "est.txt", "--plot", "-"], capsys, files) == (
        "-: --plot cannot write to the standard output; give a file name")
    with pytest.raises(SlamevalError, match=r"^-: --db cannot write to the standard output"):
        write.check_paths([], [("--db", "-")])


# --------------------------------------------------------------------------- folders


@pytest.mark.parametrize("argv, flag, name", [
    (["ape", "gt.txt", "est.txt", "--save-errors", "nodir/x.csv"], "--save-errors", "nodir/x.csv"),
    (["rpe", "gt.txt", "est.txt", "--plot", "nodir/x.png"], "--plot", "nodir/x.png"),
    (["rel", "gt.txt", "est.txt", "--report", "nodir/x.html"], "--report", "nodir/x.html"),
    (["kitti", "kgt.txt", "kest.txt", "--save-errors", "nodir/x.csv"], "--save-errors", "nodir/x.csv"),
    (["convert", "est.txt", "nodir/o.tum"], "OUT", "nodir/o.tum"),
    (["convert", "est.txt", "o.kitti", "--save-times", "nodir/t.txt"], "--save-times", "nodir/t.txt"),
    (["demo", "d", "--report", "nodir/r.html"], "--report", "nodir/r.html"),
])
def test_a_missing_folder_is_named(files, capsys, argv, flag, name):
    before = snapshot(files)
    assert one_error(argv, capsys, files) == f"nodir: the folder does not exist ({flag} {name})"
    assert snapshot(files) == before
    assert not (files / "d").exists() and not (files / "o.kitti").exists()


def test_demo_makes_its_folder_and_may_put_the_report_in_it(files, capsys):
    code, out, err = cli(["demo", "new/d", "--poses", "50", "--report", "new/d/r.html", "-q"], capsys, files)
    assert code == 0, err
    assert sorted(os.listdir(files / "new" / "d")) == ["estimate.txt", "groundtruth.txt", "r.html"]
    assert "wrote the report new/d/r.html" in out


def test_a_folder_given_as_an_output_is_refused(files, capsys):
    (files / "sub").mkdir()
    assert one_error(["convert", "est.txt", "sub"], capsys, files) == "sub: OUT is a folder; give a file name"
    assert one_error(["ape", "gt.txt", "est.txt", "--report", "sub"], capsys, files) == (
        "sub: --report is a folder; give a file name")


def unprivileged() -> list[str]:
    """The command prefix that runs a process without the power to write everywhere: none for
    an ordinary user; for root, setpriv dropping the capabilities that override permissions."""
    if os.geteuid() != 0:
        return []
    if shutil.which("setpriv") is None:
        pytest.skip("root without setpriv: every folder is writable")
    return ["setpriv", "--inh-caps=-all", "--bounding-set=-dac_override,-dac_read_search", "--"]


def test_an_unwritable_folder_is_named_and_dev_null_needs_none(files):
    ro = files / "ro"
    ro.mkdir()
    os.chmod(ro, 0o555)
    code = "import sys; from slameval.cli import main; sys.exit(main())"
    try:
        for out, status, err in (("ro/o.tum", 2, "slameval: error: ro: the folder is not writable (OUT ro/o.tum)\n"),
                                 (DEVNULL, 0, ""), ("ro/../o.tum", 0, "")):
            p = subprocess.run([*unprivileged(), sys.executable, "-c", code, "convert", "est.txt", out, "-q"],
                               capture_output=True, text=True, timeout=60, cwd=files)
            assert (p.returncode, p.stderr) == (status, err)
        assert os.listdir(ro) == []
    finally:
        os.chmod(ro, 0o755)


# --------------------------------------------------------------------------- temporary files


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_a_leftover_temp_of_a_dead_process_is_removed_by_the_next_write(tmp_path):
    dead = tmp_path / f".slameval-{_dead_pid()}-0badf00d.tmp"
    dead.write_text("partial")
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        alive = tmp_path / f".slameval-{sleeper.pid}-0badf00d.tmp"
        alive.write_text("being written")
        mine = tmp_path / f".slameval-{os.getpid()}-0badf00d.tmp"
        mine.write_text("this process's")
        other = tmp_path / ".slameval-notes.tmp"
        other.write_text("not ours")
        write.atomic_write(str(tmp_path / "out.txt"), "x\n")
        assert not dead.exists(), "the dead process's temporary file is removed"
        assert alive.exists() and mine.exists() and other.exists()
        assert (tmp_path / "out.txt").read_text() == "x\n"
    finally:
        sleeper.kill()
        sleeper.wait()


@pytest.mark.parametrize("anonymous", [True, False], ids=["O_TMPFILE", "named-temp"])
@pytest.mark.parametrize("exc", [KeyboardInterrupt, SystemExit])
@pytest.mark.parametrize("existing", [True, False], ids=["replacing", "new"])
def test_an_interrupted_write_leaves_the_old_file_and_no_temp(tmp_path, monkeypatch, anonymous, exc, existing):
    """SIGTERM / SIGHUP are turned into an exception by the command line: the write must undo itself."""
    monkeypatch.setattr(STATE.temporary, "anonymous", anonymous and STATE.temporary.anonymous)
    p = tmp_path / "out.txt"
    if existing:
        p.write_text("old\n")
    real_write = os.write
    calls = []

    def interrupted(fd, data):
        calls.append(len(data))
        real_write(fd, bytes(data[: len(data) // 2]))
        raise exc()

    monkeypatch.setattr(write.os, "write", interrupted)
    with pytest.raises(exc):
        write.atomic_write(str(p), "new\n" * 1000)
    monkeypatch.undo()
    assert calls, "the write was reached"
    assert (p.read_text() == "old\n") if existing else not p.exists()
    assert temps(tmp_path) == []


def test_an_interrupted_command_leaves_no_temp(files, capsys, monkeypatch):
    (files / "out.csv").write_text("old\n")

    def interrupted(fd, data):
        raise KeyboardInterrupt

    monkeypatch.setattr(write, "_write_all", interrupted)
    code, _, err = cli(["ape", "gt.txt", "est.txt", "--save-errors", "out.csv"], capsys, files)
    assert code == 130 and len(err.splitlines()) == 1 and err.startswith("slameval: "), err
    assert (files / "out.csv").read_text() == "old\n"
    assert temps(files) == []


KILLED_WRITER = """
import os, signal, sys
from slameval.formats import output_paths as write
from slameval.process_state import STATE
from slameval.process_state import STATE
STATE.temporary.anonymous = sys.argv[2] == "1"
real = os.write
def killed(fd, data):
    real(fd, bytes(data[:10]))
    os.kill(os.getpid(), signal.SIGKILL)
write.os.write = killed
write.atomic_write(sys.argv[1], "new\\n" * 1000)
"""


@pytest.mark.parametrize("anonymous", [True, False], ids=["O_TMPFILE", "named-temp"])
def test_after_sigkill_nothing_partial_is_seen_and_the_next_write_cleans_up(tmp_path, anonymous):
    p = tmp_path / "out.txt"
    p.write_text("old\n")
    child = subprocess.Popen([sys.executable, "-c", KILLED_WRITER, str(p), "1" if anonymous else "0"])
    assert child.wait(60) == -signal.SIGKILL
    assert p.read_text() == "old\n", "nothing partial under the output's name"
    left = temps(tmp_path)
    if anonymous and STATE.temporary.anonymous:
        assert left == [], "an anonymous file leaves nothing"
    else:
        assert len(left) == 1 and left[0].startswith(f".slameval-{child.pid}-") and left[0].endswith(".tmp")
        assert (tmp_path / left[0]).read_text() == "new\n" * 2 + "ne", "the killed write's part, under its own name"
    write.atomic_write(str(tmp_path / "other.txt"), "y\n")
    assert temps(tmp_path) == []
    assert p.read_text() == "old\n"
