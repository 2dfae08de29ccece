"""A topic's serialized messages in record order, gathered the fastest way the recording allows:
straight from the chunks of indexed MCAP files (:mod:`slameval.formats.mcap_index`) or from the
sqlite3 tables of a ROS 2 bag, else (ROS 1, compressed or unindexed storage) through rosbags'
reader."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from slameval.formats.bag_messages import SerializedMessages
from slameval.formats.bag_open import unreadable
from slameval.formats.mcap_index import read_mcap_topic

if TYPE_CHECKING:
    from rosbags.highlevel import AnyReader


def collect_messages(reader: AnyReader, path: str, topic: str) -> tuple[list, SerializedMessages]:
    """(connections, messages) of ``topic`` in record order: straight from the chunks of an
    indexed MCAP file or from the sqlite3 tables of a ROS 2 bag when possible, else (ROS 1,
    compressed or unindexed storage) through rosbags' reader."""
    conns = [c for c in reader.connections if c.topic == topic]
    expected = sum(int(c.msgcount or 0) for c in conns)
    storage = _storage_files(reader)
    if storage:
        try:
            msgs = read_mcap_topic(storage[1], topic) if storage[0] == "mcap" else _sqlite_read(storage[1], topic)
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
        raise unreadable(path, fmt, e, len(raws) + 1) from None
    return conns, SerializedMessages.from_list(raws, rec)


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


def _sqlite_read(files: list[Path], topic: str) -> SerializedMessages:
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
    msgs = SerializedMessages.from_list(list(map(itemgetter(1), rows)), rec)
    if len(files) > 1:
        order = np.argsort(rec, kind="stable")
        msgs = SerializedMessages(msgs.buf, msgs.starts[order], msgs.lengths[order], rec[order])
    return msgs
