"""Large numeric text tables through pyarrow's CSV reader: C++ on every core, without the GIL.

For the strict common case only: one delimiter (a space, or a comma), the same number of
fields on every line, no comment after the first data line, numbers as pyarrow and
``np.loadtxt`` both read them. Floats are rounded correctly by both, so the values are
bit-identical. Stamps go through Arrow's exact decimal type (nine decimals: nanoseconds), or
int64 for integer nanoseconds, so they are exact too. Anything else, and every error, returns
None: the numpy reader in :mod:`.text` then reads the file and names the bad line.
"""

from __future__ import annotations

import numpy as np

from .text import Table, _data_start, _looks_binary, _read_start, _split, scan_head


def read_table_arrow(path: str, columns: tuple[int, ...], stamp_column: bool, ns_digits: int) -> Table | None:
    """The table as :func:`.text.read_table` gives it, or None when the numpy reader must read it."""
    try:
        import pyarrow as pa
        import pyarrow.csv as pc
    except ImportError:
        return None
    try:
        with open(path, "rb") as f:
            head_bytes = _read_start(f)
    except OSError:
        return None
    if b"\x00" in head_bytes[:65536] or _looks_binary(head_bytes[:4096]):
        return None
    head = scan_head(head_bytes)
    start = _data_start(head_bytes)
    if head.first_data is None or start is None:
        return None
    first = head.first_data
    comma = b"," in first
    fields = _split(first, "," if comma else None)
    ncols = len(fields)
    # only lines exactly like "f0 f1 ... fn": one separator byte between fields, none around
    if ncols not in columns or first != (b"," if comma else b" ").join(fields):
        return None
    names = [f"c{i}" for i in range(ncols)]
    types = {name: pa.float64() for name in names}
    integer_ns = False
    if stamp_column:
        token = fields[0].lstrip(b"-")
        integer_ns = token.isdigit() and len(token) >= ns_digits
        types["c0"] = pa.int64() if integer_ns else pa.decimal128(19, 9)
    try:
        with pa.memory_map(path) as source:
            source.seek(start)
            table = pc.read_csv(
                source,
                read_options=pc.ReadOptions(column_names=names, block_size=1 << 22),
                parse_options=pc.ParseOptions(delimiter="," if comma else " ", quote_char=False),
                convert_options=pc.ConvertOptions(
                    column_types=types, null_values=[], strings_can_be_null=False, quoted_strings_can_be_null=False
                ),
            )
    except (pa.ArrowInvalid, pa.ArrowNotImplementedError, OSError):
        return None
    n = table.num_rows
    if n == 0 or any(table.column(i).null_count for i in range(ncols)):
        return None
    first_value = 1 if stamp_column else 0
    stamps = np.empty(n, dtype=np.int64) if stamp_column else None
    batches = []
    row = 0
    for batch in table.to_batches():
        k = batch.num_rows
        if k == 0:
            continue
        cols = [batch.column(j).to_numpy(zero_copy_only=True) for j in range(first_value, ncols)]
        if not all(np.isfinite(c).all() for c in cols):
            return None  # the numpy reader names the line
        if stamp_column:
            col = batch.column(0)
            if integer_ns:
                stamps[row : row + k] = col.to_numpy(zero_copy_only=True)
            else:  # decimal128 with 9 decimals: the unscaled 128-bit integer is the ns count
                words = np.frombuffer(col.buffers()[1], dtype=np.int64, count=2 * (col.offset + k))
                lo, hi = words[2 * col.offset :: 2], words[2 * col.offset + 1 :: 2]
                if (hi != (lo >> 63)).any():  # beyond int64 nanoseconds
                    return None
                stamps[row : row + k] = lo
            cols.insert(0, None)
        batches.append(tuple(cols))
        row += k
    return Table(path, n, ncols, stamps, head.header, "," if comma else None, batches=tuple(batches))
