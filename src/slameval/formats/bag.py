"""ROS 1 bags, ROS 2 bags (sqlite3 or MCAP storage) and MCAP files, without a ROS install.

The containers are read with the ``rosbags`` package (``pip install 'slameval[bag]'``),
imported only when a bag is read. Message types read:

- geometry_msgs/PoseStamped, PoseWithCovarianceStamped, TransformStamped, nav_msgs/Odometry:
  position and orientation; geometry_msgs/PointStamped: position only;
- the pose covariance of PoseWithCovarianceStamped and Odometry (ROS's 6x6 row-major: x y z,
  then rotations about the fixed X Y Z axes of the parent frame, header.frame_id): its position
  block in the parent frame, its rotation block turned into the body frame the Trajectory holds
  (C_body = R^T C_parent R); the cross terms are not kept; all zeros (ROS: unknown) is none;
- TF (tf2_msgs/TFMessage on ``/tf`` and ``/tf_static``): the pose of a child frame in a parent
  frame composed along the TF tree (see :mod:`slameval.formats.tf`), asked for as the topic
  ``/tf:PARENT.CHILD`` or with ``frames=(PARENT, CHILD)``.

Poses are stamped with the message header stamp (exact int64 ns), or with the record time
(``use_record_time``). Topic names match with or without the leading slash (ROS 1 bags often
have ``groundtruth`` where ROS 2 has ``/groundtruth``).

Speed: messages of the standard definitions are decoded in bulk with numpy straight from the
serialized bytes (ROS 1 and little-endian CDR); any message that does not have the standard
layout falls back to rosbags' full deserializer. Error locations ``FILE:N`` give N, the
1-based number of the message in its topic.
"""

from __future__ import annotations

import os
import struct
import zlib
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, BinaryIO, overload

import numpy as np

from slameval.core.errors import SlamevalError
from slameval.core.trajectory import Trajectory
from slameval.formats.checks import checked_trajectory
from slameval.formats.text.source import local_path, unchanged
from slameval.formats.tf import TfTree, build_tree, frame_name

if TYPE_CHECKING:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys.store import Typestore

INSTALL_HINT = "pip install 'slameval[bag]'  (or: pip install rosbags)"


@dataclass(frozen=True)
class _Layout:
    """A stamped message after its std_msgs/Header: an optional child_frame_id string, then
    ``n_values`` float64 (x y z [qx qy qz qw]), the 36 float64 of a pose covariance when
    ``covariance``, and ``tail`` more bytes (twist)."""

    child_string: bool
    n_values: int
    tail: int
    fields: tuple[str, ...]  # attribute path to the pose (or point) in the deserialized message
    covariance: bool = False


POSE_TYPES: dict[str, _Layout] = {
    "geometry_msgs/msg/PoseStamped": _Layout(False, 7, 0, ("pose",)),
    "geometry_msgs/msg/PoseWithCovarianceStamped": _Layout(False, 7, 0, ("pose", "pose"), True),
    "geometry_msgs/msg/TransformStamped": _Layout(True, 7, 0, ("transform",)),
    "nav_msgs/msg/Odometry": _Layout(True, 7, (6 + 36) * 8, ("pose", "pose"), True),
    "geometry_msgs/msg/PointStamped": _Layout(False, 3, 0, ("point",)),
}
TF_TYPES = ("tf2_msgs/msg/TFMessage", "tf/msg/tfMessage")
_TFMESSAGE_MSG = "geometry_msgs/TransformStamped[] transforms"


def supported_types_text() -> str:
    names = [t.replace("/msg/", "/") for t in POSE_TYPES]
    return ", ".join(names) + " and TF (tf2_msgs/TFMessage on /tf + /tf_static, as /tf:PARENT.CHILD)"


@dataclass(frozen=True)
class TopicSummary:
    """A topic of a recording: its name, message type (``pkg/msg/Type``), message count, and
    what slameval reads from it: 'pose', 'position', 'tf' or None (not read)."""

    name: str
    msgtype: str
    count: int
    kind: str | None

    def to_dict(self) -> dict:
        return {"name": self.name, "type": self.msgtype, "count": self.count, "reads": self.kind}


@dataclass(frozen=True)
class BagColumns:
    """The poses of one topic as read, before the checks of :func:`checked_trajectory`
    (message order, quaternions as stored): ``messages`` (N,) 1-based message numbers,
    ``covariance`` (N, 6, 6) the pose covariances as stored (None for types without)."""

    positions: np.ndarray
    quats_xyzw: np.ndarray | None
    stamps_ns: np.ndarray
    messages: np.ndarray
    topic: str
    msgtype: str
    frame_id: str
    child_frame_id: str
    covariance: np.ndarray | None = None


# ---------------------------------------------------------------------------------- public API


