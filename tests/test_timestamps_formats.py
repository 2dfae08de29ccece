"""Exact timestamps, readers, writers and the one-line errors for bad files."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from slameval import SlamevalError, Trajectory, read_trajectory, write_trajectory
from slameval.core.timestamps import ns_to_seconds_text, parse_seconds_ns
from slameval.formats import detect_format


@pytest.mark.parametrize(
    "text, ns",
    [
        (b"1305031910.771502", 1305031910771502000),
        (b"1.403715529112143517e+09", 1403715529112143517),
        (b"1403638158.1950969696", 1403638158195096970),  # 10 digits: rounded half up
        (b"-1.5", -1500000000),
        (b"12", 12000000000),
        (b"+3.25E-1", 325000000),
        (b"0.0000000005", 1),
    ],
)
def test_decimal_seconds_parse_exactly(text, ns):
    got, ok = parse_seconds_ns(np.array([text]))
    assert ok[0] and got[0] == ns


@pytest.mark.parametrize("text", [b"abc", b"1.2.3", b"1e", b"--1", b"1e99", b"", b"1,5"])
def test_malformed_stamps_are_flagged(text):
    _, ok = parse_seconds_ns(np.array([text]))
    assert not ok[0]


@given(st.integers(min_value=-9_000_000_000 * 10**9, max_value=9_000_000_000 * 10**9))
def test_ns_text_round_trip(ns):
    text = ns_to_seconds_text(np.array([ns], dtype=np.int64))[0]
    got, ok = parse_seconds_ns(np.array([text.encode()]))
    assert ok[0] and got[0] == ns


def _random_traj(rng, n, stamps=True):
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    s = (1_600_000_000 * 10**9 + np.cumsum(rng.integers(1, 10**8, size=n))).astype(np.int64) if stamps else None
    return Trajectory(rng.normal(scale=100, size=(n, 3)), q, s, "t")


@settings(max_examples=25, deadline=None)
@given(st.integers(min_value=1, max_value=50), st.integers(min_value=0, max_value=2**32 - 1))
def test_tum_and_euroc_round_trip_exactly(tmp_path_factory, n, seed):
    rng = np.random.default_rng(seed)
    traj = _random_traj(rng, n)
    for fmt, name in (("tum", "t.txt"), ("euroc", "t.csv")):
        path = str(tmp_path_factory.mktemp("rt") / name)
        write_trajectory(path, traj, fmt)
        back = read_trajectory(path, fmt)
        assert np.array_equal(back.stamps_ns, traj.stamps_ns)
        assert np.array_equal(back.positions, traj.positions)
        assert np.array_equal(back.orientations_xyzw, traj.orientations_xyzw)


@settings(max_examples=25, deadline=None)
@given(st.integers(min_value=1, max_value=50), st.integers(min_value=0, max_value=2**32 - 1))
def test_kitti_round_trip_exactly(tmp_path_factory, n, seed):
    rng = np.random.default_rng(seed)
    path = str(tmp_path_factory.mktemp("rt") / "k.txt")
    write_trajectory(path, _random_traj(rng, n, stamps=False), "kitti")
    first = read_trajectory(path, "kitti")
    path2 = path + "2"
    write_trajectory(path2, first, "kitti")
    second = read_trajectory(path2, "kitti")
    assert open(path).read() == open(path2).read()
    assert np.array_equal(first.positions, second.positions)
    assert np.array_equal(first.rotation_matrices, second.rotation_matrices)


def test_fixture_files_are_detected_and_read(synthetic):
    assert detect_format(synthetic("tum_groundtruth.txt")) == "tum"
    assert detect_format(synthetic("kitti_groundtruth.txt")) == "kitti"
    assert detect_format(synthetic("euroc_groundtruth.csv")) == "euroc"
    v = read_trajectory(synthetic("euroc_groundtruth.csv"))
    assert len(v) == 301 and v.stamps_ns[0] == 1403715523999998387
    # EuRoC stores w first: 0.920848,0.011624,0.004919,0.389718 -> x y z w
    np.testing.assert_allclose(v.orientations_xyzw[0], np.array([0.011624, 0.004919, 0.389718, 0.920848])
                               / np.linalg.norm([0.920848, 0.011624, 0.004919, 0.389718]))
    k = read_trajectory(synthetic("kitti_groundtruth.txt"))
    assert k.stamps_ns is None and len(k) == 260
    assert np.abs(np.linalg.det(k.rotation_matrices) - 1).max() < 1e-5
    kt = read_trajectory(synthetic("kitti_groundtruth.txt"), times=synthetic("kitti_times.txt"))
    assert kt.stamps_ns[1] == 103756000
    tum = read_trajectory(synthetic("tum_groundtruth.txt"))  # two comment lines first
    assert len(tum) == 381 and tum.stamps_ns[0] == 1700000000 * 10**9
    assert tum.stamps_ns[1] - tum.stamps_ns[0] == 50_000_000


def test_positions_only_tum(tmp_path):
    p = tmp_path / "gnss.txt"
    p.write_text("# t x y z\n1.0 1 2 3\n2.0 4 5 6\n")
    t = read_trajectory(str(p))
    assert not t.has_orientations and t.positions.tolist() == [[1, 2, 3], [4, 5, 6]]
    with pytest.raises(SlamevalError, match="positions only"):
        t.require_orientations("--relation rot")


def test_commas_and_header_line(tmp_path):
    p = tmp_path / "est.txt"
    p.write_text("timestamp,x,y,z,qx,qy,qz,qw\n1.5,1,2,3,0,0,0,1\n2.5,1,2,3,0,0,0,1\n")
    t = read_trajectory(str(p))
    assert t.stamps_ns.tolist() == [1_500_000_000, 2_500_000_000]


def test_unit_quaternion_fixups(tmp_path):
    p = tmp_path / "q.txt"
    p.write_text("1 0 0 0 0 0 0 2\n2 0 0 0 0 0 0 1\n")
    with pytest.warns(UserWarning, match=r"q.txt:1: 1 quaternion\(s\) not of unit norm"):
        t = read_trajectory(str(p))
    assert t.orientations_xyzw[0].tolist() == [0, 0, 0, 1]


def test_unsorted_and_duplicate_stamps(tmp_path):
    p = tmp_path / "s.txt"
    p.write_text("2 1 0 0 0 0 0 1\n1 0 0 0 0 0 0 1\n3 2 0 0 0 0 0 1\n3 9 0 0 0 0 0 1\n")
    with pytest.warns(UserWarning) as rec:
        t = read_trajectory(str(p))
    msgs = [str(w.message) for w in rec]
    assert any("s.txt:2: 1 timestamp(s) earlier" in m for m in msgs)
    assert any("repeat the timestamp before; kept" in m for m in msgs)
    assert t.positions[:, 0].tolist() == [0, 1, 2, 9]
    with pytest.warns(UserWarning):
        d = read_trajectory(str(p), duplicates="first")
    assert d.positions[:, 0].tolist() == [0, 1, 2]


@pytest.mark.parametrize(
    "content, message",
    [
        ("1 2 3 4 5 6 7 8\n1 2 3\n", r"bad.txt:2: 3 columns, a TUM row has 8 or 4"),
        ("# c\n1 2 3 4 5 6 7 8\n2 2 x 4 5 6 7 8\n", r"bad.txt:3: column 3: 'x' is not a number"),
        ("1 2 3 4 5 6 7 8\n2 nan 3 4 5 6 7 8\n", r"bad.txt:2: column 2 is not a finite number"),
        ("1 2 3 4 0 0 0 0\n", r"bad.txt:1: quaternion has zero norm"),
        ("", r"bad.txt: no data rows"),
        ("# only\n# comments\n", r"bad.txt: no data rows"),
        ("1 2 3 4 5\n", r"bad.txt: cannot tell the format"),
    ],
)
def test_bad_files_name_file_and_line(tmp_path, content, message):
    p = tmp_path / "bad.txt"
    p.write_text(content)
    with pytest.raises(SlamevalError, match=message):
        read_trajectory(str(p))


def test_kitti_far_from_rotation_is_an_error(tmp_path):
    p = tmp_path / "k.txt"
    p.write_text("1 0 0 0 0 1 0 0 0 0 1 0\n2 0 0 0 0 1 0 0 0 0 1 0\n")
    with pytest.raises(SlamevalError, match=r"k.txt:2: the 3x3 part is not a rotation matrix"):
        read_trajectory(str(p), "kitti")


def test_binary_missing_and_directory(tmp_path):
    b = tmp_path / "b.txt"
    b.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(SlamevalError, match="binary data"):
        read_trajectory(str(b), "tum")
    with pytest.raises(SlamevalError, match="no such file"):
        read_trajectory(str(tmp_path / "missing.txt"))
    with pytest.raises(SlamevalError, match="is a directory"):
        read_trajectory(str(tmp_path))


def test_euroc_integer_stamps_are_nanoseconds_whatever_their_size(tmp_path):
    p = tmp_path / "sim.csv"
    p.write_text("#timestamp [ns],x,y,z,qw,qx,qy,qz\n928000000000,1,2,3,1,0,0,0\n928050000000,1,2,3,1,0,0,0\n")
    assert read_trajectory(str(p), "euroc").stamps_ns.tolist() == [928000000000, 928050000000]
    t = tmp_path / "sim.txt"  # in a TUM file a short integer is seconds
    t.write_text("928 1 2 3 0 0 0 1\n929 1 2 3 0 0 0 1\n")
    assert read_trajectory(str(t)).stamps_ns.tolist() == [928 * 10**9, 929 * 10**9]


def test_stamps_beyond_int64_are_refused():
    _, ok = parse_seconds_ns(np.array([b"9.3e9", b"9223372036.8547758075", b"9.2e9"]))
    assert ok.tolist() == [False, False, True]


def test_negative_stamps_write_and_read_back(tmp_path):
    t = Trajectory(np.zeros((2, 3)), None, np.array([-1_500_000_000, -1], dtype=np.int64))
    write_trajectory(str(tmp_path / "n.txt"), t, "tum")
    assert (tmp_path / "n.txt").read_text().split()[0] == "-1.500000000"
    assert read_trajectory(str(tmp_path / "n.txt")).stamps_ns.tolist() == [-1_500_000_000, -1]


def test_detection_does_not_guess_silently(tmp_path):
    k11 = tmp_path / "k11.txt"
    k11.write_text("1 0 0 0 0 1 0 0 0 0 1\n" * 3)
    with pytest.raises(SlamevalError, match="cannot tell the format from a first row of 11"):
        read_trajectory(str(k11))
    eu = tmp_path / "eu.csv"
    eu.write_text("1.0,1,2,3,1,0,0,0\n2.0,1,2,3,1,0,0,0\n")
    with pytest.warns(UserWarning, match="read as TUM"):
        assert detect_format(str(eu)) == "tum"
    named = tmp_path / "named.csv"
    named.write_text("# t, x, y, z, qw, qx, qy, qz\n1.0,1,2,3,1,0,0,0\n")
    assert detect_format(str(named)) == "euroc"
    assert read_trajectory(str(named)).orientations_xyzw[0].tolist() == [0, 0, 0, 1]
    trailing = tmp_path / "trailing.txt"
    trailing.write_text("1.0,1,2,3,0,0,0,1,\n2.0,1,2,3,0,0,0,1,\n")
    with pytest.warns(UserWarning):
        assert detect_format(str(trailing)) == "tum"


def test_absurd_coordinates_are_an_error(tmp_path):
    p = tmp_path / "far.txt"
    p.write_text("1 1 2 3 0 0 0 1\n2 1e308 2 3 0 0 0 1\n")
    with pytest.raises(SlamevalError, match=r"far.txt:2: position .* is beyond"):
        read_trajectory(str(p))
