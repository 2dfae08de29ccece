"""TF in a recording: every transform of a TF topic (tf2_msgs/TFMessage) and of its static
companion (``/tf_static``) as a :class:`~slameval.formats.tf.TfTree`, each message decoded
straight from its bytes (ROS 1 or little-endian CDR) or, for another definition, by rosbags."""

from __future__ import annotations

import struct
from typing import TYPE_CHECKING

import numpy as np

from slameval.core.errors import SlamevalError
from slameval.formats.bag_messages import TF_TYPES, deserialize, show_type, stamp_of, standard_definition
from slameval.formats.bag_storage import collect_messages
from slameval.formats.tf import TfTree, build_tree

if TYPE_CHECKING:
    from rosbags.highlevel import AnyReader


_U32 = struct.Struct("<I")
_ROS1_HEAD = struct.Struct("<IIII")  # seq, sec, nsec, frame_id length
_CDR_HEAD = struct.Struct("<iII")  # sec, nanosec, frame_id length
_F7 = struct.Struct("<7d")


def collect_tf_tree(reader: AnyReader, path: str, topics: dict, tf_topic: str, use_record_time: bool) -> TfTree:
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
            raise SlamevalError(f"topic {topic} has type {show_type(msgtype)}, not tf2_msgs/TFMessage", path)
        parse = _tf_cdr if reader.is2 else _tf_ros1
        fast = standard_definition(reader, msgtype)
        _, msgs = collect_messages(reader, path, topic)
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


def _static_topic(topics: dict, tf_topic: str) -> str | None:
    for cand in (tf_topic + "_static", "/tf_static", "tf_static"):
        if cand != tf_topic and cand in topics:
            return cand
    return None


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
    msg = deserialize(reader, path, raw, msgtype, topic, number)
    out = []
    for tr in msg.transforms:
        t, q = tr.transform.translation, tr.transform.rotation
        out.append((tr.header.frame_id, tr.child_frame_id, stamp_of(tr), (t.x, t.y, t.z, q.x, q.y, q.z, q.w)))
    return out