def read_bag(
    path: str,
    fmt: str,
    topic: str | None,
    frames: tuple[str, str] | None = None,
    use_record_time: bool = False,
    name: str = "",
    *,
    duplicates: str = "keep",
    covariances: bool = True,
) -> Trajectory:
    """The trajectory of ``topic`` (or of the TF ``frames``) in a 'bag', 'bag2' or 'mcap'; with
    the pose covariances of the messages that carry them unless not ``covariances``."""
    cols = read_bag_columns(path, fmt, topic, frames, use_record_time)
    if name == Path(path.rstrip("/")).name:  # the default name: say which topic
        name = f"{name}:{cols.topic}"
    cov = cols.covariance if covariances else None
    return checked_trajectory(
        cols.positions, cols.quats_xyzw, cols.stamps_ns, path,
        lambda row: int(cols.messages[row]), name, duplicates=duplicates,
        position_cov=None if cov is None else cov[:, :3, :3], orientation_cov=None if cov is None else cov[:, 3:, 3:],
        orientation_cov_frame="world",
    )


def read_bag_columns(
    path: str,
    fmt: str,
    topic: str | None,
    frames: tuple[str, str] | None = None,
    use_record_time: bool = False,
) -> BagColumns:
    """The raw poses of a topic or TF frame pair; see :func:`read_bag`. A recording that
    changes while it is read is an error (``changed while reading``)."""
    with unchanged(path), open_bag(path, fmt) as reader:
        topics = reader.topics
        tf_request = _tf_request(topic, frames)
        if tf_request is not None:
            return _read_tf(reader, path, topics, *tf_request, use_record_time)
        if topic is None:
            readable = [t for t, info in topics.items() if info.msgtype in POSE_TYPES and info.msgcount]
            if len(readable) != 1:
                raise SlamevalError(
                    f"{'several' if readable else 'no'} pose topics: name one (`topic`); {_topics_text(reader)}", path)
            topic = readable[0]
        name = _resolve_topic(reader, path, topic)
        msgtype = topics[name].msgtype
        if msgtype in TF_TYPES:
            tree = _tf_tree(reader, path, topics, name, use_record_time)
            raise SlamevalError(
                f"{name} is a TF topic: give the frames as {name}:PARENT.CHILD or as `frames` PARENT CHILD; "
                f"frames: {', '.join(tree.frames) or '(none)'}", path)
        if msgtype not in POSE_TYPES:
            raise SlamevalError(
                f"topic {name} has type {_show_type(msgtype)}, which slameval does not read; it reads "
                f"{supported_types_text()}", path)
        return _read_pose_topic(reader, path, name, msgtype, use_record_time)


def list_topics(path: str, fmt: str) -> list[TopicSummary]:
    """The topics of a recording, sorted by name, with their types and message counts."""
    with open_bag(path, fmt) as reader:
        return [TopicSummary(name, info.msgtype or "?", int(info.msgcount or 0), _kind(info.msgtype))
                for name, info in sorted(reader.topics.items())]


def read_tf_tree(path: str, fmt: str, tf_topic: str = "/tf", use_record_time: bool = False) -> TfTree:
    """Every transform of ``tf_topic`` and its static companion, as a :class:`TfTree`."""
    with open_bag(path, fmt) as reader:
        topics = reader.topics
        name = _resolve_topic(reader, path, tf_topic)
        return _tf_tree(reader, path, topics, name, use_record_time)


# ---------------------------------------------------------------------------------- opening


def _rosbags() -> type[AnyReader]:
    try:
        from rosbags.highlevel import AnyReader
    except ImportError:
        raise SlamevalError(f"reading ROS bags and MCAP needs the rosbags package: {INSTALL_HINT}") from None
    return AnyReader


def _bag_path(path: str, fmt: str) -> Path:
    p = Path(local_path(path))  # a stream: the temporary file it was read into
    if not p.exists():
        raise SlamevalError("no such file or folder", path)
    if fmt == "bag":
        if p.is_dir():
            raise SlamevalError("is a folder, not a ROS 1 bag (a ROS 2 bag folder is format bag2)", path)
        if p.suffix != ".bag":
            raise SlamevalError("a ROS 1 bag must have the extension .bag", path)
        return p
    if p.is_dir():
        if (p / "metadata.yaml").exists():
            return p
        files = sorted(list(p.glob("*.db3")) + list(p.glob("*.mcap")))
        if len(files) == 1:
            return files[0]
        raise SlamevalError("a ROS 2 bag folder needs a metadata.yaml (or exactly one .db3 or .mcap file)", path)
    if p.suffix not in (".db3", ".mcap"):
        raise SlamevalError(f"a {'ROS 2 bag' if fmt == 'bag2' else 'MCAP'} file must end in .db3 or .mcap "
                            "(or give the bag folder)", path)
    return p


_WHAT = {"bag": "ROS 1 bag", "bag2": "ROS 2 bag", "mcap": "MCAP file"}


