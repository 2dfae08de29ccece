"""Opening a recording with the ``rosbags`` package (imported only here, when a bag is read):
the path checked for its format ('bag': a ROS 1 ``.bag`` file; 'bag2' / 'mcap': a ROS 2 bag
folder, ``.db3`` or ``.mcap`` file; a stream, the temporary file it was spooled into), and any
failure of the container turned into one :class:`SlamevalError` line."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import TYPE_CHECKING

from slameval.core.errors import SlamevalError
from slameval.formats.text.source import local_path

if TYPE_CHECKING:
    from rosbags.highlevel import AnyReader


INSTALL_HINT = "pip install 'slameval[bag]'  (or: pip install rosbags)"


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


def unreadable(path: str, fmt: str, err: BaseException, line: int | None = None) -> SlamevalError:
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
        raise unreadable(path, fmt, e) from None
    try:
        yield reader
    except SlamevalError:
        raise
    except Exception as e:
        raise unreadable(path, fmt, e) from None
    finally:
        with suppress(Exception):
            reader.close()
