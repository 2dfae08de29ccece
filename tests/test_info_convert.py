"""``slameval info`` (statistics and checks, slameval.inspect) and ``slameval convert`` (any
input to TUM / KITTI / EuRoC, lossless, with world- and body-frame transforms)."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from slameval import SlamevalError, SyncOptions, Trajectory, ape, read_trajectory
from slameval.cli import main
from slameval.core.rotations import axis_quat, quat_to_matrix
from slameval.formats.transform import parse_transform, read_transform, transform_trajectory
from slameval.metrics.inspection import inspect_trajectory


def run_cli(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def one_line_error(argv, capsys, pattern):
    code, _, err = run_cli(argv, capsys)
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("slameval: error: ") and "Traceback" not in err, err
    assert re.search(pattern, lines[0]), lines[0]


def line(n=1001, rate=100.0, speed=1.0):
    """Along x at ``speed`` m/s, ``rate`` Hz, from t = 1000 s; yaw turning slowly."""
    stamps = 1000 * 10**9 + np.arange(n, dtype=np.int64) * int(round(1e9 / rate))
    t = (stamps - stamps[0]) / 1e9
    pos = np.zeros((n, 3))
    pos[:, 0] = speed * t
    return Trajectory(pos, axis_quat(2, 0.1 * t), stamps, "line")


def to_matrices(traj: Trajectory) -> np.ndarray:
    m = np.tile(np.eye(4), (len(traj), 1, 1))
    m[:, :3, :3] = quat_to_matrix(traj.orientations_xyzw)
    m[:, :3, 3] = traj.positions
    return m


# ------------------------------------------------------------------------- inspect


def test_statistics_of_a_clean_line():
    r = inspect_trajectory(line())
    assert r.n_poses == 1001 and r.has_stamps and r.has_orientations
    assert r.start_ns == 1000 * 10**9 and r.end_ns == 1010 * 10**9 and r.duration_s == 10.0
    assert r.rate_hz == pytest.approx(100.0) and r.median_dt_s == pytest.approx(0.01)
    assert r.max_gap_s == pytest.approx(0.01)
    assert r.path_length_m == pytest.approx(10.0, abs=1e-9)
    assert r.bbox_min == (0.0, 0.0, 0.0) and r.bbox_max == pytest.approx((10.0, 0.0, 0.0))
    assert r.usual_speed == pytest.approx(1.0)
    assert r.ok and r.n_jumps == 0
    d = r.to_dict()
    assert d["ok"] and d["checks"]["jumps"]["count"] == 0 and d["extent"] == pytest.approx([10.0, 0.0, 0.0])
    json.dumps(d, allow_nan=False)


def test_gap_jump_and_rotation_jump_are_found_with_their_stamps():
    t = line()
    pos, q, st = t.positions.copy(), t.orientations_xyzw.copy(), t.stamps_ns.copy()
    pos[500:, 1] += 0.8  # 0.8 m sideways in 10 ms: 80x the usual 1 m/s
    q[700:] = axis_quat(2, 0.1 * (st[700:] - st[0]) / 1e9 + np.pi / 2)  # a quarter turn in 10 ms
    st[900:] += 5 * 10**9  # a 5 s gap: no jump (the step is normal for its interval)
    r = inspect_trajectory(Trajectory(pos, q, st, "x"))
    assert not r.ok and r.n_jumps == 2
    tj, rj = r.jumps
    assert (tj.kind, tj.index, tj.stamp_ns) == ("translation", 500, st[500])
    assert tj.size == pytest.approx(np.hypot(0.8, 0.01)) and tj.dt_s == pytest.approx(0.01)
    assert tj.ratio == pytest.approx(np.hypot(0.8, 0.01) / 0.01, rel=1e-6)
    assert (rj.kind, rj.index, rj.stamp_ns) == ("rotation", 700, st[700]) and rj.size == pytest.approx(90.0, abs=0.1)
    assert r.max_gap_s == pytest.approx(5.01) and r.max_gap_after_ns == st[899]
    assert r.duration_s == pytest.approx(15.0)


def test_unsorted_duplicate_and_non_unit_are_reported_in_file_order():
    t = line(11, rate=10)
    st, q = t.stamps_ns.copy(), t.orientations_xyzw.copy()
    st[[3, 4]] = st[[4, 3]]  # one stamp earlier than the one before, at file row 4
    st[8] = st[7]  # a repeated stamp at row 8
    q[5] *= 1.01
    q[6] *= 0.0
    r = inspect_trajectory(Trajectory(t.positions, q, st, "x"))
    assert (r.not_increasing.count, r.not_increasing.first_index, r.not_increasing.first_stamp_ns) == (1, 4, st[4])
    assert (r.duplicates.count, r.duplicates.first_index) == (1, 8)
    assert (r.non_unit_quaternions.count, r.non_unit_quaternions.first_index) == (2, 5)
    assert r.max_quat_norm_error == pytest.approx(1.0)
    assert r.path_length_m == pytest.approx(1.2)  # on the sorted poses: x0 x1 x2 x4 x3 x5 ... x10
    assert r.start_ns == st.min() and r.end_ns == st.max()


def test_stamp_jitter_is_not_a_jump():
    t = line(2001, rate=300.0, speed=0.3)
    st = t.stamps_ns.copy()
    st[1000] = st[999] + 100_000  # 0.1 ms after the one before (mocap jitter), normal step
    pos = t.positions.copy()
    pos[1000, 0] = pos[999, 0] + 0.001
    assert inspect_trajectory(Trajectory(pos, t.orientations_xyzw, st)).n_jumps == 0


def test_without_stamps_jumps_compare_steps():
    pos = np.zeros((100, 3))
    pos[:, 0] = np.arange(100) * 0.1
    pos[60:, 2] += 5.0
    r = inspect_trajectory(Trajectory(pos))
    assert not r.has_stamps and r.duration_s is None and r.rate_hz is None
    assert r.n_jumps == 1 and r.jumps[0].index == 60 and r.jumps[0].stamp_ns is None
    assert r.usual_speed == pytest.approx(0.1)


@pytest.mark.filterwarnings("ignore::slameval.SlamevalWarning")  # the readers' notes on fr2 / V102 duplicates
def test_real_files_have_no_false_jumps(real):
    names = ["fr2_desk_groundtruth.txt", "fr2_desk_ORB.txt", "freiburg1_xyz-groundtruth.txt",
             "freiburg1_xyz-rgbdslam.txt", "V102_groundtruth.csv", "V102.txt", "georeferenced.tum",
             "rpg_MH_04/stamped_traj_estimate0.txt"]
    for name in names:
        r = inspect_trajectory(read_trajectory(real(name)))
        assert r.n_jumps == 0, (name, r.jumps)
    kitti = read_trajectory(real("KITTI_00_gt.txt"), times=real("KITTI_00_gt_times.txt"))
    assert inspect_trajectory(kitti).n_jumps == 0


def test_real_glitch_in_mh04_ground_truth(real):
    t = read_trajectory(real("rpg_MH_04/stamped_groundtruth.txt"))
    r = inspect_trajectory(t)
    assert r.n_jumps == 1
    j = r.jumps[0]
    assert (j.kind, j.index, j.stamp_ns) == ("translation", 9001, 1403638173945096970)
    assert j.size == pytest.approx(np.linalg.norm(t.positions[9001] - t.positions[9000]))
    assert j.ratio > 10


@pytest.mark.filterwarnings("ignore::slameval.SlamevalWarning")  # the reader's note on the repeated stamps
def test_duplicates_counted_as_numpy_does(synthetic, tmp_path):
    rows = open(synthetic("tum_estimate.txt")).read().splitlines()
    for i in (40, 41, 120):  # three poses repeat the stamp before (two in a row), as V1_02's estimate has
        rows[i] = rows[i - 1].split()[0] + " " + rows[i].split(" ", 1)[1]
    path = tmp_path / "dup.txt"
    path.write_text("\n".join(rows) + "\n")
    raw = np.loadtxt(path, comments="#")
    r = inspect_trajectory(read_trajectory(str(path)))
    assert r.duplicates.count == int((np.diff(raw[:, 0]) == 0).sum()) == 3
    assert r.duplicates.first_index == 40
    assert r.n_poses == raw.shape[0] == 200


# ------------------------------------------------------------------------- info CLI


def test_info_bag_json(synthetic, capsys):
    pytest.importorskip("rosbags")
    bag = synthetic("poses.bag")
    code, out, _ = run_cli(["info", bag, "--json"], capsys)
    assert code == 0
    d = json.loads(out)
    assert d["format"] == "bag"
    assert {t["name"]: (t["count"], t["reads"]) for t in d["topics"]} == {
        "groundtruth": (121, "pose"), "estimate": (60, "pose"), "/tf": (60, "tf"), "/tf_static": (1, "tf")}
    got = {t["topic"]: t["info"] for t in d["trajectories"]}
    assert {k: v["n_poses"] for k, v in got.items()} == {"groundtruth": 121, "estimate": 60}
    gt = read_trajectory(bag, topic="groundtruth")
    assert got["groundtruth"]["start_ns"] == gt.stamps_ns[0] and got["groundtruth"]["end_ns"] == gt.stamps_ns[-1]
    assert got["groundtruth"]["path_length_m"] == pytest.approx(gt.path_length(), rel=1e-12)
    assert got["groundtruth"]["ok"]


def test_info_topics_only_and_tf_tree(synthetic, capsys):
    pytest.importorskip("rosbags")
    code, out, _ = run_cli(["info", synthetic("poses.mcap"), "--topics", "--json"], capsys)
    d = json.loads(out)
    assert code == 0 and "trajectories" not in d
    assert [(t["name"], t["type"], t["count"]) for t in d["topics"]] == [
        ("/amcl_pose", "geometry_msgs/msg/PoseWithCovarianceStamped", 24), ("/odom", "nav_msgs/msg/Odometry", 49)]
    bag = synthetic("poses.bag")
    code, out, _ = run_cli(["info", bag, "--json"], capsys)
    tf = json.loads(out)["tf"][0]
    assert tf["frames"] == ["base_link", "camera", "odom"]
    edges = {(e["parent"], e["child"]): (e["static"], e["count"]) for e in tf["edges"]}
    assert edges == {("odom", "base_link"): (False, 60), ("base_link", "camera"): (True, 1)}
    code, out, _ = run_cli(["info", bag], capsys)
    assert "odom\n    base_link  (60 transforms, 5 Hz)\n      camera  (static)" in out.replace("  odom", "odom", 1)
    code, out, _ = run_cli(["info", bag, "--topic", "/tf:odom.camera", "--json"], capsys)
    t = json.loads(out)["trajectories"][0]
    assert t["topic"] == "/tf:odom.camera" and t["info"]["n_poses"] == 60


def test_info_text_checks_and_strict(tmp_path, capsys):
    t = line(201, rate=20)
    rows = np.hstack([t.stamps_ns[:, None] / 1e9, t.positions, t.orientations_xyzw])
    rows[120, 2] += 3.0  # a jump there and back
    rows[50, 0], rows[51, 0] = rows[51, 0], rows[50, 0]
    rows[60, 4:8] *= 1.1
    bad = tmp_path / "bad.txt"
    np.savetxt(bad, rows, fmt="%.9f")
    code, out, _ = run_cli(["info", str(bad), "--strict"], capsys)
    assert code == 1
    assert "1 stamp(s) earlier than the one before (first: pose #52 at 1002.500000000 s)" in out
    assert "1 quaternion(s) not of unit norm" in out and "pose #61" in out
    assert "2 jump(s)" in out and "pose #121 at 1006.000000000 s: translation 3" in out
    good = tmp_path / "good.txt"
    np.savetxt(good, np.hstack([t.stamps_ns[:, None] / 1e9, t.positions, t.orientations_xyzw]), fmt="%.9f")
    code, out, _ = run_cli(["info", str(good), "--strict"], capsys)
    assert code == 0 and "checks    ok" in out and "rate      20 Hz" in out
    code, out, _ = run_cli(["info", str(good), str(bad), "--json"], capsys)
    res = json.loads(out)["results"]
    assert [r["trajectories"][0]["info"]["ok"] for r in res] == [True, False]


def test_info_euroc_sees_what_the_reader_normalises(synthetic, capsys):
    code, out, _ = run_cli(["info", synthetic("euroc_groundtruth.csv"), "--json"], capsys)
    info = json.loads(out)["trajectories"][0]["info"]
    assert code == 0 and info["n_poses"] == 301 and info["rate_hz"] == pytest.approx(20.0, rel=1e-4)
    checks = info["checks"]["non_unit_quaternions"]
    assert checks["count"] == 0 and 1e-8 < checks["max_norm_error"] < 1e-5  # the file's 6-decimal quaternions


def test_info_errors(synthetic, capsys):
    est = synthetic("tum_estimate.txt")
    one_line_error(["info", est, "--topic", "/x"], capsys, r"are for bags and MCAP files")
    one_line_error(["info", est, "--jump-factor", "0"], capsys, r"--jump-factor must be > 0")


# ------------------------------------------------------------------------- convert


def test_convert_bag_to_every_format_is_lossless(synthetic, tmp_path, capsys):
    pytest.importorskip("rosbags")
    from slameval.formats.bag import read_bag_columns

    bag = synthetic("poses.bag")
    raw = read_bag_columns(bag, "bag", "groundtruth")
    for out, extra in (("gt.tum", []), ("gt.csv", []), ("gt.kitti", ["--save-times", str(tmp_path / "t.txt")])):
        code, _, err = run_cli(["convert", bag, str(tmp_path / out), "--topic", "groundtruth"] + extra, capsys)
        assert code == 0, err
    tum = read_trajectory(str(tmp_path / "gt.tum"))
    euroc = read_trajectory(str(tmp_path / "gt.csv"))
    kitti = read_trajectory(str(tmp_path / "gt.kitti"), "kitti", times=str(tmp_path / "t.txt"))
    for t in (tum, euroc, kitti):
        assert np.array_equal(t.stamps_ns, raw.stamps_ns) and np.array_equal(t.positions, raw.positions)
    assert np.array_equal(tum.orientations_xyzw, raw.quats_xyzw)
    assert np.array_equal(euroc.orientations_xyzw, raw.quats_xyzw)
    assert np.abs(kitti.orientations_xyzw - raw.quats_xyzw).max() < 1e-14  # KITTI stores matrices


def test_ape_of_converted_files_equals_ape_of_the_bag(synthetic, tmp_path, capsys):
    pytest.importorskip("rosbags")
    bag = synthetic("poses.bag")
    for topic in ("groundtruth", "estimate"):
        assert run_cli(["convert", bag, str(tmp_path / f"{topic}.tum"), "--topic", topic, "-q"], capsys)[0] == 0
    a = ape(read_trajectory(bag, topic="groundtruth"), read_trajectory(bag, topic="estimate"), align="sim3",
            sync=SyncOptions())
    b = ape(read_trajectory(str(tmp_path / "groundtruth.tum")), read_trajectory(str(tmp_path / "estimate.tum")),
            align="sim3", sync=SyncOptions())
    assert a.stats.to_dict() == b.stats.to_dict()


def test_convert_tf_and_kitti_warning(synthetic, tmp_path, capsys):
    pytest.importorskip("rosbags")
    out = tmp_path / "tf.kitti"
    code, stdout, err = run_cli(["convert", synthetic("poses.bag"), str(out), "--frames", "odom", "camera"], capsys)
    assert code == 0 and "KITTI pose files have no timestamps" in err and "60 poses as kitti" in stdout
    assert len(out.read_text().splitlines()) == 60


def test_convert_positions_only(tmp_path, capsys):
    src = tmp_path / "p.txt"
    src.write_text("1.0 1 2 3\n2.0 4 5 6\n")
    one_line_error(["convert", str(src), str(tmp_path / "p.kitti")], capsys, r"has positions only: .* not kitti")
    assert run_cli(["convert", str(src), str(tmp_path / "q.txt")], capsys)[0] == 0
    assert (tmp_path / "q.txt").read_text() == "1.000000000 1.0 2.0 3.0\n2.000000000 4.0 5.0 6.0\n"


L_POSE = [1.0, -2.0, 0.5, 0.1, 0.2, -0.3, 0.9273618495495703]
R_POSE = [0.05, 0.0, -0.1, 0.5, -0.5, 0.5, -0.5]


def _unit(v):
    v = np.array(v, dtype=float)
    v[3:] /= np.linalg.norm(v[3:])
    return v


def _m(v):
    v = _unit(v)
    m = np.eye(4)
    m[:3, :3] = quat_to_matrix(v[None, 3:])[0]
    m[:3, 3] = v[:3]
    return m


def _csv(values) -> str:
    return ", ".join(repr(float(x)) for x in values)


def test_transform_file_forms():
    m = _m(L_POSE)
    forms = {
        "4x4": "\n".join(" ".join(repr(float(x)) for x in row) for row in m),
        "3x4": "# a comment\n" + ", ".join(repr(float(x)) for x in m[:3].ravel()),
        "7": " ".join(repr(float(x)) for x in _unit(L_POSE)),
        "euroc": "sensor_type: camera\nT_BS:\n  cols: 4\n  rows: 4\n  data: [" + _csv(m.ravel())
                 + "]\nrate_hz: 20\nresolution: [752, 480]\n",
        "kalibr": "cam0:\n  T_cam_imu:\n" + "".join("  - [" + _csv(row) + "]\n" for row in m)
                  + "  intrinsics: [458.6, 457.3, 367.2, 248.4]\n",
    }
    for name, text in forms.items():
        assert np.abs(parse_transform(text).matrix - m).max() < 1e-12, name
    t = parse_transform(forms["7"])
    assert np.abs(t.inverse().matrix - np.linalg.inv(m)).max() < 1e-12


@pytest.mark.parametrize("text,pattern", [
    ("1 2 3", r"got 3"),
    ("1 0 0 0 0 2 0 0 0 0 1 0", r"not a rotation"),
    ("1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 2", r"last row"),
    ("-1 0 0 0 0 1 0 0 0 0 1 0", r"reflection"),
    ("0 0 0 0 0 0 2", r"norm 2"),
    ("T_BS:\n  data: [1, 2]\n", r"T_BS does not hold a 4x4"),
])
def test_bad_transforms(text, pattern):
    with pytest.raises(SlamevalError, match=pattern):
        parse_transform(text)


def test_read_transform_inline_or_missing(tmp_path):
    assert np.allclose(read_transform("1 2 3 0 0 0 1").translation, [1, 2, 3])
    with pytest.raises(SlamevalError, match="no such transform file"):
        read_transform(str(tmp_path / "calib2.yaml"))


def test_transform_trajectory_is_left_times_pose_times_right():
    t = line(50, rate=10)
    L, R = read_transform(" ".join(map(repr, L_POSE))), read_transform(" ".join(map(repr, R_POSE)))
    got = to_matrices(transform_trajectory(t, L, R))
    want = _m(L_POSE) @ to_matrices(t) @ _m(R_POSE)
    assert np.abs(got - want).max() < 1e-12
    only_left = transform_trajectory(Trajectory(t.positions), left=L)
    assert np.abs(only_left.positions - (t.positions @ _m(L_POSE)[:3, :3].T + _m(L_POSE)[:3, 3])).max() < 1e-12
    with pytest.raises(SlamevalError, match="needs orientations"):
        transform_trajectory(Trajectory(t.positions), right=R)


def test_convert_with_transforms_and_back(synthetic, tmp_path, capsys):
    src = synthetic("euroc_groundtruth.csv")
    left, right = tmp_path / "L.txt", tmp_path / "R.yaml"
    left.write_text("\n".join(" ".join(repr(float(x)) for x in row) for row in _m(L_POSE)[:3]))
    right.write_text("T_BS:\n  cols: 4\n  rows: 4\n  data: [" + _csv(_m(R_POSE).ravel()) + "]\n")
    out, back = tmp_path / "cam.csv", tmp_path / "back.txt"
    code, _, err = run_cli(["convert", src, str(out), "--transform-left", str(left), "--transform-right", str(right)],
                           capsys)
    assert code == 0, err
    orig = read_trajectory(src)
    moved = read_trajectory(str(out))
    assert np.array_equal(moved.stamps_ns, orig.stamps_ns)
    assert np.abs(to_matrices(moved) - _m(L_POSE) @ to_matrices(orig) @ _m(R_POSE)).max() < 1e-12
    code, _, err = run_cli(["convert", str(out), str(back), "--to", "tum", "--transform-left", str(left),
                            "--invert-left", "--transform-right", str(right), "--invert-right", "--json"], capsys)
    assert code == 0, err
    again = read_trajectory(str(back))
    assert np.abs(again.positions - orig.positions).max() < 1e-12
    assert np.abs(to_matrices(again) - to_matrices(orig)).max() < 1e-12


def test_convert_errors(synthetic, tmp_path, capsys):
    src = synthetic("tum_estimate.txt")
    one_line_error(["convert", src, str(tmp_path / "o.txt"), "--transform-left", str(tmp_path / "none.txt")], capsys,
                   r"none\.txt: no such transform file")
    one_line_error(["convert", src, str(tmp_path / "o.txt"), "--transform-right", "1 2 3"], capsys,
                   r"a transform has 16 numbers")
    one_line_error(["convert", src, str(tmp_path / "o.txt"), "--save-times", "x"], capsys, r"--save-times is for")
    one_line_error(["convert", src, str(tmp_path / "o.txt"), "--invert-left"], capsys, r"need --transform-left")
    one_line_error(["convert", src, str(tmp_path / "nodir" / "o.txt")], capsys, r"folder does not exist")