def _unreadable(path: str, fmt: str, err: BaseException, line: int | None = None) -> SlamevalError:
    what = "MCAP file" if path.rstrip("/").endswith(".mcap") else _WHAT.get(fmt, "recording")
    detail = str(err).strip().splitlines()[0][:200] if str(err).strip() else ""
    detail = f"{type(err).__name__}: {detail}" if detail else type(err).__name__
    hint = " (for ROS 1, `rosbag reindex` may repair a bag that was not closed)" if fmt == "bag" else ""
    return SlamevalError(f"cannot read the {what}: truncated or corrupt? ({detail}){hint}",
                         path, line)


@contextmanager
def open_bag(path: str, fmt: str) -> Iterator[AnyReader]:
    """An open rosbags AnyReader; any failure of the container becomes a SlamevalError."""
    any_reader = _rosbags()
    p = _bag_path(path, fmt)
    from rosbags.typesys import Stores, get_typestore

    default = get_typestore(Stores.ROS1_NOETIC if fmt == "bag" else Stores.LATEST)
    try:
        reader = any_reader([p], default_typestore=default)
        reader.open()
    except SlamevalError:
        raise
    except Exception as e:  # rosbags raises many types on damaged data (struct, zstd, sqlite...)
        raise _unreadable(path, fmt, e) from None
    try:
        yield reader
    except SlamevalError:
        raise
    except Exception as e:
        raise _unreadable(path, fmt, e) from None
    finally:
        with suppress(Exception):
            reader.close()


# ---------------------------------------------------------------------------------- topics


def _kind(msgtype: str | None) -> str | None:
    if msgtype in POSE_TYPES:
        return "position" if POSE_TYPES[msgtype].n_values == 3 else "pose"
    return "tf" if msgtype in TF_TYPES else None


def _show_type(msgtype: str | None) -> str:
    return (msgtype or "?").replace("/msg/", "/")


def _topics_text(reader: AnyReader) -> str:
    items = [f"{n} ({_show_type(i.msgtype)}, {i.msgcount})" for n, i in sorted(reader.topics.items())]
    return "topics: " + (", ".join(items) if items else "(none)")


def _resolve_topic(reader: AnyReader, path: str, topic: str) -> str:
    topics = reader.topics
    for cand in (topic, "/" + topic.lstrip("/"), topic.lstrip("/")):
        if cand in topics:
            return cand
    raise SlamevalError(f"no topic {topic!r}; {_topics_text(reader)}", path)


def _tf_request(topic: str | None, frames: tuple[str, str] | None) -> tuple[str, str, str | None] | None:
    """(tf topic, parent or None, child or None, 'rest' for a PARENT.CHILD to split) or None."""
    if frames is not None:
        tf_topic = topic if topic else "/tf"
        if ":" in tf_topic:
            raise SlamevalError(f"give the TF frames either in the topic ({tf_topic}) or as PARENT CHILD, not both")
        return tf_topic, frames[0], frames[1]
    if topic is not None and ":" in topic:  # ROS names cannot contain ':'
        tf_topic, rest = topic.split(":", 1)
        return tf_topic or "/tf", rest, None
    return None


# ---------------------------------------------------------------------------------- pose topics


def _standard_store(is2: bool) -> Typestore:
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.LATEST if is2 else Stores.ROS1_NOETIC)
    if not is2:  # the noetic store lacks the TF message types
        types = {}
        for t in TF_TYPES:
            types.update(get_types_from_msg(_TFMESSAGE_MSG, t))
        store.register(types)
    return store


def _standard_definition(reader: AnyReader, msgtype: str) -> bool:
    """Whether the recording defines ``msgtype`` as ROS does (then the bulk decoder applies)."""
    try:
        std = _standard_store(reader.is2)
        return reader.typestore.generate_msgdef(msgtype)[1] == std.generate_msgdef(msgtype)[1]
    except Exception:
        return False


@dataclass(frozen=True)
class _Messages:
    """The serialized messages of a topic in record order: message i is
    ``buf[starts[i]:starts[i] + lengths[i]]``; ``rec`` the record (log) times in ns."""

    buf: np.ndarray
    starts: np.ndarray
    lengths: np.ndarray
    rec: np.ndarray

    def __len__(self) -> int:
        return self.starts.shape[0]

    def raw(self, i: int) -> bytes:
        s = int(self.starts[i])
        return self.buf[s:s + int(self.lengths[i])].tobytes()

    @staticmethod
    def from_list(raws: list[bytes], rec: list[int] | np.ndarray) -> _Messages:
        n = len(raws)
        lengths = np.fromiter(map(len, raws), dtype=np.int64, count=n)
        starts = np.zeros(n, dtype=np.int64)
        np.cumsum(lengths[:-1], out=starts[1:])
        return _Messages(np.frombuffer(b"".join(raws), dtype=np.uint8), starts, lengths,
                         np.array(rec, dtype=np.int64))


