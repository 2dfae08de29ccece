"""ROS 1 / ROS 2 bags and MCAP: evo parity through bags, TF composed by hand, every message
type in every container (bags written here with rosbags' writers), the fast decoders against
rosbags' deserializer, and the one-line errors for damaged or unexpected input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rosbags")

from rosbags.rosbag1 import Writer as Writer1  # noqa: E402
from rosbags.rosbag2 import CompressionMode, StoragePlugin  # noqa: E402
from rosbags.rosbag2 import Writer as Writer2  # noqa: E402
from rosbags.typesys import Stores, get_types_from_msg, get_typestore  # noqa: E402

from slameval import SlamevalError, SyncOptions, ape, read_trajectory  # noqa: E402
from slameval.cli import main  # noqa: E402
from slameval.formats import bag as bagmod  # noqa: E402
from slameval.formats import bag_storage  # noqa: E402
from slameval.formats.bag import list_topics, read_bag_columns, read_tf_tree  # noqa: E402
from slameval.formats.bag_open import open_bag  # noqa: E402
from slameval.formats.mcap_index import read_mcap_topic  # noqa: E402
from slameval.synthetic import BAG_CAMERA  # noqa: E402

EVO = {c["id"]: c for c in json.loads((Path(__file__).parent / "data" / "expected_evo.json").read_text())["cases"]}

TS1 = get_typestore(Stores.ROS1_NOETIC)
TS1.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"))
TS2 = get_typestore(Stores.LATEST)
POSE = "geometry_msgs/msg/PoseStamped"
POSE_COV = "geometry_msgs/msg/PoseWithCovarianceStamped"
TRANSFORM = "geometry_msgs/msg/TransformStamped"
POINT = "geometry_msgs/msg/PointStamped"
ODOM = "nav_msgs/msg/Odometry"
TF = "tf2_msgs/msg/TFMessage"
IMU = "sensor_msgs/msg/Imu"


# ------------------------------------------------------------------------- hand-made geometry


def matrix(t, q) -> np.ndarray:
    """4x4 pose from translation t and quaternion q (x, y, z, w), written out independently of
    slameval.rotations."""
    x, y, z, w = np.asarray(q, dtype=float) / np.linalg.norm(q)
    m = np.eye(4)
    m[:3, :3] = [
        [w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z],
    ]
    m[:3, 3] = t
    return m


def slerp(q0, q1, a) -> np.ndarray:
    q0, q1 = np.asarray(q0, float), np.asarray(q1, float)
    if np.dot(q0, q1) < 0:
        q1 = -q1
    th = np.arccos(min(1.0, abs(float(np.dot(q0, q1)))))
    if th < 1e-12:
        return q0
    return (np.sin((1 - a) * th) * q0 + np.sin(a * th) * q1) / np.sin(th)


def same_pose(m, t, q, tol=1e-12) -> None:
    got = matrix(t, q)
    assert np.abs(got - m).max() < tol, (got, m)


# ------------------------------------------------------------------------- writing bags


def _time(ts, ns: int):
    sec, nsec = divmod(int(ns), 10**9)
    return ts.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec)


def _header(ts, ns: int, frame: str):
    cls = ts.types["std_msgs/msg/Header"]
    extra = {"seq": 7} if "seq" in cls.__dataclass_fields__ else {}
    return cls(**extra, stamp=_time(ts, ns), frame_id=frame)


def make_msg(ts, msgtype: str, ns: int, v, frame: str = "map", child: str = "base"):
    T = ts.types
    point = T["geometry_msgs/msg/Point"](x=v[0], y=v[1], z=v[2])
    vec = T["geometry_msgs/msg/Vector3"](x=v[0], y=v[1], z=v[2])
    quat = T["geometry_msgs/msg/Quaternion"](x=v[3], y=v[4], z=v[5], w=v[6]) if len(v) == 7 else None
    pose = T["geometry_msgs/msg/Pose"](position=point, orientation=quat) if quat is not None else None
    a = np.arange(36.0).reshape(6, 6) / 36
    cov = (a @ a.T + np.eye(6)).ravel()  # symmetric positive definite, as a covariance must be
    h = _header(ts, ns, frame)
    if msgtype == POSE:
        return T[POSE](header=h, pose=pose)
    if msgtype == POSE_COV:
        return T[POSE_COV](header=h, pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=cov))
    if msgtype == TRANSFORM:
        return T[TRANSFORM](header=h, child_frame_id=child,
                            transform=T["geometry_msgs/msg/Transform"](translation=vec, rotation=quat))
    if msgtype == POINT:
        return T[POINT](header=h, point=point)
    if msgtype == ODOM:
        zero = T["geometry_msgs/msg/Vector3"](x=0.5, y=0.0, z=0.0)
        twist = T["geometry_msgs/msg/Twist"](linear=zero, angular=zero)
        return T[ODOM](header=h, child_frame_id=child,
                       pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=cov),
                       twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=cov))
    if msgtype == IMU:
        q = T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)
        return T[IMU](header=h, orientation=q, orientation_covariance=np.zeros(9), angular_velocity=vec,
                      angular_velocity_covariance=np.zeros(9), linear_acceleration=vec,
                      linear_acceleration_covariance=np.zeros(9))
    raise ValueError(msgtype)


def make_tf(ts, transforms):
    """transforms: [(ns, parent, child, x y z qx qy qz qw), ...] -> a TFMessage."""
    T = ts.types
    items = []
    for ns, parent, child, v in transforms:
        vec = T["geometry_msgs/msg/Vector3"](x=v[0], y=v[1], z=v[2])
        q = T["geometry_msgs/msg/Quaternion"](x=v[3], y=v[4], z=v[5], w=v[6])
        items.append(T[TRANSFORM](header=_header(ts, ns, parent), child_frame_id=child,
                                  transform=T["geometry_msgs/msg/Transform"](translation=vec, rotation=q)))
    return T[TF](transforms=items)


def write_bag(path: Path, kind: str, topics: dict, compression=None) -> str:
    """Write ``topics`` {name: (msgtype, [(record_ns, message built for the kind's typestore)])}
    as kind 'bag' (ROS 1), 'db3' (ROS 2 sqlite3), 'mcap' (ROS 2 folder, MCAP storage) or
    'mcapfile' (the bare .mcap); returns the path to read."""
    if kind == "bag":
        path = path.with_suffix(".bag")
        with Writer1(path) as w:
            for name, (msgtype, msgs) in topics.items():
                c = w.add_connection(name, msgtype, typestore=TS1)
                for rec, m in msgs:
                    w.write(c, rec, TS1.serialize_ros1(m, msgtype))
        return str(path)
    plugin = StoragePlugin.SQLITE3 if kind == "db3" else StoragePlugin.MCAP
    w = Writer2(path, version=8, storage_plugin=plugin)
    if compression is not None:
        from rosbags.rosbag2.enums import CompressionFormat

        w.set_compression(compression, CompressionFormat.ZSTD)
    with w:
        for name, (msgtype, msgs) in topics.items():
            c = w.add_connection(name, msgtype, typestore=TS2)
            for rec, m in msgs:
                w.write(c, rec, TS2.serialize_cdr(m, msgtype))
    if kind == "mcapfile":
        return str(path / f"{path.name}.mcap")
    return str(path)


FMT = {"bag": "bag", "db3": "bag2", "mcap": "bag2", "mcapfile": "mcap"}
KINDS = ("bag", "db3", "mcap", "mcapfile")


def ts_of(kind: str):
    return TS1 if kind == "bag" else TS2


def random_poses(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    steps = rng.integers(1, 50_000_000, n).astype(np.int64)
    steps[0] = 0
    stamps = 1_600_000_000 * 10**9 + 999_999_999 + np.cumsum(steps)  # the first has nanosec 999999999
    pos = rng.normal(size=(n, 3)) * 100
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return stamps, pos, q


def run_cli(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


# ------------------------------------------------------------------------- evo parity through bags


BAG_CASES = ("bag_orb_ape_se3", "bag_sptam_ape_sim3", "mcap_amcl_vs_odom")


@pytest.mark.parametrize("case_id", BAG_CASES)
def test_ape_through_bags_equals_evo(case_id, real, reference):
    case = next(c for c in reference("evo")["cases"] if c["id"] == case_id)
    path, ref_topic, est_topic = case["files"]
    bag = real(path)
    ref = read_trajectory(bag, topic=ref_topic)
    est = read_trajectory(bag, topic=est_topic)
    method = "sim3" if "-s" in case["args"] else "se3"
    res = ape(ref, est, relation="trans", align=method, sync=SyncOptions())
    st = res.stats.to_dict()
    for k, v in case["stats"].items():
        assert st[k] == pytest.approx(v, rel=1e-9, abs=1e-12), k
    assert st["n"] == case["n_values"]


def test_ape_cli_through_bag_with_or_without_slash(synthetic, capsys):
    case = EVO["bag_ape_se3"]
    bag = synthetic("poses.bag")
    for ref_topic, est_topic in (("groundtruth", "estimate"), ("/groundtruth", "/estimate")):
        code, out, _ = run_cli(["ape", bag, bag, "--ref-topic", ref_topic, "--est-topic", est_topic,
                                "--align", "se3", "--json"], capsys)
        assert code == 0
        got = json.loads(out)
        assert got["stats"]["rmse"] == pytest.approx(case["stats"]["rmse"], rel=1e-9)
        assert got["stats"]["n"] == case["n_values"]


def test_topics_and_counts(synthetic):
    topics = {t.name: (t.msgtype, t.count, t.kind) for t in list_topics(synthetic("poses.bag"), "bag")}
    assert topics == {"groundtruth": (POSE, 121, "pose"), "estimate": (POSE, 60, "pose"), "/tf": (TF, 60, "tf"),
                      "/tf_static": (TF, 1, "tf")}
    topics = {t.name: (t.msgtype, t.count, t.kind) for t in list_topics(synthetic("poses.mcap"), "mcap")}
    assert topics == {"/odom": (ODOM, 49, "pose"), "/amcl_pose": (POSE_COV, 24, "pose")}
    assert len(read_trajectory(synthetic("poses.mcap"), topic="/odom")) == 49


@pytest.mark.parametrize("name,fmt,topic", [
    ("poses.bag", "bag", "groundtruth"), ("poses.bag", "bag", "estimate"),
    ("poses.mcap", "mcap", "/odom"), ("poses.mcap", "mcap", "/amcl_pose"),
])
def test_bulk_decoder_equals_rosbags_deserializer(name, fmt, topic, synthetic):
    path = synthetic(name)
    cols = read_bag_columns(path, fmt, topic)
    stamps, values, record = [], [], []
    with open_bag(path, fmt) as r:
        conns = [c for c in r.connections if c.topic == topic]
        for c, t, raw in r.messages(connections=conns):
            m = r.deserialize(raw, c.msgtype)
            p = m.pose.pose if hasattr(m.pose, "pose") else m.pose
            stamps.append(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec)
            record.append(t)
            values.append([p.position.x, p.position.y, p.position.z, p.orientation.x, p.orientation.y,
                           p.orientation.z, p.orientation.w])
    v = np.array(values)
    assert np.array_equal(cols.stamps_ns, np.array(stamps, dtype=np.int64))
    assert np.array_equal(cols.positions, v[:, :3]) and np.array_equal(cols.quats_xyzw, v[:, 3:])
    rec = read_bag_columns(path, fmt, topic, use_record_time=True)
    assert np.array_equal(rec.stamps_ns, np.array(record, dtype=np.int64))


# ------------------------------------------------------------------------- TF, the fixture bag


def test_tf_of_the_fixture_bag_composed_by_hand(synthetic):
    """poses.bag carries its estimate also as TF odom -> base_link, beside a static
    base_link -> camera: the TF chains are the pose topic, and it times the camera offset."""
    bag = synthetic("poses.bag")
    est = read_trajectory(bag, topic="estimate")
    base = read_trajectory(bag, topic="/tf:odom.base_link")
    assert np.array_equal(base.stamps_ns, est.stamps_ns) and np.array_equal(base.positions, est.positions)
    assert np.abs(base.orientations_xyzw - est.orientations_xyzw).max() < 1e-15
    cam = read_trajectory(bag, frames=("odom", "camera"))
    fixed = matrix(BAG_CAMERA[:3], BAG_CAMERA[3:])
    assert np.array_equal(cam.stamps_ns, est.stamps_ns)
    for i in range(len(est)):
        same_pose(matrix(est.positions[i], est.orientations_xyzw[i]) @ fixed, cam.positions[i],
                  cam.orientations_xyzw[i])
    back = read_trajectory(bag, topic="/tf:camera.odom")
    same_pose(np.linalg.inv(matrix(est.positions[7], est.orientations_xyzw[7]) @ fixed), back.positions[7],
              back.orientations_xyzw[7])


# ------------------------------------------------------------------------- TF, real recordings


def _raw_tf(path: str, fmt: str):
    """{(parent, child): [(stamp_ns, 4x4), ...]} and the static ones, straight from rosbags."""
    dyn, static = {}, {}
    with open_bag(path, fmt) as r:
        for c, _, raw in r.messages():
            if c.msgtype != TF:
                continue
            for tr in r.deserialize(raw, c.msgtype).transforms:
                t, q = tr.transform.translation, tr.transform.rotation
                item = (tr.header.stamp.sec * 10**9 + tr.header.stamp.nanosec,
                        matrix([t.x, t.y, t.z], [q.x, q.y, q.z, q.w]), [t.x, t.y, t.z], [q.x, q.y, q.z, q.w])
                key = (tr.header.frame_id.lstrip("/"), tr.child_frame_id.lstrip("/"))
                (static if c.topic == "/tf_static" else dyn).setdefault(key, []).append(item)
    return dyn, static


@pytest.mark.parametrize("name,fmt", [("tf_example.bag", "bag"), ("tf_example", "bag2")])
def test_tf_example_composed_by_hand(name, fmt, real):
    path = real(name)
    dyn, static = _raw_tf(path, fmt)
    assert set(dyn) == {("odom", "base_footprint")} and set(static) == {("base_footprint", "base_link")}
    fixed = static[("base_footprint", "base_link")][-1][1]
    moving = sorted(dyn[("odom", "base_footprint")], key=lambda x: x[0])
    traj = read_trajectory(path, topic="/tf:odom.base_link")
    assert len(traj) == len(moving) == 517
    assert np.array_equal(traj.stamps_ns, np.array([m[0] for m in moving], dtype=np.int64))
    for i, (_, m, _, _) in enumerate(moving):
        same_pose(m @ fixed, traj.positions[i], traj.orientations_xyzw[i])
    inv = read_trajectory(path, frames=("base_link", "odom"))
    for i, (_, m, _, _) in enumerate(moving):
        same_pose(np.linalg.inv(m @ fixed), inv.positions[i], inv.orientations_xyzw[i])


def test_tf_example_ros1_equals_ros2(real):
    a = read_trajectory(real("tf_example.bag"), topic="/tf:odom.base_link")
    b = read_trajectory(real("tf_example"), topic="tf:odom.base_link")
    assert np.array_equal(a.stamps_ns, b.stamps_ns)
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.orientations_xyzw, b.orientations_xyzw)


def test_tf_nav2_interpolates_map_to_odom_by_hand(real):
    path = real("nav2_turtlebot.mcap")
    dyn, _ = _raw_tf(path, "mcap")
    map_odom = sorted(dyn[("map", "odom")], key=lambda x: x[0])
    odom_base = sorted(dyn[("odom", "base_link")], key=lambda x: x[0])
    s_mo = np.array([m[0] for m in map_odom])
    traj = read_trajectory(path, topic="/tf:map.base_link")
    expected = [t for t in odom_base if s_mo[0] <= t[0] <= s_mo[-1]]
    assert np.array_equal(traj.stamps_ns, np.array([t[0] for t in expected], dtype=np.int64))
    for i, (t, m_ob, _, _) in enumerate(expected):
        j = int(np.searchsorted(s_mo, t, side="right")) - 1
        if s_mo[j] == t:
            m_mo = map_odom[j][1]
        else:
            a = (t - s_mo[j]) / (s_mo[j + 1] - s_mo[j])
            tr = (1 - a) * np.array(map_odom[j][2]) + a * np.array(map_odom[j + 1][2])
            m_mo = matrix(tr, slerp(map_odom[j][3], map_odom[j + 1][3], a))
        same_pose(m_mo @ m_ob, traj.positions[i], traj.orientations_xyzw[i], tol=1e-9)


def test_tf_nav2_static_chain_by_hand(real):
    path = real("nav2_turtlebot.mcap")
    dyn, static = _raw_tf(path, "mcap")
    chain = [("base_link", "shell_link"), ("shell_link", "oakd_camera_bracket"), ("oakd_camera_bracket", "oakd_link"),
             ("oakd_link", "oakd_rgb_camera_frame"), ("oakd_rgb_camera_frame", "oakd_rgb_camera_optical_frame")]
    fixed = np.eye(4)
    for edge in chain:
        fixed = fixed @ static[edge][-1][1]
    odom_base = sorted(dyn[("odom", "base_link")], key=lambda x: x[0])
    traj = read_trajectory(path, frames=("odom", "oakd_rgb_camera_optical_frame"))
    assert len(traj) == len(odom_base)
    for i in (0, 1, len(odom_base) // 2, len(odom_base) - 1):
        same_pose(odom_base[i][1] @ fixed, traj.positions[i], traj.orientations_xyzw[i])
    tree = read_tf_tree(path, "mcap")
    assert len(tree.frames) == 34 and not tree.conflicts
    assert tree.edges["odom"].parent == "map" and not tree.edges["odom"].static
    assert tree.edges["shell_link"].static


# ------------------------------------------------------------------------- every type, every container


TYPES = (POSE, POSE_COV, TRANSFORM, POINT, ODOM)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("msgtype", TYPES)
@pytest.mark.parametrize("frames", ["same", "varied"])
def test_every_type_in_every_container(kind, msgtype, frames, tmp_path):
    n = 40
    stamps, pos, q = random_poses(n)
    ts = ts_of(kind)
    names = ["", "a", "ab", "abc", "abcd", "abcde", "abcdef", "abcdefg", "abcdefgh"]
    msgs = []
    for i in range(n):
        v = list(pos[i]) + ([] if msgtype == POINT else list(q[i]))
        frame = "odom" if frames == "same" else names[i % len(names)]
        child = "base_link" if frames == "same" else names[(3 * i) % len(names)]
        msgs.append((int(stamps[i]) + 1000, make_msg(ts, msgtype, int(stamps[i]), v, frame, child)))
    path = write_bag(tmp_path / "rec", kind, {"/pose": (msgtype, msgs)})
    for topic in ("/pose", "pose"):
        traj = read_trajectory(path, FMT[kind], topic=topic)
        assert np.array_equal(traj.stamps_ns, stamps)
        assert np.array_equal(traj.positions, pos)
        if msgtype == POINT:
            assert traj.orientations_xyzw is None
        else:
            assert np.abs(traj.orientations_xyzw - q).max() < 1e-15
    rec = read_trajectory(path, FMT[kind], topic="/pose", use_record_time=True)
    assert np.array_equal(rec.stamps_ns, stamps + 1000)


@pytest.mark.parametrize("kind", KINDS)
def test_fast_paths_equal_full_deserializer(kind, tmp_path, monkeypatch):
    stamps, pos, q = random_poses(300, seed=3)
    ts = ts_of(kind)
    msgs = [(int(s), make_msg(ts, ODOM, int(s), list(p) + list(r), "odom" if i % 7 else "o", "base"))
            for i, (s, p, r) in enumerate(zip(stamps, pos, q))]
    path = write_bag(tmp_path / "rec", kind, {"/odom": (ODOM, msgs)})
    fast = read_bag_columns(path, FMT[kind], "/odom")
    monkeypatch.setattr(bagmod, "standard_definition", lambda reader, msgtype: False)
    monkeypatch.setattr(bag_storage, "_storage_files", lambda reader: None)
    slow = read_bag_columns(path, FMT[kind], "/odom")
    assert np.array_equal(fast.stamps_ns, slow.stamps_ns) and np.array_equal(fast.positions, slow.positions)
    assert np.array_equal(fast.quats_xyzw, slow.quats_xyzw)
    assert (fast.frame_id, fast.child_frame_id) == ("o", "base")


@pytest.mark.parametrize("mode", [CompressionMode.STORAGE, CompressionMode.MESSAGE, CompressionMode.FILE])
def test_compressed_ros2_bags(mode, tmp_path):
    stamps, pos, q = random_poses(200, seed=5)
    msgs = [(int(s), make_msg(TS2, POSE, int(s), list(p) + list(r))) for s, p, r in zip(stamps, pos, q)]
    path = write_bag(tmp_path / "rec", "mcap", {"/pose": (POSE, msgs)}, compression=mode)
    traj = read_trajectory(path, "bag2", topic="/pose")
    assert np.array_equal(traj.stamps_ns, stamps) and np.array_equal(traj.positions, pos)


def test_mcap_index_reader_matches_rosbags(synthetic):
    path = synthetic("poses.mcap")
    with open_bag(path, "mcap") as r:
        kind, files = bag_storage._storage_files(r)
        assert kind == "mcap"
        for topic in ("/odom", "/amcl_pose"):
            fast = read_mcap_topic(files, topic)
            conns = [c for c in r.connections if c.topic == topic]
            raws = [(t, raw) for _, t, raw in r.messages(connections=conns)]
            assert len(fast) == len(raws)
            assert np.array_equal(fast.rec, np.array([t for t, _ in raws], dtype=np.int64))
            assert all(fast.raw(i) == raw for i, (_, raw) in enumerate(raws))


def test_all_zero_header_stamps_suggest_record_time(tmp_path):
    msgs = [(10**9 * (i + 1), make_msg(TS2, POSE, 0, [i, 0, 0, 0, 0, 0, 1])) for i in range(5)]
    path = write_bag(tmp_path / "rec", "mcapfile", {"/pose": (POSE, msgs)})
    with pytest.raises(SlamevalError, match="`use_record_time`"):
        read_trajectory(path, topic="/pose")
    traj = read_trajectory(path, topic="/pose", use_record_time=True)
    assert traj.stamps_ns.tolist() == [10**9 * (i + 1) for i in range(5)]


def test_non_unit_quaternions_and_unsorted_stamps_warn(tmp_path):
    msgs = [(10**9, make_msg(TS2, POSE, 2 * 10**9, [0, 0, 0, 0, 0, 0, 1.01])),
            (2 * 10**9, make_msg(TS2, POSE, 1 * 10**9, [1, 0, 0, 0, 0, 0, 1]))]
    path = write_bag(tmp_path / "rec", "db3", {"/pose": (POSE, msgs)})
    with pytest.warns(UserWarning) as rec:
        traj = read_trajectory(path, topic="/pose")
    text = " ".join(str(w.message) for w in rec)
    assert "not of unit norm" in text and "sorted" in text
    assert traj.stamps_ns.tolist() == [10**9, 2 * 10**9]
    assert traj.positions[:, 0].tolist() == [1.0, 0.0]
    assert np.allclose(np.linalg.norm(traj.orientations_xyzw, axis=1), 1.0)


def test_single_pose_topic_is_picked_without_a_topic(tmp_path):
    msgs = [(10**9 * (i + 1), make_msg(TS1, POSE, 10**9 * (i + 1), [i, 0, 0, 0, 0, 0, 1])) for i in range(3)]
    imu = [(10**9, make_msg(TS1, IMU, 10**9, [0, 0, 0]))]
    path = write_bag(tmp_path / "rec", "bag", {"/pose": (POSE, msgs), "/imu": (IMU, imu)})
    got = read_trajectory(path)  # the pose topic's three poses, not the IMU's message
    assert got.stamps_ns.tolist() == [10**9, 2 * 10**9, 3 * 10**9] and got.positions[:, 0].tolist() == [0, 1, 2]


# ------------------------------------------------------------------------- TF, synthetic


def _tf_bag(tmp_path, kind, extra=()):
    """world -> odom at 5 Hz, odom -> base at 20 Hz, base -> cam static; ``extra`` transforms in
    one more /tf message."""
    ts = ts_of(kind)
    rng = np.random.default_rng(7)
    t0 = 1_000 * 10**9
    tf_msgs, truth = [], {}
    for i in range(21):  # world -> odom, 0 .. 4 s
        ns = t0 + i * 200_000_000
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        v = list(rng.normal(size=3)) + list(q)
        truth.setdefault("wo", []).append((ns, v))
        tf_msgs.append((ns, make_tf(ts, [(ns, "world", "odom", v)])))
    for i in range(100):  # odom -> base, from 0.525 s (inside and outside the world -> odom span)
        ns = t0 + 25_000_000 + i * 50_000_000
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        v = list(rng.normal(size=3)) + list(q)
        truth.setdefault("ob", []).append((ns, v))
        tf_msgs.append((ns, make_tf(ts, [(ns, "/odom", "base", v)])))
    if extra:
        tf_msgs.append((t0, make_tf(ts, list(extra))))
    cam = [0.1, 0.2, 0.3, 0.5, -0.5, 0.5, -0.5]
    static = [(t0, make_tf(ts, [(t0, "base", "cam", cam)]))]
    tf_msgs.sort(key=lambda x: x[0])
    path = write_bag(tmp_path / "tf", kind, {"/tf": (TF, tf_msgs), "/tf_static": (TF, static)})
    return path, truth, cam


@pytest.mark.parametrize("kind", KINDS)
def test_tf_synthetic_chain_interpolated_by_hand(kind, tmp_path):
    path, truth, cam = _tf_bag(tmp_path, kind)
    traj = read_trajectory(path, FMT[kind], topic="/tf:world.cam")
    wo = truth["wo"]
    s_wo = np.array([s for s, _ in wo])
    expect = [(s, v) for s, v in truth["ob"] if s_wo[0] <= s <= s_wo[-1]]
    assert traj.stamps_ns.tolist() == [s for s, _ in expect]
    for i, (s, v) in enumerate(expect):
        j = int(np.searchsorted(s_wo, s, side="right")) - 1
        a = (s - s_wo[j]) / (s_wo[j + 1] - s_wo[j]) if s != s_wo[j] else 0.0
        k = min(j + 1, len(wo) - 1)
        tr = (1 - a) * np.array(wo[j][1][:3]) + a * np.array(wo[k][1][:3])
        m = matrix(tr, slerp(wo[j][1][3:], wo[k][1][3:], a)) @ matrix(v[:3], v[3:]) @ matrix(cam[:3], cam[3:])
        same_pose(m, traj.positions[i], traj.orientations_xyzw[i])
    # from the camera up to odom: inverse edges only, odom -> base's own stamps
    up = read_trajectory(path, FMT[kind], frames=("cam", "odom"))
    assert len(up) == 100
    s, v = truth["ob"][10]
    same_pose(np.linalg.inv(matrix(v[:3], v[3:]) @ matrix(cam[:3], cam[3:])), up.positions[10],
              up.orientations_xyzw[10])
    # static only: one pose
    fixed = read_trajectory(path, FMT[kind], frames=("base", "cam"))
    assert len(fixed) == 1
    same_pose(matrix(cam[:3], cam[3:]), fixed.positions[0], fixed.orientations_xyzw[0])


def test_tf_errors(tmp_path):
    path, _, _ = _tf_bag(tmp_path, "mcapfile", extra=[(0, "other", "cam", [0, 0, 0, 0, 0, 0, 1])])
    with pytest.raises(SlamevalError, match=r"'nowhere' is not in the tree; frames: base, cam, odom, other, world"):
        read_trajectory(path, topic="/tf:world.nowhere")
    with pytest.raises(SlamevalError, match="more than one parent"):
        read_trajectory(path, frames=("world", "cam"))
    with pytest.raises(SlamevalError, match="TF topic: give the frames"):
        read_trajectory(path, topic="/tf")
    with pytest.raises(SlamevalError, match="not a TF topic|no topic"):
        read_trajectory(path, topic="/nope:world.odom")
    assert len(read_trajectory(path, frames=("world", "odom"))) == 21


def test_tf_disconnected_and_disjoint(tmp_path):
    ts = TS2
    a = [(10**9 * i, make_tf(ts, [(10**9 * i, "a", "b", [i, 0, 0, 0, 0, 0, 1])])) for i in range(1, 4)]
    b = [(10**9 * i, make_tf(ts, [(10**9 * i, "b", "c", [i, 0, 0, 0, 0, 0, 1])])) for i in range(5, 8)]
    c = [(10**9, make_tf(ts, [(10**9, "x", "y", [0, 0, 0, 0, 0, 0, 1])]))]
    path = write_bag(tmp_path / "tf", "db3", {"/tf": (TF, sorted(a + b + c, key=lambda x: x[0]))})
    with pytest.raises(SlamevalError, match="different trees"):
        read_trajectory(path, topic="/tf:a.y")
    with pytest.raises(SlamevalError, match="never overlap in time"):
        read_trajectory(path, topic="/tf:a.c")


# ------------------------------------------------------------------------- errors: one line, exit 2


def _pose_bag(tmp_path, kind, n=2000):
    stamps, pos, q = random_poses(n, seed=11)
    ts = ts_of(kind)
    msgs = [(int(s), make_msg(ts, POSE, int(s), list(p) + list(r))) for s, p, r in zip(stamps, pos, q)]
    imu = [(int(stamps[0]), make_msg(ts, IMU, 0, [0, 0, 0]))]
    return write_bag(tmp_path / "rec", kind, {"/pose": (POSE, msgs), "/imu": (IMU, imu)})


def _one_line_error(argv, capsys, pattern):
    code, out, err = run_cli(argv, capsys)
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("slameval: error: "), err
    assert "Traceback" not in err
    import re

    assert re.search(pattern, lines[0]), lines[0]


def _file_of(path: str, kind: str) -> Path:
    p = Path(path)
    return p if p.is_file() else next(p.glob("*.db3" if kind == "db3" else "*.mcap"))


@pytest.mark.parametrize("kind", KINDS)
def test_truncated_bag_is_one_line_exit_2(kind, tmp_path, capsys):
    path = _pose_bag(tmp_path, kind)
    f = _file_of(path, kind)
    data = f.read_bytes()
    f.chmod(0o644)
    f.write_bytes(data[: len(data) // 2])
    _one_line_error(["info", path, "--topic", "/pose"], capsys, r"truncated or corrupt|cannot be decoded")


@pytest.mark.parametrize("kind", ["bag", "mcapfile", "db3"])
def test_corrupt_bag_is_one_line_exit_2(kind, tmp_path, capsys):
    path = _pose_bag(tmp_path, kind)
    f = _file_of(path, kind)
    data = bytearray(f.read_bytes())
    data[: len(data) // 2] = bytes(len(data) // 2)  # zero the first half: headers, index, records
    f.write_bytes(bytes(data))
    _one_line_error(["ape", path, path, "--ref-topic", "/pose", "--est-topic", "/pose"], capsys,
                    r"truncated or corrupt|cannot be decoded")


def test_garbage_and_empty_files(tmp_path, capsys):
    (tmp_path / "x.bag").write_bytes(b"not a bag at all" * 10)
    (tmp_path / "y.mcap").write_bytes(b"")
    _one_line_error(["info", str(tmp_path / "x.bag")], capsys, r"x\.bag: cannot read the ROS 1 bag")
    _one_line_error(["info", str(tmp_path / "y.mcap")], capsys, r"y\.mcap: cannot read the MCAP file")
    _one_line_error(["info", str(tmp_path / "missing.bag")], capsys, r"missing\.bag: no such file")


def test_truncated_bag_in_a_subprocess_has_no_traceback(tmp_path):
    path = _pose_bag(tmp_path, "mcapfile")
    f = Path(path)
    f.write_bytes(f.read_bytes()[:5000])
    argv = ["convert", path, str(tmp_path / "o.tum"), "--topic", "/pose"]
    p = subprocess.run([sys.executable, "-c", f"import sys; from slameval.cli import main; sys.exit(main({argv!r}))"],
                       capture_output=True, text=True)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and "cannot read the MCAP file" in p.stderr


@pytest.mark.parametrize("kind", ["bag", "mcapfile"])
def test_unknown_topic_lists_topics(kind, tmp_path, capsys):
    path = _pose_bag(tmp_path, kind, n=5)
    _one_line_error(["ape", path, path, "--ref-topic", "/nope", "--est-topic", "/pose"], capsys,
                    r"no topic '/nope'; topics: /imu \(sensor_msgs/Imu, 1\), /pose \(geometry_msgs/PoseStamped, 5\)")


def test_unsupported_type_says_what_is_read(tmp_path, capsys):
    path = _pose_bag(tmp_path, "db3", n=5)
    _one_line_error(["convert", path, str(tmp_path / "o.tum"), "--topic", "/imu"], capsys,
                    r"topic /imu has type sensor_msgs/Imu, which slameval does not read; it reads "
                    r"geometry_msgs/PoseStamped, .*nav_msgs/Odometry.*TF")


def test_tf_frame_not_in_tree_lists_frames(tmp_path, capsys):
    path, _, _ = _tf_bag(tmp_path, "bag")
    _one_line_error(["info", path, "--frames", "world", "base_link"], capsys,
                    r"TF frame 'base_link' is not in the tree; frames: base, cam, odom, world")


def test_several_pose_topics_need_a_topic(tmp_path, capsys):
    stamps, pos, q = random_poses(3)
    a = [(int(s), make_msg(TS2, POSE, int(s), list(p) + list(r))) for s, p, r in zip(stamps, pos, q)]
    path = write_bag(tmp_path / "rec", "mcapfile", {"/a": (POSE, a), "/b": (POSE, a)})
    _one_line_error(["ape", path, path], capsys, r"several pose topics: name one \(--ref-topic / --est-topic\)")


def test_missing_rosbags_says_the_pip_command(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "rosbags.highlevel", None)  # import fails
    (tmp_path / "a.bag").write_bytes(b"x")
    with pytest.raises(SlamevalError, match=r"pip install 'slameval\[bag\]'"):
        read_trajectory(str(tmp_path / "a.bag"), topic="/pose")


def test_rosbags_is_imported_only_for_bags(synthetic):
    code = ("import sys; from slameval.cli import main; "
            f"main(['ape', {synthetic('tum_groundtruth.txt')!r}, {synthetic('tum_estimate.txt')!r}, '--json']); "
            "sys.stderr.write(str('rosbags' in sys.modules))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert p.stderr.strip().endswith("False"), p.stderr
