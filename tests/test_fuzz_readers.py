"""Fuzzed input through every reader (TUM with 8 and 4 columns, KITTI with and without a times
file, EuRoC CSV, format detection, and ROS 1 bags): each file either gives a clean
SlamevalError (one line, naming the file) or a trajectory whose every value is finite, whose
positions are within the readers' limit and whose quaternions have unit norm (1e-9); and what
``slameval info`` computes from the poses as stored is finite and JSON-ready (issue 15, F1 and
F2: huge quaternions became zeros, huge values gave inf in ``info``).

The values are drawn mostly from the extremes: components whose squares overflow (1e154 and
more) or underflow, norms beyond float64, subnormals, positions beyond 1e10 m, stamps beyond
int64 nanoseconds; the text from odd spellings: ``1_0``, ``nan``, ``0x1A``, empty fields,
trailing commas, tabs, CRLF and lone CR line ends, comments and headers."""

from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from slameval import SlamevalError, read_trajectory
from slameval.core.stats import to_json_text
from slameval.formats.validation import MAX_COORDINATE_M
from slameval.metrics.inspection import inspect_trajectory

# a bounded number of examples, no deadline (a 2-core machine shared with other runs);
# SLAMEVAL_FUZZ_EXAMPLES runs more by hand
EXAMPLES = int(os.environ.get("SLAMEVAL_FUZZ_EXAMPLES", "100"))
_HEALTH = [HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.function_scoped_fixture]
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=True, suppress_health_check=_HEALTH)
FUZZ_BAGS = settings(max_examples=max(EXAMPLES // 3, 1), deadline=None, derandomize=True,
                     suppress_health_check=_HEALTH)  # a bag written per example: ~40 ms each

MAGNITUDES = [0.0, 5e-324, 1e-310, 1e-200, 1e-160, 1e-7, 1e-3, 0.5, 1.0, 3.0, 1e3, 9.9e9, 1e10, 1.1e10,
              1e153, 1e154, 1e155, 1e200, 1e300, 1e307, 1e308, 1.7e308]
ODD = ["1_0", "nan", "inf", "-inf", "NaN", "", "0x1A", "1e999", "-1e999", "1,5", "+.5", "5.", "1e", ".", "-",
       "1e-400", "1.5e+3", "1d3", "\u0661", "\u00a0", "1__0", "_1"]


@st.composite
def number(draw, scale: float | None = None) -> float:
    """A float mostly from the extremes (or around ``scale``)."""
    if scale is not None:
        m = scale
    elif draw(st.integers(0, 4)) == 0:
        return draw(st.floats(allow_nan=False, allow_infinity=False))
    else:
        m = draw(st.sampled_from(MAGNITUDES))
    return draw(st.sampled_from([1.0, -1.0])) * min(m * draw(st.floats(0.5, 2.0)), 1.79e308)


def spell(draw, x: float, odd: bool) -> str:
    """A spelling of ``x`` that loadtxt reads as it, or with ``odd`` now and then an odd token."""
    if odd and draw(st.integers(0, 15)) == 0:
        return draw(st.sampled_from(ODD))
    style = draw(st.integers(0, 4))
    if style == 0:
        return repr(x)
    if style == 1:
        return f"{x:.3e}"
    if style == 2:
        return f"{x:.17g}"
    if style == 3 and abs(x) < 1e20:
        return f"{x:.9f}"
    return f"{x:+.6E}"


@st.composite
def quaternion(draw) -> list[float]:
    kind = draw(st.integers(0, 5))
    if kind == 0:  # a unit quaternion, as files mostly hold
        q = np.array([draw(st.floats(-1, 1)) for _ in range(4)]) + [0, 0, 0, 1e-3]
        return (q / np.linalg.norm(q)).tolist()
    if kind == 1:  # all components of one size
        m = draw(st.sampled_from(MAGNITUDES))
        return [m * draw(st.sampled_from([1.0, -1.0, 0.5, 0.0])) for _ in range(4)]
    return [draw(number()) for _ in range(4)]


@st.composite
def stamps(draw, n: int, ns_integer: bool, odd: bool = False) -> list[str]:
    """n stamp tokens: mostly increasing seconds (or integer ns), now and then repeated,
    unsorted, far apart (beyond int64 ns) or odd."""
    far = draw(st.integers(0, 5)) == 0  # near or beyond int64 nanoseconds (+-9.2e9 s)
    start = draw(st.sampled_from([-9.2e9, -4.6e9, 9.2e9, 9.3e9] if far else [0.0, 1.0, 1.4e9, 1.7e9, -1e9]))
    step = draw(st.sampled_from([4.6e9, 9e9, 1e9] if far else [1e-9, 1e-3, 0.05, 1.0]))
    out, t = [], start
    for _ in range(n):
        kind = draw(st.integers(0, 12))
        if kind == 0:
            t -= step  # earlier than the one before
        elif kind > 1:
            t += step  # (kind 1: a repeat)
        if ns_integer:
            out.append(str(int(round(t * 1e9))))
        elif odd and draw(st.integers(0, 15)) == 0:
            out.append(draw(st.sampled_from(ODD)))
        else:
            out.append(f"{t:.9f}")
    return out


def rotation(draw) -> np.ndarray:
    q = np.array([draw(st.floats(-1, 1)) for _ in range(4)]) + [0, 0, 0, 1e-3]
    x, y, z, w = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


@st.composite
def text_file(draw, fmt: str) -> tuple[bytes, int]:
    """The bytes of a file of format ``fmt`` ('tum', 'tum4', 'kitti', 'euroc') and its row count."""
    n = draw(st.integers(1, 12))
    odd = draw(st.integers(0, 3)) == 0  # odd spellings in a quarter of the files
    comma = fmt == "euroc" or (fmt.startswith("tum") and draw(st.integers(0, 5)) == 0)
    sep = "," if comma else draw(st.sampled_from([" ", " ", "\t", "  "]))
    eol = draw(st.sampled_from(["\n", "\n", "\r\n", "\r"]))
    scale = draw(st.sampled_from([None, 1.0, 1.0, 100.0]))  # None: positions from the extremes too
    extra = draw(st.sampled_from([0, 0, 3, 9]))  # EuRoC ground truth's velocities and biases
    times = stamps(n, ns_integer=fmt == "euroc" and draw(st.booleans()), odd=odd) if fmt != "kitti" else None
    stamp_tokens = draw(times) if times is not None else None
    junk_rotations = draw(st.integers(0, 3)) == 0  # KITTI: now and then a 3x3 part of any numbers
    lines = []
    if draw(st.booleans()):
        lines.append(draw(st.sampled_from(["# comment", "#timestamp [ns],p_x,p_y,p_z,q_w,q_x,q_y,q_z",
                                           "timestamp tx ty tz qx qy qz qw", "% matlab comment", ""])))
    for i in range(n):
        if fmt == "kitti":
            m = np.zeros((3, 4))
            if junk_rotations and draw(st.booleans()):
                m[:, :3] = [[draw(number()) for _ in range(3)] for _ in range(3)]
            else:
                m[:, :3] = rotation(draw)
            m[:, 3] = [draw(number(scale)) for _ in range(3)]
            values = m.reshape(-1).tolist()
        else:
            p = [draw(number(scale)) for _ in range(3)]
            q = draw(quaternion()) if fmt != "tum4" else []
            if fmt == "euroc":
                q = [q[3], q[0], q[1], q[2]] + [draw(number(1.0)) for _ in range(extra)]
            values = p + q
        tokens = ([stamp_tokens[i]] if stamp_tokens is not None else []) + [spell(draw, v, odd) for v in values]
        line = sep.join(tokens)
        if comma and odd and draw(st.integers(0, 10)) == 0:
            line += ","  # a trailing comma
        lines.append(line)
        if odd and draw(st.integers(0, 10)) == 0:
            lines.append(draw(st.sampled_from(["", "# between", "  "])))
    return (eol.join(lines) + (eol if draw(st.booleans()) else "")).encode(), n


def check_trajectory(traj, path: str) -> None:
    """Every value finite, positions within the limit, unit quaternions, sorted stamps."""
    assert len(traj) > 0
    assert np.isfinite(traj.positions).all() and np.abs(traj.positions).max() <= MAX_COORDINATE_M
    q = traj.orientations_xyzw
    if q is not None:
        assert np.isfinite(q).all()
        assert np.abs(np.linalg.norm(q, axis=1) - 1.0).max() <= 1e-9, q
    if traj.stamps_ns is not None:
        assert traj.stamps_ns.dtype == np.int64 and (np.diff(traj.stamps_ns) >= 0).all()
    if traj.rotation_matrices is not None:
        assert np.isfinite(traj.rotation_matrices).all()


def check_error(e: SlamevalError, *paths: str | None) -> None:
    """A clean error: one line, about one of these files."""
    assert "\n" not in str(e) and e.path in paths, str(e)


def read_or_refuse(path: str, fmt: str | None, **kw) -> None:
    """Read ``path`` as the metric commands read it, and as ``info`` does."""
    times = kw.get("times")
    try:
        check_trajectory(read_trajectory(path, fmt, **kw), path)
    except SlamevalError as e:
        check_error(e, path, times)
    try:
        raw = read_trajectory(path, fmt, as_stored=True, **kw)
    except SlamevalError as e:
        check_error(e, path, times)
        return
    to_json_text(inspect_trajectory(raw).to_dict())  # allow_nan=False: raises on a NaN or inf


@pytest.mark.parametrize("fmt", ["tum", "tum4", "kitti", "euroc"])
@FUZZ
@given(data=st.data())
def test_fuzzed_text_files_read_clean_or_refused(fmt, data, tmp_path):
    text, n = data.draw(text_file(fmt))
    path = str(tmp_path / ("fuzz.csv" if fmt == "euroc" else "fuzz.txt"))
    with open(path, "wb") as f:
        f.write(text)
    read_or_refuse(path, "tum" if fmt == "tum4" else fmt)
    read_or_refuse(path, None)  # format detection too
    if fmt == "kitti":
        times = str(tmp_path / "times.txt")
        with open(times, "w") as f:
            f.write("\n".join(data.draw(stamps(n, ns_integer=False))) + "\n")
        read_or_refuse(path, "kitti", times=times)


@st.composite
def bag_values(draw) -> list[list[float]]:
    n = draw(st.integers(1, 6))
    return [[draw(number(1.0)) for _ in range(3)] + draw(quaternion()) for _ in range(n)]


@FUZZ_BAGS
@given(values=bag_values())
def test_fuzzed_ros1_bags_read_clean_or_refused(values, tmp_path):
    pytest.importorskip("rosbags")
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC)
    T = ts.types
    path = tmp_path / "fuzz.bag"
    path.unlink(missing_ok=True)
    with Writer(path) as w:
        c = w.add_connection("/pose", "geometry_msgs/msg/PoseStamped", typestore=ts)
        for i, v in enumerate(values):
            ns = 1_600_000_000 * 10**9 + i * 10**8
            stamp = T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)
            pose = T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=v[0], y=v[1], z=v[2]),
                                               orientation=T["geometry_msgs/msg/Quaternion"](x=v[3], y=v[4], z=v[5],
                                                                                             w=v[6]))
            msg = T["geometry_msgs/msg/PoseStamped"](
                header=T["std_msgs/msg/Header"](seq=i, stamp=stamp, frame_id="map"), pose=pose)
            w.write(c, ns, ts.serialize_ros1(msg, "geometry_msgs/msg/PoseStamped"))
    try:
        check_trajectory(read_trajectory(str(path), "bag"), str(path))
    except SlamevalError as e:
        check_error(e, str(path))
    from slameval.cli import main

    # info --json on the bag: finite numbers or a clean refusal, never exit 3
    assert main(["info", "--json", "-q", str(path)]) in (0, 2)