def _collect(reader: AnyReader, path: str, topic: str) -> tuple[list, _Messages]:
    """(connections, messages) of ``topic`` in record order: straight from the chunks of an
    indexed MCAP file or from the sqlite3 tables of a ROS 2 bag when possible, else (ROS 1,
    compressed or unindexed storage) through rosbags' reader."""
    conns = [c for c in reader.connections if c.topic == topic]
    expected = sum(int(c.msgcount or 0) for c in conns)
    storage = _storage_files(reader)
    if storage:
        try:
            msgs = _mcap_read(storage[1], topic) if storage[0] == "mcap" else _sqlite_read(storage[1], topic)
        except Exception:  # anything unexpected: rosbags reads it (and reports real damage)
            msgs = None
        if msgs is not None and len(msgs) == expected:
            return conns, msgs
    raws: list[bytes] = []
    rec: list[int] = []
    add_raw, add_rec = raws.append, rec.append
    fmt = "bag2" if reader.is2 else "bag"
    try:
        for _, t, raw in reader.messages(connections=conns):
            add_raw(raw)
            add_rec(t)
    except Exception as e:
        raise _unreadable(path, fmt, e, len(raws) + 1) from None
    return conns, _Messages.from_list(raws, rec)


def _read_pose_topic(reader: AnyReader, path: str, topic: str, msgtype: str, use_record_time: bool) -> BagColumns:
    layout = POSE_TYPES[msgtype]
    conns, msgs = _collect(reader, path, topic)
    n, rec = len(msgs), msgs.rec
    if n == 0:
        raise SlamevalError(f"topic {topic} has no messages", path)
    if any(c.msgtype != msgtype for c in conns):
        raise SlamevalError(f"topic {topic} mixes message types: {', '.join(sorted({c.msgtype for c in conns}))}",
                            path)
    cdr = bool(reader.is2)
    width = layout.n_values + 36 * layout.covariance  # the pose (or point), then its covariance
    if _standard_definition(reader, msgtype):
        stamps, values, ok = _decode_fixed(msgs, layout, cdr)
    else:
        stamps, values, ok = np.zeros(n, np.int64), np.zeros((n, width)), np.zeros(n, bool)
    for i in np.flatnonzero(~ok).tolist():  # anything the bulk decoder did not take
        msg = _deserialize(reader, path, msgs.raw(i), msgtype, topic, i + 1)
        try:
            stamps[i], values[i] = _stamp_of(msg), _values_of(msg, layout)
        except AttributeError as e:
            raise SlamevalError(f"message of topic {topic} lacks a field of {_show_type(msgtype)} ({e}): "
                                "not the standard definition", path, i + 1) from None
    first = _deserialize(reader, path, msgs.raw(0), msgtype, topic, 1)
    frame_id = str(getattr(getattr(first, "header", None), "frame_id", ""))
    child = str(getattr(first, "child_frame_id", ""))
    if use_record_time:
        stamps = rec
    elif n > 1 and not stamps.any():
        raise SlamevalError(f"every header stamp of topic {topic} is 0 (the publisher did not stamp its messages); "
                            "use `use_record_time` to stamp them by record time", path)
    cov = values[:, 7:].reshape(n, 6, 6) if layout.covariance else None  # checked by checked_trajectory
    values = _finite(values[:, :layout.n_values], path, topic)
    quats = values[:, 3:7].copy() if layout.n_values == 7 else None
    return BagColumns(np.ascontiguousarray(values[:, :3]), quats, stamps, np.arange(1, n + 1), topic, msgtype,
                      frame_id, child, cov)


def _finite(values: np.ndarray, path: str, topic: str) -> np.ndarray:
    finite = np.isfinite(values).all(axis=1)
    if not finite.all():
        row = int(np.argmin(finite))
        raise SlamevalError(f"message of topic {topic} has a value that is not finite (NaN or inf)", path, row + 1)
    return values


def _deserialize(reader: AnyReader, path: str, raw: bytes, msgtype: str, topic: str, number: int) -> Any:
    try:
        return reader.deserialize(raw, msgtype)
    except Exception as e:
        detail = str(e).strip().splitlines()[0][:160] if str(e).strip() else type(e).__name__
        raise SlamevalError(f"message of topic {topic} cannot be decoded as {_show_type(msgtype)}: truncated or "
                            f"corrupt? ({detail})", path, number) from None


def _stamp_of(msg: Any) -> int:
    s = msg.header.stamp
    return int(s.sec) * 1_000_000_000 + int(s.nanosec)


