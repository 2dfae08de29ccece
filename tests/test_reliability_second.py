"""The second reliability audit (issue 23): each finding as a test of what the tool now does."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from slameval import SyncOptions, Trajectory, ape
from slameval.cli import main
from slameval.core.associate import synchronize
from slameval.core.errors import SlamevalError
from slameval.core.nees import nees
from slameval.core.time_offset import estimate_time_offset
from slameval.formats import read_trajectory, write_trajectory
from slameval.synthetic import make_pair

SLAMEVAL = Path(sys.executable).with_name("slameval")


def one_error(argv, capsys) -> str:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("slameval: error: "), (code, err)
    return lines[0][len("slameval: error: "):]


def _late(tmp_path: Path, start_s: float = 9e9, n: int = 50) -> Path:
    """n poses 0.1 s apart from ``start_s`` (9e9 s: 2255, within int64 ns), moving along x."""
    t = start_s + 0.1 * np.arange(n)
    traj = Trajectory(np.stack([0.1 * np.arange(n), np.zeros(n), np.zeros(n)], 1), np.tile([0, 0, 0, 1.0], (n, 1)),
                      np.round(t * 1e9).astype(np.int64))
    path = tmp_path / "h.txt"
    write_trajectory(str(path), traj, "tum")
    return path


# ------------------------------------------------------------------------- 1. no overflowed pairs


def test_an_offset_that_leaves_int64_is_refused_not_wrapped(tmp_path, capsys):
    h = _late(tmp_path)
    msg = one_error(["ape", h, h, "--offset", "3e8"], capsys)
    assert "--offset 3e+08 s moves stamps of 9000000000.000 .. 9000000004.900 s beyond what int64" in msg
    ref = read_trajectory(str(h))
    with pytest.raises(SlamevalError, match="`offset` 3e"):
        synchronize(ref, ref, SyncOptions(offset=3e8))
    # an offset that fits pairs nothing 3e8 s apart
    earlier = Trajectory(ref.positions, ref.orientations_xyzw, ref.stamps_ns - 10**18)  # 1e9 s before
    back = ape(ref, earlier, sync=SyncOptions(offset=1e9, max_dt=0.01))
    assert back.sync.n_matched == 50 and back.sync.dt_max < 1e-9


def test_a_huge_max_dt_pairs_one_to_one_instead_of_nothing(tmp_path):
    ref = read_trajectory(str(_late(tmp_path)))
    res = ape(ref, ref, sync=SyncOptions(one_to_one=True, max_dt=5e8))
    assert res.sync.n_matched == 50 and res.sync.dt_max == 0.0
    near = ape(ref, ref, sync=SyncOptions(max_dt=9.2e9))
    assert near.sync.n_matched == 50 and near.sync.dt_max == 0.0


def test_stamps_that_span_more_than_int64_can_difference_are_refused():
    n = 20
    pos = np.zeros((n, 3))
    early = Trajectory(pos, None, (-9 * 10**18 + np.arange(n) * 10**8).astype(np.int64))
    late = Trajectory(pos, None, (9 * 10**18 + np.arange(n) * 10**8).astype(np.int64))
    with pytest.raises(SlamevalError, match="span 1.8e\\+10 s, more than int64"):
        synchronize(early, late)


# ------------------------------------------------------------------------- 2. no input destroyed by another name


@pytest.mark.parametrize("argv", [["ape", "gt.txt", "-", "--save-errors", "/dev/fd/0"],
                                  ["ape", "gt.txt", "-", "--save-errors", "/proc/self/fd/0"],
                                  ["ape", "gt.txt", "-", "--save-errors", "/dev/stdin"],
                                  ["convert", "-", "/proc/self/fd/0"], ["convert", "-", "/dev/fd/0"]])
def test_an_output_naming_the_standard_input_another_way_is_refused(tmp_path, synthetic, argv):
    if not Path("/proc/self/fd/0").exists():
        pytest.skip("no /proc/self/fd on this system")
    shutil.copyfile(synthetic("tum_groundtruth.txt"), tmp_path / "gt.txt")
    est = tmp_path / "e.txt"
    shutil.copyfile(synthetic("tum_estimate.txt"), est)
    before = est.read_bytes()
    with est.open("rb") as stdin:
        r = subprocess.run([str(SLAMEVAL), *argv], cwd=tmp_path, stdin=stdin, capture_output=True, text=True,
                           timeout=60)
    assert r.returncode == 2 and "an output never replaces an input" in r.stderr, r.stderr
    assert est.read_bytes() == before


def test_writing_to_a_device_while_reading_the_standard_input_is_fine(tmp_path, synthetic):
    shutil.copyfile(synthetic("tum_groundtruth.txt"), tmp_path / "gt.txt")
    with open(synthetic("tum_estimate.txt"), "rb") as stdin:
        r = subprocess.run([str(SLAMEVAL), "ape", "gt.txt", "-", "--save-errors", "/dev/null", "-q"], cwd=tmp_path,
                           stdin=stdin, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr


# ------------------------------------------------------------------------- 3. SQLite's side files are outputs


@pytest.mark.parametrize("suffix", ["-wal", "-shm", "-journal"])
def test_an_input_named_as_the_history_side_files_is_refused(tmp_path, synthetic, capsys, suffix):
    shutil.copyfile(synthetic("tum_groundtruth.txt"), tmp_path / "gt.txt")
    est = tmp_path / f"h.db{suffix}"
    shutil.copyfile(synthetic("tum_estimate.txt"), est)
    before = est.read_bytes()
    (tmp_path / "w.yaml").write_text(textwrap.dedent(f"""\
        sequences: {{s: gt.txt}}
        algorithms: {{a: {{estimate: "h.db{suffix}"}}}}
        metrics:
          ape: {{align: se3}}
        """))
    pytest.importorskip("yaml")
    msg = one_error(["bench", tmp_path / "w.yaml", "--db", tmp_path / "h.db", "-q"], capsys)
    assert msg == f"{est}: --db's SQLite side file is the input EST; an output never replaces an input"
    assert est.read_bytes() == before and not (tmp_path / "h.db").exists()


# ------------------------------------------------------------------------- 5. no inf or NaN in any output


@pytest.mark.parametrize("command, flag", [("kitti", "--lengths"), ("rel", "--lengths")])
@pytest.mark.parametrize("value, said", [("1e-300", "must be at least 0.001 m, got 1e-300"),
                                         ("1e300", "must be at most 1e+09 m, got 1e+300")])
def test_segment_lengths_that_underflow_or_overflow_are_refused(synthetic, capsys, command, flag, value, said):
    gt, est = (("kitti_groundtruth.txt", "kitti_estimate.txt") if command == "kitti"
               else ("tum_groundtruth.txt", "tum_estimate.txt"))
    assert one_error([command, synthetic(gt), synthetic(est), flag, value], capsys) == f"{flag} {said}"


def test_subnormal_covariances_are_left_out_of_the_nees_not_infinite():
    ref, est, _ = make_pair(300, seed=3)
    n = len(est)
    tiny = np.eye(3)[None] * np.full(n, 5e-324)[:, None, None]
    tiny[: n // 2] = np.eye(3) * 1e-4  # half of them regular
    cov_est = Trajectory(est.positions, est.orientations_xyzw, est.stamps_ns, position_cov=tiny)
    res = ape(ref, cov_est, align="se3")
    d = res.nees.to_dict()["position"]
    assert np.isfinite(d["mean"]) and d["n"] == n // 2 and d["n_singular"] == n - n // 2
    json.dumps(res.to_dict(), allow_nan=False)
    a = res.est_aligned
    subnormal = Trajectory(a.positions, a.orientations_xyzw, a.stamps_ns,
                           position_cov=np.eye(3)[None].repeat(n, 0) * 5e-324)
    none = nees(res.ref, subnormal, res.alignment.rotation, res.alignment.scale)
    assert none is not None and none.position is None
    assert [w.code for w in none.warnings] == ["nees_singular_position"]


# ------------------------------------------------------------------------- 6. trials once, figures apart


def test_a_repeated_trial_id_is_an_error_at_its_line(tmp_path, synthetic, capsys):
    pytest.importorskip("yaml")
    shutil.copyfile(synthetic("tum_groundtruth.txt"), tmp_path / "gt.txt")
    for k in (0, 1):
        shutil.copyfile(synthetic("tum_estimate.txt"), tmp_path / f"e_{k}.txt")
    cfg = tmp_path / "w.yaml"
    cfg.write_text("sequences: {s: gt.txt}\n"
                   "algorithms:\n"
                   "  a:\n"
                   "    estimate: 'e_{trial}.txt'\n"
                   "    trials: [0, 0, 1, '1']\n"
                   "metrics: {ape: {align: se3}}\n")
    code = main(["bench", str(cfg), "--no-record", "-q"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert err[0] == (f"slameval: error: {cfg}:5: algorithms.a.trials[1]: repeats trial 0 (item 0 of the list): "
                      "each trial is run once; remove the repeat")
    assert "algorithms.a.trials[3]: repeats trial '1' (item 2 of the list)" in err[1]


def test_box_plots_of_sequences_whose_names_share_a_file_name_stay_apart():
    from slameval.runs.figures import box_png_name

    names = [box_png_name("ape", s) for s in ("a b", "a_b", "a/b", "a-b")]
    assert len(set(names)) == 4 and names[1] == "ape_a_b_box.png" and names[3] == "ape_a-b_box.png"
    assert all(n.startswith("ape_a_b-") for n in (names[0], names[2]))
    assert box_png_name("ape", "a b") == names[0]  # the same name, the same file, from run to run


# ------------------------------------------------------------------------- 9. the offset search is bounded


def test_a_stray_stamp_far_away_does_not_stretch_the_offset_search():
    ref, est, truth = make_pair(600, seed=4)
    stamps = est.stamps_ns.copy()
    stamps[-1] += 10**16  # +1e7 s
    stray = Trajectory(est.positions, est.orientations_xyzw, stamps)
    found = estimate_time_offset(ref, stray)
    assert found.estimated_s == pytest.approx(-truth.time_offset_s, abs=0.003)


# ------------------------------------------------------------------------- 13. offsets on real files


@pytest.mark.parametrize("args", [["--json"], ["--offset-range", "1e-9", "--json"]])
def test_the_offset_of_real_keyframes_is_an_answer_with_its_trust(real, capsys, args):
    gt = real("fr2_desk_groundtruth.txt")
    kf = real("fr2_desk_ORB_kf_mono.txt" if args == ["--json"] else "freiburg1_xyz-rgbdslam.txt")
    if args != ["--json"]:
        gt = real("freiburg1_xyz-groundtruth.txt")
    assert main(["offset", gt, kf, "-q", *args]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["correlation"] is None  # no coarse search: the range is within the refinement's
    if args == ["--json"]:
        # the se3 motion fit of a monocular estimate: worse at it than at 0, and said so
        assert d["trusted"] is False and d["rmse_m"] > d["rmse_start_m"]
        assert main(["offset", gt, kf, "-q"]) == 0
        assert "warning: the estimated time offset +0.22615 s is not trustworthy" in capsys.readouterr().out
    else:
        assert d["trusted"] is True and abs(d["estimated_s"]) < 1e-9


def test_an_untrusted_offset_is_not_applied(real, capsys):
    gt, kf = real("fr2_desk_groundtruth.txt"), real("fr2_desk_ORB_kf_mono.txt")
    assert main(["ape", gt, kf, "--align", "se3", "--estimate-offset", "--json", "-q"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["time_offset"]["trusted"] is False and d["time_offset"]["applied"] is False
    assert d["sync"]["offset"] == 0.0 and "offset_untrusted" in [w["code"] for w in d["warnings"]]
    assert main(["ape", gt, kf, "--align", "sim3", "--estimate-offset", "--json", "-q"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["time_offset"]["trusted"] is True and d["sync"]["offset"] == d["time_offset"]["estimated_s"]


# ------------------------------------------------------------------------- 10. Dask without workers, bounded local


def _bench_config(tmp_path: Path, synthetic) -> Path:
    shutil.copyfile(synthetic("tum_groundtruth.txt"), tmp_path / "gt.txt")
    shutil.copyfile(synthetic("tum_estimate.txt"), tmp_path / "e.txt")
    cfg = tmp_path / "w.yaml"
    cfg.write_text("sequences: {s: gt.txt}\nalgorithms: {a: {estimate: e.txt}}\nmetrics: {ape: {align: se3}}\n")
    return cfg


def test_a_scheduler_without_workers_is_exit_2_within_the_timeout(tmp_path, synthetic, capsys):
    distributed = pytest.importorskip("distributed")
    pytest.importorskip("yaml")
    cfg = _bench_config(tmp_path, synthetic)
    with distributed.LocalCluster(n_workers=0, processes=False, protocol="tcp", host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        msg = one_error(["bench", cfg, "--no-record", "-q", "--scheduler", cluster.scheduler_address,
                         "--scheduler-timeout", "2"], capsys)
    assert msg == (f"the Dask scheduler at {cluster.scheduler_address} has no workers (none came within 2 s): "
                   "start workers (dask worker ADDRESS), or use --scheduler local:N")


def test_local_workers_are_bounded_by_the_cores(tmp_path, synthetic, capsys):
    import os

    most = 4 * (os.cpu_count() or 1)
    cfg = _bench_config(tmp_path, synthetic)
    msg = one_error(["bench", cfg, "--no-record", "-q", "--scheduler", f"local:{most + 1}"], capsys)
    assert msg == f"--scheduler local:N takes a number of workers from 1 to {most} (4 per core), got 'local:{most + 1}'"


def test_demo_and_trial_counts_are_bounded(tmp_path, synthetic, capsys):
    assert one_error(["demo", tmp_path / "d", "--poses", "99999999999999999999"], capsys) == (
        "--poses must be 10 .. 10000000 (the ground truth has 5 times as many), got 99999999999999999999")
    assert one_error(["demo", tmp_path / "d", "--seed", "-1"], capsys) == (
        "--seed must be a whole number 0 .. 2**63 - 1, got -1")
    pytest.importorskip("yaml")
    cfg = _bench_config(tmp_path, synthetic)
    cfg.write_text("sequences: {s: gt.txt}\nalgorithms: {a: {estimate: 'e_{trial}.txt', trials: 9223372036854775808}}\n"
                   "metrics: {ape: {align: se3}}\n")
    assert main(["bench", str(cfg), "--no-record", "-q"]) == 2
    assert capsys.readouterr().err.splitlines()[0] == (
        f"slameval: error: {cfg}:2: algorithms.a.trials: 9223372036854775808 trials: at most 1000000000 trials "
        "can be counted")


# ------------------------------------------------------------------------- 11. a stream's copy after SIGKILL


def test_a_bag_read_from_stdin_leaves_no_copy_and_the_next_run_removes_a_killed_ones(tmp_path, synthetic):
    import signal
    import tempfile
    import time

    pytest.importorskip("rosbags")
    folder = Path(tempfile.gettempdir())
    dead = folder / "slameval-4194300-leftover.bag"  # a pid above Linux's pid_max default: gone
    dead.write_bytes(b"#ROSBAG V2.0\n")
    with open(synthetic("poses.bag"), "rb") as stdin:
        r = subprocess.run([str(SLAMEVAL), "info", "-", "--topic", "groundtruth"], stdin=stdin, capture_output=True,
                           text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert not dead.exists()
    # killed while it reads: its copy is named with its pid, and the next run removes it
    before = set(folder.glob("slameval-*.bag"))
    with open(synthetic("poses.bag"), "rb") as stdin:
        p = subprocess.Popen([str(SLAMEVAL), "info", "-", "--topic", "groundtruth"], stdin=stdin,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.monotonic() + 30
        while (not (set(folder.glob(f"slameval-{p.pid}-*.bag")) - before) and p.poll() is None
               and time.monotonic() < deadline):
            time.sleep(0.001)
        p.send_signal(signal.SIGKILL)
        p.wait(timeout=30)
    left = set(folder.glob(f"slameval-{p.pid}-*.bag"))
    assert p.returncode == -signal.SIGKILL and left, "killed while its copy existed"
    with open(synthetic("poses.bag"), "rb") as stdin:
        subprocess.run([str(SLAMEVAL), "info", "-", "--topic", "groundtruth"], stdin=stdin, capture_output=True,
                       timeout=60)
    assert not any(f.exists() for f in left)


# ------------------------------------------------------------------------- 14. odd files: exit 2 at their place


def test_a_line_separator_before_a_euroc_stamp_is_an_error_at_its_line(tmp_path, synthetic, capsys):
    lines = Path(synthetic("euroc_groundtruth.csv")).read_text(encoding="utf-8").splitlines()
    lines[3] = "\u2028" + lines[3]
    path = tmp_path / "gt.csv"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    stamp = lines[3][1:].split(",")[0]
    assert one_error(["info", path], capsys) == f"{path}:4: column 1: '\\u2028{stamp}' is not a number"


# ------------------------------------------------------------------------- 7, 8. binary anywhere, endless inputs


_MEASURE = """
import os, subprocess, sys, tempfile
with tempfile.TemporaryFile() as err:
    p = subprocess.Popen(sys.argv[1:], stdout=subprocess.DEVNULL, stderr=err)
    _, status, usage = os.wait4(p.pid, 0)
    err.seek(0)
    print(os.waitstatus_to_exitcode(status), usage.ru_maxrss)
    sys.stdout.write(err.read().decode())
