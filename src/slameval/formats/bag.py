"""ROS 1 bags, ROS 2 bags (sqlite3 or MCAP storage) and MCAP files, without a ROS install.

The containers are read with the ``rosbags`` package (``pip install 'slameval[bag]'``),
imported only when a bag is read. Message types read:

- geometry_msgs/PoseStamped, PoseWithCovarianceStamped, TransformStamped, nav_msgs/Odometry:
  position and orientation; geometry_msgs/PointStamped: position only;
- the pose covariance of PoseWithCovarianceStamped and Odometry (ROS's 6x6 row-major: x y z,
  then rotations about the fixed X Y Z axes of the parent frame, header.frame_id): its position
  block in the parent frame, its rotation block turned into the body frame the Trajectory holds
  (C_body = R^T C_parent R); the cross terms are not kept; all zeros (ROS: unknown) is none;
- the linear velocity of Odometry's twist (m/s, in the child frame, child_frame_id), turned into
  the parent frame as the positions: v = R v_child (the Trajectory's ``velocities``); a topic
  whose twists are all zero (not filled in) has none;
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

This module is the public API and reads a pose topic; the recording is opened in
:mod:`slameval.formats.bag_open`, a topic's serialized messages gathered by
:mod:`slameval.formats.bag_storage` (indexed MCAP through :mod:`slameval.formats.mcap_index`),
decoded by :mod:`slameval.formats.bag_messages`, TF by :mod:`slameval.formats.bag_tf`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from slameval.core.errors import SlamevalError
from slameval.core.trajectory import Trajectory
from slameval.formats.bag_messages import (
    POSE_TYPES,
    TF_TYPES,
    decode_fixed,
    deserialize,
    show_type,
    stamp_of,
    standard_definition,
    values_of,
)
from slameval.formats.bag_open import open_bag
from slameval.formats.bag_storage import collect_messages
from slameval.formats.bag_tf import collect_tf_tree
from slameval.formats.text.source import unchanged
from slameval.formats.tf import TfTree, frame_name
from slameval.formats.validation import checked_trajectory

if TYPE_CHECKING:
    from rosbags.highlevel import AnyReader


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
    ``covariance`` (N, 6, 6) the pose covariances as stored (None for types without),
    ``twist_linear`` (N, 3) the twists' linear velocities as stored (child frame; None for
    types without)."""

    positions: np.ndarray
    quats_xyzw: np.ndarray | None
    stamps_ns: np.ndarray
    messages: np.ndarray
    topic: str
    msgtype: str
    frame_id: str
    child_frame_id: str
    covariance: np.ndarray | None = None
    twist_linear: np.ndarray | None = None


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
    twist = cols.twist_linear if cols.twist_linear is not None and cols.twist_linear.any() else None
    return checked_trajectory(
        cols.positions, cols.quats_xyzw, cols.stamps_ns, path,
        lambda row: int(cols.messages[row]), name, duplicates=duplicates,
        position_cov=None if cov is None else cov[:, :3, :3], orientation_cov=None if cov is None else cov[:, 3:, 3:],
        orientation_cov_frame="world", velocities=twist, velocity_frame="body",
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
            tree = collect_tf_tree(reader, path, topics, name, use_record_time)
            raise SlamevalError(
                f"{name} is a TF topic: give the frames as {name}:PARENT.CHILD or as `frames` PARENT CHILD; "
                f"frames: {', '.join(tree.frames) or '(none)'}", path)
        if msgtype not in POSE_TYPES:
            raise SlamevalError(
                f"topic {name} has type {show_type(msgtype)}, which slameval does not read; it reads "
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
        return collect_tf_tree(reader, path, topics, name, use_record_time)


def _kind(msgtype: str | None) -> str | None:
    if msgtype in POSE_TYPES:
        return "position" if POSE_TYPES[msgtype].n_values == 3 else "pose"
    return "tf" if msgtype in TF_TYPES else None


def _topics_text(reader: AnyReader) -> str:
    items = [f"{n} ({show_type(i.msgtype)}, {i.msgcount})" for n, i in sorted(reader.topics.items())]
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


def _read_pose_topic(reader: AnyReader, path: str, topic: str, msgtype: str, use_record_time: bool) -> BagColumns:
    layout = POSE_TYPES[msgtype]
    conns, msgs = collect_messages(reader, path, topic)
    n, rec = len(msgs), msgs.rec
    if n == 0:
        raise SlamevalError(f"topic {topic} has no messages", path)
    if any(c.msgtype != msgtype for c in conns):
        raise SlamevalError(f"topic {topic} mixes message types: {', '.join(sorted({c.msgtype for c in conns}))}",
                            path)
    cdr = bool(reader.is2)
    width = layout.width  # the pose (or point), then its covariance and twist
    if standard_definition(reader, msgtype):
        stamps, values, ok = decode_fixed(msgs, layout, cdr)
    else:
        stamps, values, ok = np.zeros(n, np.int64), np.zeros((n, width)), np.zeros(n, bool)
    for i in np.flatnonzero(~ok).tolist():  # anything the bulk decoder did not take
        msg = deserialize(reader, path, msgs.raw(i), msgtype, topic, i + 1)
        try:
            stamps[i], values[i] = stamp_of(msg), values_of(msg, layout)
        except AttributeError as e:
            raise SlamevalError(f"message of topic {topic} lacks a field of {show_type(msgtype)} ({e}): "
                                "not the standard definition", path, i + 1) from None
    first = deserialize(reader, path, msgs.raw(0), msgtype, topic, 1)
    frame_id = str(getattr(getattr(first, "header", None), "frame_id", ""))
    child = str(getattr(first, "child_frame_id", ""))
    if use_record_time:
        stamps = rec
    elif n > 1 and not stamps.any():
        raise SlamevalError(f"every header stamp of topic {topic} is 0 (the publisher did not stamp its messages); "
                            "use `use_record_time` to stamp them by record time", path)
    cov = values[:, 7:43].reshape(n, 6, 6) if layout.covariance else None  # checked by checked_trajectory
    twist = _finite(values[:, 43:46], path, topic) if layout.twist else None
    values = _finite(values[:, :layout.n_values], path, topic)
    quats = values[:, 3:7].copy() if layout.n_values == 7 else None
    return BagColumns(np.ascontiguousarray(values[:, :3]), quats, stamps, np.arange(1, n + 1), topic, msgtype,
                      frame_id, child, cov, twist)


def _finite(values: np.ndarray, path: str, topic: str) -> np.ndarray:
    finite = np.isfinite(values).all(axis=1)
    if not finite.all():
        row = int(np.argmin(finite))
        raise SlamevalError(f"message of topic {topic} has a value that is not finite (NaN or inf)", path, row + 1)
    return values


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
        raise SlamevalError(f"topic {name} has type {show_type(topics[name].msgtype)}, not a TF topic "
                            "(tf2_msgs/TFMessage); TF frames can only be given with a TF topic", path)
    tree = collect_tf_tree(reader, path, topics, name, use_record_time)
    if child is None:
        parent, child = _split_frames(parent or "", tree, path)
    stamps, pos, quats, messages = tree.trajectory(parent, child)
    if stamps.size == 0:
        raise SlamevalError(f"no time at which every TF transform from {parent!r} to {child!r} is known", path)
    return BagColumns(pos, quats, stamps, messages, f"{name}:{frame_name(parent)}.{frame_name(child)}",
                      topics[name].msgtype, frame_name(parent), frame_name(child))