def _values_of(msg: Any, layout: _Layout) -> list[float]:
    """x y z [qx qy qz qw] [the 36 of the pose covariance] of a deserialized message."""
    obj = msg
    for f in layout.fields:
        obj = getattr(obj, f)
    if layout.n_values == 3:
        return [obj.x, obj.y, obj.z]
    p = obj.translation if hasattr(obj, "translation") else obj.position
    q = obj.rotation if hasattr(obj, "rotation") else obj.orientation
    cov = [float(x) for x in msg.pose.covariance] if layout.covariance else []
    return [p.x, p.y, p.z, q.x, q.y, q.z, q.w, *cov]


def _decode_fixed(msgs: _Messages, layout: _Layout, cdr: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bulk decoding of standard stamped messages straight from their bytes: (stamps_ns (N,),
    values (N, k), ok (N,)); rows not ok (another layout, big-endian CDR, damaged) are left to
    the full deserializer.

    ROS 1: seq u32, sec u32, nsec u32, frame_id (u32 length + bytes) [, child_frame_id], values
    (with a covariance: its 36 float64 follow the pose's 7).
    CDR: a 4-byte encapsulation header (00 01 = little endian), then sec i32, nanosec u32,
    frame_id (u32 length with the NUL + bytes), [4-aligned child_frame_id], 8-aligned values;
    alignment counts from the end of the encapsulation header.
    """
    n = len(msgs)
    k = layout.n_values + 36 * layout.covariance
    width = 8 * k
    buf, starts, lengths = msgs.buf, msgs.starts, msgs.lengths
    ends = starts + lengths
    ok = lengths >= 16 + width
    if not ok.any():
        return np.zeros(n, np.int64), np.zeros((n, k)), ok
    # windows[i] = buf[i:i + width]: one fancy index gathers a field of every message at once
    windows = np.lib.stride_tricks.sliding_window_view(buf, width)

    def u32(pos: np.ndarray) -> np.ndarray:  # little-endian uint32 at pos (0 where not ok)
        return windows[np.where(ok, pos, 0), :4].view("<u4")[:, 0].astype(np.int64)

    if cdr:
        ok &= u32(starts) & 0xFFFF == 0x0100  # encapsulation bytes 00 01: CDR little endian
    sec = u32(starts + 4)
    if cdr:
        sec = np.where(sec >= 2**31, sec - 2**32, sec)
    stamps = sec * 1_000_000_000 + u32(starts + 8)
    pos = starts + 16 + u32(starts + 12)
    ok &= pos <= ends
    if layout.child_string:
        if cdr:
            pos = starts + 4 + ((pos - starts - 4 + 3) & ~3)
        ok &= pos + 4 <= ends
        pos = pos + 4 + u32(pos)
    if cdr:
        pos = starts + 4 + ((pos - starts - 4 + 7) & ~7)
    ok &= pos + width + layout.tail == ends
    values = windows[np.where(ok, pos, 0)].view("<f8").astype(np.float64, copy=False)
    return stamps, values, ok


# ---------------------------------------------------------------------------------- TF


_U32 = struct.Struct("<I")
_ROS1_HEAD = struct.Struct("<IIII")  # seq, sec, nsec, frame_id length
_CDR_HEAD = struct.Struct("<iII")  # sec, nanosec, frame_id length
_F7 = struct.Struct("<7d")


def _tf_ros1(raw: bytes) -> list[tuple[str, str, int, tuple]]:
    (count,) = _U32.unpack_from(raw, 0)
    pos, out = 4, []
    for _ in range(count):
        _, sec, nsec, ln = _ROS1_HEAD.unpack_from(raw, pos)
        pos += 16
        parent = raw[pos:pos + ln].decode()
        pos += ln
        (ln,) = _U32.unpack_from(raw, pos)
        child = raw[pos + 4:pos + 4 + ln].decode()
        pos += 4 + ln
        out.append((parent, child, sec * 1_000_000_000 + nsec, _F7.unpack_from(raw, pos)))
        pos += 56
    if pos != len(raw):
        raise ValueError("length mismatch")
    return out


def _tf_cdr(raw: bytes) -> list[tuple[str, str, int, tuple]]:
    if raw[0:2] != b"\x00\x01":
        raise ValueError("not little-endian CDR")
    (count,) = _U32.unpack_from(raw, 4)
    pos, out = 8, []
    for _ in range(count):
        pos = 4 + ((pos - 1) & ~3)  # align 4 from the origin 4: 4 + ceil4(pos - 4)
        sec, nsec, ln = _CDR_HEAD.unpack_from(raw, pos)
        pos += 12
        if ln < 1:
            raise ValueError("bad string")
        parent = raw[pos:pos + ln - 1].decode()
        pos = 4 + ((pos + ln - 1) & ~3)
        (ln,) = _U32.unpack_from(raw, pos)
        if ln < 1:
            raise ValueError("bad string")
        child = raw[pos + 4:pos + 3 + ln].decode()
        pos = 4 + ((pos + 4 + ln + 3) & ~7)  # align 8 from the origin 4
        out.append((parent, child, sec * 1_000_000_000 + nsec, _F7.unpack_from(raw, pos)))
        pos += 56
    if not pos <= len(raw) < pos + 8:
        raise ValueError("length mismatch")
    return out


def _tf_slow(
    reader: AnyReader, path: str, raw: bytes, msgtype: str, topic: str, number: int
) -> list[tuple[str, str, int, tuple]]:
    msg = _deserialize(reader, path, raw, msgtype, topic, number)
    out = []
    for tr in msg.transforms:
        t, q = tr.transform.translation, tr.transform.rotation
        out.append((tr.header.frame_id, tr.child_frame_id, _stamp_of(tr), (t.x, t.y, t.z, q.x, q.y, q.z, q.w)))
    return out


def _static_topic(topics: dict, tf_topic: str) -> str | None:
    for cand in (tf_topic + "_static", "/tf_static", "tf_static"):
        if cand != tf_topic and cand in topics:
            return cand
    return None


def _tf_tree(reader: AnyReader, path: str, topics: dict, tf_topic: str, use_record_time: bool) -> TfTree:
    parents: list[str] = []
    children: list[str] = []
    stamps: list[int] = []
    values: list[tuple] = []
    static: list[bool] = []
    messages: list[int] = []
    static_topic = _static_topic(topics, tf_topic)
    for topic in [tf_topic] + ([static_topic] if static_topic else []):
        msgtype = topics[topic].msgtype
        if msgtype not in TF_TYPES:
            raise SlamevalError(f"topic {topic} has type {_show_type(msgtype)}, not tf2_msgs/TFMessage", path)
        parse = _tf_cdr if reader.is2 else _tf_ros1
        fast = _standard_definition(reader, msgtype)
        _, msgs = _collect(reader, path, topic)
        rec = msgs.rec
        is_static = topic == static_topic
        for i in range(len(msgs)):
            raw = msgs.raw(i)
            try:
                if not fast:
                    raise ValueError("non-standard definition")
                items = parse(raw)
            except (ValueError, struct.error, UnicodeDecodeError):
                items = _tf_slow(reader, path, raw, msgtype, topic, i + 1)
            for parent, child, stamp, transform in items:
                parents.append(parent)
                children.append(child)
                stamps.append(int(rec[i]) if use_record_time else stamp)
                values.append(transform)
                static.append(is_static)
                messages.append(i + 1)
    vals = np.array(values, dtype=np.float64).reshape(-1, 7)
    if not np.isfinite(vals).all():
        row = int(np.argmin(np.isfinite(vals).all(axis=1)))
        raise SlamevalError("a TF transform has a value that is not finite (NaN or inf)", path, messages[row])
    return build_tree(parents, children, np.array(stamps, dtype=np.int64), vals, np.array(static, dtype=bool),
                      np.array(messages, dtype=np.int64), path)


def _split_frames(rest: str, tree: TfTree, path: str) -> tuple[str, str]:
    """PARENT.CHILD -> (parent, child), splitting at the dot that names two frames of the tree
    (frame names may contain dots)."""
    known = set(tree.frames)
    dots = [i for i, c in enumerate(rest) if c == "."]
    if not dots:
        raise SlamevalError(f"a TF topic is written /tf:PARENT.CHILD, got ':{rest}'", path)
    for i in dots:
        if frame_name(rest[:i]) in known and frame_name(rest[i + 1:]) in known:
            return rest[:i], rest[i + 1:]
    return rest[:dots[0]], rest[dots[0] + 1:]  # the tree names the missing frame


def _read_tf(reader: AnyReader, path: str, topics: dict, tf_topic: str, parent: str, child: str | None,
             use_record_time: bool) -> BagColumns:
    name = _resolve_topic(reader, path, tf_topic)
    if topics[name].msgtype not in TF_TYPES:
        raise SlamevalError(f"topic {name} has type {_show_type(topics[name].msgtype)}, not a TF topic "
                            "(tf2_msgs/TFMessage); TF frames can only be given with a TF topic", path)
    tree = _tf_tree(reader, path, topics, name, use_record_time)
    if child is None:
        parent, child = _split_frames(parent or "", tree, path)
    stamps, pos, quats, messages = tree.trajectory(parent, child)
    if stamps.size == 0:
        raise SlamevalError(f"no time at which every TF transform from {parent!r} to {child!r} is known", path)
    return BagColumns(pos, quats, stamps, messages, f"{name}:{frame_name(parent)}.{frame_name(child)}",
                      topics[name].msgtype, frame_name(parent), frame_name(child))


# ---------------------------------------------------------------------------------- MCAP index

_MCAP_MAGIC = b"\x89MCAP0\r\n"


def _storage_files(reader: AnyReader) -> tuple[str, list[Path]] | None:
    """('mcap' or 'sqlite3', the uncompressed storage files) behind an open ROS 2 reader, or
    None (ROS 1, per-file or per-message compression, anything unexpected)."""
    if not reader.is2 or len(reader.paths) != 1:
        return None
    p = Path(str(reader.paths[0]))  # the Path open_bag gave (rosbags types it as a protocol)
    kinds = {".mcap": "mcap", ".db3": "sqlite3"}
    if p.is_file():
        return (kinds[p.suffix], [p]) if p.suffix in kinds else None
    try:
        from ruamel.yaml import YAML

        meta = YAML(typ="safe").load((p / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        kind = meta.get("storage_identifier")
        if (meta.get("compression_mode") or "").lower() not in ("", "none"):
            return None
        files = [p / Path(x).name for x in meta["relative_file_paths"]]
    except Exception:
        return None
    ok = files and all(kinds.get(f.suffix) == kind and f.is_file() for f in files)
    return (kind, files) if ok else None


def _sqlite_read(files: list[Path], topic: str) -> _Messages:
    """The messages of ``topic`` from rosbag2 sqlite3 files in timestamp order (the query of
    rosbags, through the standard library's sqlite3, which hands over rows faster)."""
    import sqlite3
    from operator import itemgetter

    rows: list[tuple[int, bytes]] = []
    query = ("SELECT messages.timestamp, messages.data FROM messages JOIN topics ON messages.topic_id = topics.id "
             "WHERE topics.name = ? ORDER BY messages.timestamp")
    for f in files:
        con = sqlite3.connect(f"{f.resolve().as_uri()}?mode=ro&immutable=1", uri=True)
        try:
            rows += con.execute(query, (topic,)).fetchall()
        finally:
            con.close()
    rec = np.fromiter(map(itemgetter(0), rows), dtype=np.int64, count=len(rows))
    msgs = _Messages.from_list(list(map(itemgetter(1), rows)), rec)
    if len(files) > 1:
        order = np.argsort(rec, kind="stable")
        msgs = _Messages(msgs.buf, msgs.starts[order], msgs.lengths[order], rec[order])
    return msgs


def _le(buf: np.ndarray, pos: np.ndarray, nbytes: int) -> np.ndarray:
    """Little-endian unsigned integers of ``nbytes`` bytes at each ``pos`` (int64)."""
    out = np.zeros(pos.shape, dtype=np.int64)
    for j in range(nbytes):
        out |= buf[pos + j].astype(np.int64) << (8 * j)
    return out


def _mcap_read(files: list[Path], topic: str) -> _Messages | None:
    """The messages of ``topic`` from indexed, chunked MCAP files, found through the chunk and
    message indexes of the summary section and gathered with numpy; None when a file lacks
    those indexes (then rosbags scans it). Memory: the summary and one chunk at a time are
    read (by offset, not mapped: a mapped file shortened while it is read kills the process),
    one chunk is decompressed at a time, and only the topic's message bytes are kept."""
    parts: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
    base = 0
    for path in files:
        with open(path, "rb") as f:
            got = _mcap_file(_ByOffset(f), topic)
        if got is None:
            return None
        for buf, st, ln, tm in got:
            parts.append((buf, st + base, ln, tm))
            base += buf.size
    if not parts:
        return _Messages(np.zeros(0, np.uint8), np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0, np.int64))
    st, ln, tm = (np.concatenate([p[i] for p in parts]) for i in (1, 2, 3))
    order = np.argsort(tm, kind="stable")  # record-time order, ties in file order (as rosbags)
    return _Messages(np.concatenate([p[0] for p in parts]), st[order], ln[order], tm[order])


class _ByOffset:
    """A file's bytes by offset (``data[i]``, ``data[a:b]``, ``len``), each read when asked for
    (os.pread): a file shortened meanwhile gives short reads, which the checks of
    :func:`_mcap_file` decline, never a signal."""

    def __init__(self, f: BinaryIO):
        self.fd = f.fileno()
        self.size = os.fstat(self.fd).st_size

    def __len__(self) -> int:
        return self.size

    @overload
    def __getitem__(self, key: int) -> int: ...

    @overload
    def __getitem__(self, key: slice) -> bytes: ...

    def __getitem__(self, key: int | slice) -> int | bytes:
        if isinstance(key, slice):
            start, stop, _ = key.indices(self.size)
            return os.pread(self.fd, max(stop - start, 0), start)
        got = os.pread(self.fd, 1, key + self.size if key < 0 else key)
        if not got:
            raise IndexError(key)
        return got[0]

    def unpack(self, fmt: str, offset: int) -> tuple[Any, ...]:
        return struct.unpack(fmt, self[offset:offset + struct.calcsize(fmt)])


def _mcap_file(data: _ByOffset, topic: str) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] | None:
    """[(message bytes, starts, lengths, log times), ...] per chunk holding ``topic``, from
    the MCAP file ``data``; None when the file is not indexed that way.

    Records: opcode u8, length u64, body. Footer (0x02): summary_start u64, ...; in the
    summary, Channel (0x04): id u16, schema u16, topic string, ...; ChunkIndex (0x08): start and
    end time, chunk offset, chunk length, {channel u16: message index offset u64}, ...; Chunk
    (0x06): times, uncompressed size u64, crc u32, compression string, records (u64 + bytes);
    MessageIndex (0x07): channel u16, [(log time u64, record offset u64)]; Message (0x05):
    channel u16, sequence u32, log time u64, publish time u64, data.
    """
    size = len(data)
    if size < 8 + 9 + 20 + 8 or data[:8] != _MCAP_MAGIC or data[size - 8:] != _MCAP_MAGIC:
        return None
    footer = size - 8 - 29
    if data[footer] != 0x02:
        return None
    summary_start, summary_offset_start = data.unpack("<QQ", footer + 9)
    if summary_start == 0:
        return None
    summary = data[summary_start:summary_offset_start or footer]  # read at once: many small records
    channels: set[int] = set()
    chunks: list[tuple[int, int, dict[int, int]]] = []
    pos = 0
    while pos < len(summary):
        op, ln = summary[pos], struct.unpack_from("<Q", summary, pos + 1)[0]
        body = pos + 9
        if op == 0x04:
            cid, _, tlen = struct.unpack_from("<HHI", summary, body)
            if summary[body + 8:body + 8 + tlen].decode() == topic:
                channels.add(cid)
        elif op == 0x08:
            c_start, c_len, mlen = struct.unpack_from("<QQI", summary, body + 16)
            chunks.append((c_start, c_len, dict(struct.iter_unpack("<HQ", summary[body + 36:body + 36 + mlen]))))
        pos = body + ln
    if not chunks and channels:
        return None  # messages outside chunks: not indexed this way
    out = []
    for c_start, c_len, entries in sorted(chunks):
        if not entries:
            return None  # a chunk without message indexes
        ours = sorted(channels & entries.keys())
        if not ours:
            continue
        record = memoryview(data[c_start:c_start + 9 + c_len])  # the chunk record, in one read
        if len(record) != 9 + c_len or record[0] != 0x06:
            return None
        usize, crc, clen = struct.unpack_from("<QII", record, 9 + 16)
        compression = bytes(record[9 + 32:9 + 32 + clen]).decode()
        (rlen,) = struct.unpack_from("<Q", record, 9 + 32 + clen)
        rstart = 9 + 40 + clen
        records = _decompress(record[rstart:rstart + rlen], compression, usize)
        if len(records) != usize or (crc and zlib.crc32(records) != crc):
            return None
        chunk = np.frombuffer(records, dtype=np.uint8)
        offs = []
        for cid in ours:
            mi = entries[cid]
            head = data[mi:mi + 15]  # opcode, record length, channel, byte length of the pairs
            if len(head) != 15 or head[0] != 0x07:
                return None
            (n_bytes,) = struct.unpack_from("<I", head, 11)
            pairs = np.frombuffer(data[mi + 15:mi + 15 + n_bytes], dtype="<u8").reshape(-1, 2)
            offs.append(pairs[:, 1].astype(np.int64))
        off = np.sort(np.concatenate(offs))
        if off.size == 0:
            continue
        if off[0] < 0 or off[-1] + 31 > chunk.size or (chunk[off] != 0x05).any():
            return None
        rec_len = _le(chunk, off + 1, 8)
        if not np.isin(_le(chunk, off + 9, 2), ours).all():
            return None
        if (off + 9 + rec_len > chunk.size).any() or (rec_len < 22).any():
            return None
        starts, lengths = off + 31, rec_len - 22
        packed = np.zeros(starts.size, dtype=np.int64)  # keep only the topic's bytes
        np.cumsum(lengths[:-1], out=packed[1:])
        if (lengths == lengths[0]).all():  # one message size: gather whole rows
            mine = np.lib.stride_tricks.sliding_window_view(chunk, int(lengths[0]))[starts].ravel()
        else:
            mine = chunk[np.repeat(starts - packed, lengths) + np.arange(int(lengths.sum()))]
        out.append((mine, packed, lengths, _le(chunk, off + 15, 8)))
    return out


def _decompress(data: memoryview, compression: str, size: int) -> bytes | memoryview:
    if compression == "":
        return data
    if compression == "zstd":
        try:
            from compression import zstd  # type: ignore[import-not-found]  # Python >= 3.14; mypy checks 3.10
        except ImportError:
            from backports import zstd
        return zstd.decompress(data)
    if compression == "lz4":
        from lz4.frame import decompress

        return decompress(data)
    raise ValueError(f"unknown MCAP chunk compression {compression!r}")
