"""The message types a recording's pose topics may have and their decoding: the layout of each
standard stamped type (:data:`POSE_TYPES`), whether a recording defines a type as ROS does, the
serialized messages of a topic (:class:`SerializedMessages`), their bulk decoding with numpy
straight from the bytes (ROS 1 and little-endian CDR) and rosbags' full deserializer for the
rest. Stamps are int64 ns (header stamp sec * 1e9 + nanosec)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from slameval.core.errors import SlamevalError

if TYPE_CHECKING:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys.store import Typestore


@dataclass(frozen=True)
class MessageLayout:
    """A stamped message after its std_msgs/Header: an optional child_frame_id string, then
    ``n_values`` float64 (x y z [qx qy qz qw]), the 36 float64 of a pose covariance when
    ``covariance``, the 6 of a twist (linear x y z, angular x y z) when ``twist``, and ``tail``
    more bytes (the twist's covariance)."""

    child_string: bool
    n_values: int
    tail: int
    fields: tuple[str, ...]  # attribute path to the pose (or point) in the deserialized message
    covariance: bool = False
    twist: bool = False

    @property
    def width(self) -> int:
        """The float64 values read after the header: the pose, its covariance, the twist."""
        return self.n_values + 36 * self.covariance + 6 * self.twist


POSE_TYPES: dict[str, MessageLayout] = {
    "geometry_msgs/msg/PoseStamped": MessageLayout(False, 7, 0, ("pose",)),
    "geometry_msgs/msg/PoseWithCovarianceStamped": MessageLayout(False, 7, 0, ("pose", "pose"), True),
    "geometry_msgs/msg/TransformStamped": MessageLayout(True, 7, 0, ("transform",)),
    "nav_msgs/msg/Odometry": MessageLayout(True, 7, 36 * 8, ("pose", "pose"), True, True),
    "geometry_msgs/msg/PointStamped": MessageLayout(False, 3, 0, ("point",)),
}


TF_TYPES = ("tf2_msgs/msg/TFMessage", "tf/msg/tfMessage")
_TFMESSAGE_MSG = "geometry_msgs/TransformStamped[] transforms"


def show_type(msgtype: str | None) -> str:
    return (msgtype or "?").replace("/msg/", "/")


def _standard_store(is2: bool) -> Typestore:
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.LATEST if is2 else Stores.ROS1_NOETIC)
    if not is2:  # the noetic store lacks the TF message types
        types = {}
        for t in TF_TYPES:
            types.update(get_types_from_msg(_TFMESSAGE_MSG, t))
        store.register(types)
    return store


def standard_definition(reader: AnyReader, msgtype: str) -> bool:
    """Whether the recording defines ``msgtype`` as ROS does (then the bulk decoder applies)."""
    try:
        std = _standard_store(reader.is2)
        return reader.typestore.generate_msgdef(msgtype)[1] == std.generate_msgdef(msgtype)[1]
    except Exception:
        return False


@dataclass(frozen=True)
class SerializedMessages:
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
    def from_list(raws: list[bytes], rec: list[int] | np.ndarray) -> SerializedMessages:
        n = len(raws)
        lengths = np.fromiter(map(len, raws), dtype=np.int64, count=n)
        starts = np.zeros(n, dtype=np.int64)
        np.cumsum(lengths[:-1], out=starts[1:])
        return SerializedMessages(np.frombuffer(b"".join(raws), dtype=np.uint8), starts, lengths,
                                  np.array(rec, dtype=np.int64))


def deserialize(reader: AnyReader, path: str, raw: bytes, msgtype: str, topic: str, number: int) -> Any:
    try:
        return reader.deserialize(raw, msgtype)
    except Exception as e:
        detail = str(e).strip().splitlines()[0][:160] if str(e).strip() else type(e).__name__
        raise SlamevalError(f"message of topic {topic} cannot be decoded as {show_type(msgtype)}: truncated or "
                            f"corrupt? ({detail})", path, number) from None


def stamp_of(msg: Any) -> int:
    s = msg.header.stamp
    return int(s.sec) * 1_000_000_000 + int(s.nanosec)


def values_of(msg: Any, layout: MessageLayout) -> list[float]:
    """x y z [qx qy qz qw] [the 36 of the pose covariance] [the twist's 6] of a deserialized message."""
    obj = msg
    for f in layout.fields:
        obj = getattr(obj, f)
    if layout.n_values == 3:
        return [obj.x, obj.y, obj.z]
    p = obj.translation if hasattr(obj, "translation") else obj.position
    q = obj.rotation if hasattr(obj, "rotation") else obj.orientation
    cov = [float(x) for x in msg.pose.covariance] if layout.covariance else []
    twist = []
    if layout.twist:
        lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
        twist = [lin.x, lin.y, lin.z, ang.x, ang.y, ang.z]
    return [p.x, p.y, p.z, q.x, q.y, q.z, q.w, *cov, *twist]


def decode_fixed(msgs: SerializedMessages, layout: MessageLayout,
                 cdr: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bulk decoding of standard stamped messages straight from their bytes: (stamps_ns (N,),
    values (N, k), ok (N,)); rows not ok (another layout, big-endian CDR, damaged) are left to
    the full deserializer.

    ROS 1: seq u32, sec u32, nsec u32, frame_id (u32 length + bytes) [, child_frame_id], values
    (with a covariance: its 36 float64 follow the pose's 7; then a twist's 6).
    CDR: a 4-byte encapsulation header (00 01 = little endian), then sec i32, nanosec u32,
    frame_id (u32 length with the NUL + bytes), [4-aligned child_frame_id], 8-aligned values;
    alignment counts from the end of the encapsulation header.
    """
    n = len(msgs)
    k = layout.width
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
