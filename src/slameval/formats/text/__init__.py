"""Reading numeric text tables (TUM, KITTI, EuRoC CSV) fast, with exact line-located errors.

Three readers give the same numbers bit for bit: files of ``ARROW_MIN_BYTES`` or more go to
pyarrow's CSV reader first (:mod:`.arrow`: C++ on every core), the rest and whatever it
declines to the vectorised numpy reader (its chunks and threads in :mod:`.chunked`, its float
parser in :mod:`.fastfloat`), and anything that one declines, and every error, to ``np.loadtxt`` with
a line-by-line diagnosis (:mod:`.loadtxt`), so a bad file gets ``FILE:LINE: what is wrong``.
What they share (the head of a file, the Table they give) is :mod:`.scan`; ``read_table``
here picks the reader.
"""

from __future__ import annotations

import os

import numpy as np

from slameval.core.errors import SlamevalError
from slameval.formats.text.chunked import read_fast
from slameval.formats.text.loadtxt import read_table_loadtxt, stamps_from_tokens
from slameval.formats.text.scan import NS_DIGITS, Head, Layouts, Table, read_bytes, scan_head
from slameval.formats.text.source import MAX_TRAJECTORY_BYTES, local_path, refuse_binary, unchanged

# files this large go to pyarrow's CSV reader first: below, importing it (~35 ms) costs more than it saves
ARROW_MIN_BYTES = 4 << 20


def read_table(path: str, layouts: Layouts, stamp_column: bool, what: str, ns_digits: int = NS_DIGITS) -> Table:
    """Rows of one of the column counts of ``layouts``, in its column groups; the first column
    exact ns when ``stamp_column``. Every field is checked, also those of no group.

    ``what`` names the format in error messages (``TUM``, ``KITTI``...). Stamps that are all
    integers of at least ``ns_digits`` digits are nanoseconds (EuRoC: any integer), others
    decimal seconds.

    Files of ``ARROW_MIN_BYTES`` or more go to pyarrow's reader first, the rest and what it
    declines to the vectorised numpy reader (:func:`.chunked.read_fast`); anything that one does not
    handle, and every error, to numpy's ``loadtxt`` and the line-by-line diagnosis. All three
    give bit-identical numbers.

    A stream (a pipe, a FIFO, ``-``) is read once into a temporary file (:mod:`.source`). A
    file whose size, modification time or inode differ after the reading from before it was
    written while it was read: an error, ``FILE: changed while reading``, whatever was read.
    """
    with unchanged(path):
        return _read_table(path, layouts, stamp_column, what, ns_digits)


def _read_table(path: str, layouts: Layouts, stamp_column: bool, what: str, ns_digits: int) -> Table:
    size = _size(path)
    if size > MAX_TRAJECTORY_BYTES:
        raise SlamevalError(f"{size >> 30} GiB, more than the {MAX_TRAJECTORY_BYTES >> 30} GiB a trajectory file may "
                            "have: not a trajectory (a device, a disk image?)", path)
    if size >= ARROW_MIN_BYTES:
        from slameval.formats.text.arrow import read_table_arrow

        table = read_table_arrow(path, layouts, stamp_column, ns_digits)
        if table is not None:
            return table
    columns = tuple(layouts)
    # pyarrow read every byte (a zero one declines it), or the file is small: the slower readers,
    # which read it whole and walk its lines, get none with zero bytes (found in pieces first)
    refuse_binary(path, local_path(path))
    parsed = read_fast(path, columns, stamp_column, ns_digits)
    if parsed is None:
        parsed = read_table_loadtxt(path, columns, stamp_column, what, ns_digits)
    v = parsed.values
    groups = tuple(np.take(v, g, axis=1, out=np.empty((v.shape[0], len(g))), mode="clip") for g in layouts[v.shape[1]])
    return Table(path, v.shape[0], v.shape[1], groups, parsed.stamps_ns, parsed.header, parsed.delimiter)


def _size(path: str) -> int:
    try:
        return os.path.getsize(local_path(path))
    except OSError:
        return 0


__all__ = ["ARROW_MIN_BYTES", "NS_DIGITS", "Head", "Layouts", "Table", "read_bytes", "read_table", "scan_head",
           "stamps_from_tokens"]