"""


def _measured(argv, stdin=None):
    """(exit status, stderr, the command's own peak RSS in KB), measured from a small Python
    process (a child's peak RSS on Linux counts its parent's pages at the fork: pytest's)."""
    r = subprocess.run([sys.executable, "-c", _MEASURE, str(SLAMEVAL), *map(str, argv)], stdin=stdin,
                       capture_output=True, text=True, timeout=120)
    head, _, err = r.stdout.partition("\n")
    code, rss_kb = map(int, head.split())
    return code, err, rss_kb


def test_zero_bytes_after_a_valid_head_are_refused_at_their_line_in_bounded_memory(tmp_path):
    pair = make_pair(20_000, seed=2)[1]
    path = tmp_path / "padded.txt"
    write_trajectory(str(path), pair, "tum")
    head_lines = path.read_text().count("\n")
    size = path.stat().st_size
    with open(path, "r+b") as f:
        f.truncate(200 << 20)  # a valid 1.4 MB head, then 199 MB of zeros
    code, err, rss_kb = _measured(["info", path])
    assert code == 2 and err.strip() == (f"slameval: error: {path}:{head_lines + 1}: binary data (a zero byte at byte "
                                         f"{size}), not a text trajectory file (wrong file, or one cut short and "
                                         "padded?)")
    assert rss_kb < 400_000  # was 2.9 GB


def test_a_stream_of_zero_bytes_after_text_is_refused_as_it_comes(tmp_path):
    text = (Path(__file__).parent / "data" / "tum_estimate.txt").read_bytes() * 20  # ~290 kB of text
    (tmp_path / "t.txt").write_bytes(text)  # before the feed starts: its cat reads it whole, then the zeros
    feed = subprocess.Popen(["sh", "-c", 'cat "$0"; cat /dev/zero', str(tmp_path / "t.txt")], stdout=subprocess.PIPE)
    try:
        code, err, _ = _measured(["info", "-"], stdin=feed.stdout)
    finally:
        feed.kill()
        feed.wait()
    assert code == 2 and "-: binary data (a zero byte at byte" in err and "not a text trajectory stream" in err


@pytest.mark.parametrize("device", ["/dev/zero", "/dev/urandom"])
def test_a_device_as_a_config_or_a_transform_is_refused_at_once(tmp_path, device, capsys):
    if not Path(device).exists():
        pytest.skip(f"no {device}")
    from slameval.formats.transform import read_transform

    link = tmp_path / "w.yaml"
    link.symlink_to(device)
    msg = one_error(["bench", link, "--no-record", "-q"], capsys)
    assert msg.startswith(f"{link}: binary data (a zero byte at byte ") and msg.endswith("): not a benchmark config")
    with pytest.raises(SlamevalError, match="not a transform file|binary data"):
        read_transform(device)


def test_a_document_beyond_its_limit_is_refused_in_pieces(tmp_path):
    from slameval.formats.text.source import read_document

    path = tmp_path / "big.json"
    path.write_bytes(b" " * (3 << 20))
    assert read_document(str(path), "a results file", limit=4 << 20) == b" " * (3 << 20)
    with pytest.raises(SlamevalError, match="more than 2 MiB: not a results file"):
        read_document(str(path), "a results file", limit=2 << 20)


# ------------------------------------------------------------------------- 4, 14. saved and bench results are untrusted


@pytest.fixture
def saved(tmp_path, synthetic, capsys):
    """A saved ape result (s.json) and a bench results file (r.json) of the same pair."""
    pytest.importorskip("yaml")
    shutil.copyfile(synthetic("tum_groundtruth.txt"), tmp_path / "gt.txt")
    shutil.copyfile(synthetic("tum_estimate.txt"), tmp_path / "e.txt")
    assert main(["ape", str(tmp_path / "gt.txt"), str(tmp_path / "e.txt"), "--align", "se3", "--save-results",
                 str(tmp_path / "s.json"), "-q"]) == 0
    (tmp_path / "w.yaml").write_text("sequences: {s: gt.txt}\nalgorithms: {a: {estimate: e.txt}}\n"
                                     "metrics: {ape: {align: se3}}\n")
    assert main(["bench", str(tmp_path / "w.yaml"), "--db", str(tmp_path / "h.db"), "-q", "-o",
                 str(tmp_path / "r.json")]) == 0
    capsys.readouterr()
    return tmp_path


def _rewritten(folder: Path, name: str, source: str, change) -> Path:
    data = json.loads((folder / source).read_text())
    change(data)
    path = folder / name
    path.write_text(json.dumps(data))  # NaN written as Python's json writes it: NaN
    return path


@pytest.mark.parametrize("value, said", [
    (float("nan"), "not a slameval bench results file: NaN is not a JSON number"),
    (float("inf"), "not a slameval bench results file: Infinity is not a JSON number"),
    ("0.1", "runs[0].values.rmse is '0.1', not a finite number"),
    ([0.1], "runs[0].values.rmse is [0.1], not a finite number")])
def test_a_current_rmse_that_is_not_a_number_is_refused_not_same(saved, capsys, value, said):
    bad = _rewritten(saved, "bad.json", "r.json", lambda d: d["runs"][0]["values"].update(rmse=value))
    assert one_error(["compare", saved / "r.json", bad, "--fail-on-worse"], capsys) == f"{bad}: {said}"


def test_a_missing_current_rmse_is_a_regression(saved, capsys):
    gone = _rewritten(saved, "gone.json", "r.json", lambda d: d["runs"][0]["values"].update(rmse=None))
    assert main(["compare", str(saved / "r.json"), str(gone), "--fail-on-worse", "--json"]) == 1
    changes = json.loads(capsys.readouterr().out)["changes"]
    assert [(c["value"], c["status"]) for c in changes] == [("rmse", "no value"), ("rmse_pct", "same")]
    nothing = _rewritten(saved, "nothing.json", "r.json", lambda d: d["runs"][0].update(values=None))
    assert one_error(["compare", saved / "r.json", nothing], capsys) == (
        f"{nothing}: runs[0].values is None, not an object of numbers")


@pytest.mark.parametrize("change, said", [
    (lambda d: d["stats"].update(rmse=d["stats"]["rmse"] * 1.01), "stats.rmse is {rmse!r}, but the rmse of "
                                                                  "errors.values is {real!r}"),
    (lambda d: d["stats"].update(mean="0.1"), "stats.mean is '0.1', not a finite number"),
    (lambda d: d["values"].update(rmse=[1]), "values.rmse is [1], not a finite number"),
    (lambda d: d["errors"].update(values=[1e308] * len(d["errors"]["values"])),
     "errors.values holds 1e+308, beyond 1e+12: not an error in m, deg or %"),
    (lambda d: d.update(options={}), "options lacks relation, align, offset, project_to_plane ...: every option of "
                                     "ape is recorded in a result file"),
    (lambda d: d.update(kind="ate"), "kind 'ate' is not one of ape, rpe, kitti, rel")])
def test_a_saved_result_whose_numbers_do_not_hold_is_refused(saved, capsys, change, said):
    real = json.loads((saved / "s.json").read_text())
    rmse = real["stats"]["rmse"]
    bad = _rewritten(saved, "bad.json", "s.json", change)
    said = said.format(rmse=rmse * 1.01, real=float(np.sqrt(np.mean(np.square(real["errors"]["values"])))))
    for argv in (["table", bad], ["table", bad, "--plot", saved / "p.png"], ["compare", saved / "s.json", bad]):
        assert one_error(argv, capsys) == f"{bad}: not a slameval result file ({said})"
    assert not (saved / "p.png").exists()


@pytest.mark.parametrize("sql, said", [
    ("UPDATE results SET stats = 'not json'", "entry 1 stats: the stored 'not json' is not a JSON object"),
    ("UPDATE results SET stats = '\"0.1\"'", "entry 1 stats: the stored '\"0.1\"' is not a JSON object"),
    ("UPDATE benches SET labels = 'null'", "entry 1 labels: the stored 'null' is not a JSON object"),
    ("UPDATE benches SET created = 1e300", "entry 1 created: the stored time 1e+300 is not one")])
def test_a_damaged_history_is_an_error_naming_its_entry(saved, capsys, sql, said):
    import sqlite3

    db = sqlite3.connect(saved / "h.db")
    db.execute(sql)
    db.commit()
    db.close()
    for argv in (["history", "--db", saved / "h.db"], ["history", "--db", saved / "h.db", "--metric", "ape.rmse"]):
        assert one_error(argv, capsys) == f"{saved / 'h.db'}: {said} (a damaged or foreign history database)"
    if "stats" in sql:
        assert one_error(["compare", "@-1", saved / "r.json", "--db", saved / "h.db"], capsys) == (
            f"{saved / 'h.db'}: {said} (a damaged or foreign history database)")


# ------------------------------------------------------------------------- 17. Ctrl-C while slameval imports


@pytest.mark.parametrize("sig, status, line", [("SIGINT", 130, "slameval: error: interrupted"),
                                               ("SIGTERM", 143, "slameval: error: terminated by SIGTERM")])
def test_a_signal_right_after_the_package_is_imported_is_one_line(tmp_path, sig, status, line):
    """The console script's process (its __main__ a file named slameval) answers a signal from
    the package's first statement on: before slameval.cli.startup, argparse or numpy exist."""
    script = tmp_path / "slameval"
    script.write_text(textwrap.dedent(f"""\
        import os, signal, sys, time
        import slameval
        assert "slameval.cli.startup" not in sys.modules and "argparse" not in sys.modules
        os.kill(os.getpid(), signal.{sig})
        time.sleep(30)
        print("not ended")
        """))
    r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=60)
    assert (r.returncode, r.stderr.splitlines(), r.stdout) == (status, [line], "")


def test_the_library_leaves_the_signals_alone():
    r = subprocess.run([sys.executable, "-c", "import signal, slameval, slameval.cli; "
                        "print(signal.getsignal(signal.SIGINT) is signal.default_int_handler, "
                        "signal.getsignal(signal.SIGTERM) is signal.SIG_DFL)"],
                       capture_output=True, text=True, timeout=60)
    assert r.stdout.split() == ["True", "True"], r.stderr


def test_an_error_with_a_full_standard_error_is_still_exit_2(synthetic):
    if not Path("/dev/full").exists():
        pytest.skip("no /dev/full")
    with open("/dev/full", "w") as full:
        for argv, status in ((["ape", "no-such.txt", synthetic("tum_estimate.txt")], 2),
                             (["ape", synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt"), "--max-dt", "x"],
                              2),
                             (["ape", synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt")], 0)):
            r = subprocess.run([str(SLAMEVAL), *argv], stdout=subprocess.DEVNULL, stderr=full, timeout=60)
            assert r.returncode == status, argv


def test_a_bench_whose_last_worker_dies_fails_its_remaining_runs_within_the_timeout(tmp_path, synthetic):
    """A scheduler and one worker (dask's own command lines); the worker killed mid-run: the runs
    it had not done fail, each saying so, and bench ends within the timeout (it waited for ever)."""
    import signal
    import socket
    import time

    pytest.importorskip("distributed")
    pytest.importorskip("yaml")
    dask = Path(sys.executable).with_name("dask")
    if not dask.exists():
        pytest.skip("no dask command line beside python")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    ref, est, _ = make_pair(20_000, seed=5)
    write_trajectory(str(tmp_path / "gt.txt"), ref, "tum")
    write_trajectory(str(tmp_path / "e_0.txt"), est, "tum")
    for k in range(1, 150):
        (tmp_path / f"e_{k}.txt").symlink_to(tmp_path / "e_0.txt")
    (tmp_path / "w.yaml").write_text("sequences: {s: gt.txt}\n"
                                     "algorithms: {a: {estimate: 'e_{trial}.txt', trials: 150}}\n"
                                     "metrics: {ape: {align: se3}, rpe: {delta: 1, delta_unit: m}}\n")
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    scheduler = subprocess.Popen([str(dask), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                  "--no-dashboard"], **quiet)
    worker = bench = None
    try:
        worker = subprocess.Popen([str(dask), "worker", address, "--nthreads", "1", "--no-nanny"], **quiet)
        distributed = pytest.importorskip("distributed")
        with distributed.Client(address, timeout="60s") as client:  # the worker has joined before bench starts
            client.wait_for_workers(1, timeout=60)
        bench = subprocess.Popen([str(SLAMEVAL), "bench", str(tmp_path / "w.yaml"), "--no-record", "--format", "json",
                                  "--scheduler", address, "--scheduler-timeout", "20"], stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, cwd=tmp_path)
        time.sleep(4)  # bench started and connected: some of its 300 runs (~0.1 s each) done, most not
        worker.send_signal(signal.SIGKILL)
        killed = time.monotonic()
        out, err = bench.communicate(timeout=120)
        ended = time.monotonic()
    finally:
        for p in (bench, worker, scheduler):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait()
    if bench.returncode == 2 and b"has no workers" in err:
        pytest.skip("the worker had not joined the scheduler when it was killed (a loaded machine)")
    runs = json.loads(out)["runs"]
    lost = [r for r in runs if r["status"] != "ok"]
    if not lost:
        pytest.skip("every run ended before the worker was killed (a fast machine): nothing was lost")
    assert all("lost its last worker and none came within 20 s" in r["error"] for r in lost), lost[0]
    assert ended - killed < 20 + 15, f"{ended - killed:.1f} s after the kill"  # the timeout, with room for load


@pytest.mark.parametrize("command, said", [
    ("table", "/dev/zero: binary data (a zero byte at byte 0): not a slameval result file"),
    ("compare", "/dev/zero: is a character device, not a results file"),
])
def test_a_device_as_a_results_file_is_one_clean_line(tmp_path, synthetic, capsys, command, said):
    if not Path("/dev/zero").exists():
        pytest.skip("no /dev/zero")
    argv = [command, "/dev/zero"] + ([synthetic("tum_estimate.txt")] if command == "compare" else [])
    assert one_error(argv, capsys) == said


# ------------------------------------------------------------------------- the final review's findings


def test_robustness_of_no_ape_result_is_refused_and_evo_zips_count(capsys):
    zips = Path(__file__).parent / "data" / "evo_results"
    msg = one_error(["table", zips / "euroc_rpe_1m.zip", "--robustness", "--format", "json"], capsys)
    assert msg.startswith("--robustness scores ape results of relation trans (an ATE in m), and none of these")
    # an evo zip has no coverage: it counts (the coverage floor cannot be applied to it)
    ape_zips = sorted(str(z) for z in zips.glob("*ape*.zip"))
    assert main(["table", *ape_zips, "--robustness", "--format", "json"]) == 0
    scores = json.loads(capsys.readouterr().out)["robustness"]["all"]
    assert scores["n_counted"] == scores["n_runs"] == len(ape_zips) > 0


def test_evo_correct_scale_beside_align_se3_is_sim3(synthetic, capsys):
    said = one_error(["ape", synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt"), "--align", "se3",
                      "--correct_scale"], capsys)
    assert said == "evo's words: --correct_scale is --align sim3 (see: slameval ape --help)"
