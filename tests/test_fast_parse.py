"""The vectorised text reader (formats/text/: chunked.py with fastfloat.py) against numpy's loadtxt path, bit for bit.

Every file is read twice: by ``read_table`` (the fast reader, falling back per chunk or per
file) and by ``_read_table_loadtxt`` (np.loadtxt plus parse_seconds_ns, the reference); the
values must be the same float64 bit patterns and the stamps the same int64 nanoseconds, and a
bad file must give the same error.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from slameval import SlamevalError
from slameval.core.timestamps import parse_seconds_ns
from slameval.formats import text as tx
from slameval.formats.text import chunked
from slameval.formats.text.arrow import read_table_arrow
from slameval.formats.text.loadtxt import read_table_loadtxt


def _whole(columns, stamps):
    """A layout that keeps every value column, in one group."""
    return {c: (tuple(range(1 if stamps else 0, c)),) for c in columns}


def _both(path, columns=(8, 4), stamps=True, what="TUM"):
    fast = tx.read_table(str(path), _whole(columns, stamps), stamps, what)
    ref = read_table_loadtxt(str(path), columns, stamps, what)
    return fast, ref


def _values(t):
    """The value columns of a Table (its one group) or of the loadtxt reader's every column."""
    if isinstance(t, tx.Table):
        return t.groups[0]
    return t.values[:, 0 if t.stamps_ns is None else 1 :]


def _same(fast, ref):
    got, want = _values(fast), _values(ref)
    assert fast.n_rows == want.shape[0] and fast.n_cols == ref.values.shape[1]
    assert got.dtype == np.float64 and got.flags.c_contiguous
    assert np.array_equal(got.view(np.uint64), want.view(np.uint64))
    if ref.stamps_ns is None:
        assert fast.stamps_ns is None
    else:
        assert fast.stamps_ns.dtype == np.int64
        assert np.array_equal(fast.stamps_ns, ref.stamps_ns)
    assert fast.header == ref.header
    assert fast.delimiter == ref.delimiter


def _arrow(path, columns=(8, 4), stamps=True, ns_digits=tx.NS_DIGITS):
    """pyarrow's reader on any file, whatever its size (read_table sends it only large ones)."""
    return read_table_arrow(str(path), _whole(columns, stamps), stamps, ns_digits)


def _read_fast_only(path, columns, stamps):
    """_read_fast, and how many chunks it left to np.loadtxt."""
    declined = []
    original = chunked._chunk_loadtxt
    chunked._chunk_loadtxt = lambda *a: declined.append(1) or original(*a)
    try:
        return chunked.read_fast(str(path), columns, stamps), len(declined)
    finally:
        chunked._chunk_loadtxt = original


def _check(tmp_path, text: bytes | str, columns=(8, 4), stamps=True, fast_expected=True, name="t.txt",
           arrow_expected=False):
    """The readers agree: the vectorised one (with ``fast_expected`` it read every chunk) and,
    when it takes the file (it must with ``arrow_expected``), pyarrow's, with the loadtxt path."""
    path = tmp_path / name
    path.write_bytes(text.encode() if isinstance(text, str) else text)
    if fast_expected:
        table, declined = _read_fast_only(path, columns, stamps)
        assert table is not None and declined == 0, "the fast reader declined"
    fast, ref = _both(path, columns, stamps)
    _same(fast, ref)
    arrow = _arrow(path, columns, stamps)
    assert arrow is not None or not arrow_expected, "pyarrow's reader declined"
    if arrow is not None:
        _same(arrow, ref)
    return fast


def _random_tokens(rng, n: int) -> list[str]:
    """Decimal numbers in the spellings trajectory files use, and some unusual ones."""
    kinds = rng.integers(0, 12, n)
    mag = 10.0 ** rng.uniform(-30, 30, n)
    x = rng.normal(size=n) * np.where(rng.random(n) < 0.7, 10.0 ** rng.uniform(-5, 6, n), mag)
    out = []
    for k, v in zip(kinds.tolist(), x.tolist()):
        if k == 0:
            out.append(repr(v))
        elif k == 1:
            out.append(f"{v:.18e}")
        elif k == 2:
            out.append(f"{v:.6f}")
        elif k == 3:
            out.append(f"{v:.9g}")
        elif k == 4:
            out.append(f"{v:.17g}")
        elif k == 5:
            out.append(f"{v:E}")
        elif k == 6:  # many digits, any dot position, maybe signed, maybe leading zeros
            nd = int(rng.integers(1, 23))
            digits = "".join(rng.choice(list("0123456789"), nd))
            cut = int(rng.integers(0, nd + 1))
            tok = digits[:cut] + "." + digits[cut:] if rng.random() < 0.8 else digits
            if tok == ".":
                tok = "0."
            out.append(rng.choice(["", "-", "+"]) + tok)
        elif k == 7:  # exponent spellings
            m = f"{abs(v):.{int(rng.integers(0, 17))}e}".split("e")[0]
            e = int(rng.integers(-40, 40))
            out.append(
                f"{'-' if v < 0 else ''}{m}{rng.choice(['e', 'E'])}{rng.choice(['', '+', '-'])}"
                f"{abs(e):0{int(rng.integers(1, 4))}d}"
            )
        elif k == 8:
            out.append(
                rng.choice(
                    [
                        "0",
                        "-0",
                        "0.0",
                        "-0.0",
                        "1",
                        "+1",
                        ".5",
                        "-.5",
                        "5.",
                        "1e5",
                        "1E+0",
                        "0.000",
                        "1e-300",
                        "-2.5e-320",
                        "1e308",
                        "123456789012345678",
                    ]
                )
            )
        elif k == 9:  # 17 significant digits near the float64 limits of exactness
            out.append(f"{v:.16e}")
        elif k == 10:
            out.append(f"{v:.3f}")
        else:
            out.append(str(float(np.float32(v))))
    return out


def _rows(tokens: list[str], ncols: int, sep=" ", eol="\n") -> str:
    rows = [sep.join(tokens[i : i + ncols]) for i in range(0, len(tokens) - ncols + 1, ncols)]
    return eol.join(rows) + eol


def _stamps(rng, n: int) -> list[str]:
    ns = 1_700_000_000 * 10**9 + np.cumsum(rng.integers(1, 10**8, n))
    sec, frac = np.divmod(ns, 10**9)
    digits = rng.integers(0, 10, n)
    out = []
    for s, f, d in zip(sec.tolist(), frac.tolist(), digits.tolist()):
        text = f"{s}.{f:09d}"
        out.append(text[: len(text) - 9 + d] if d else str(s))
    return out


@pytest.mark.parametrize("seed", range(6))
def test_random_values_bit_identical(tmp_path, seed):
    rng = np.random.default_rng(seed)
    n = 3000
    tokens = _random_tokens(rng, n * 7)
    stamps = _stamps(rng, n)
    rows = [stamps[i] + " " + " ".join(tokens[7 * i : 7 * i + 7]) for i in range(n)]
    fast = _check(tmp_path, "\n".join(rows) + "\n", arrow_expected=True)
    assert (fast.n_rows, fast.n_cols) == (n, 8)


@settings(max_examples=300, deadline=None)
@given(st.floats(allow_nan=False, allow_infinity=False, width=64))
def test_repr_and_formats_of_any_float(tmp_path_factory, x):
    d = tmp_path_factory.mktemp("f")
    toks = [
        repr(x),
        f"{x:.18e}",
        f"{x:.17g}",
        f"{x:.6f}" if abs(x) < 1e15 else "1.5",
        f"{x:e}",
        f"{-x!r}",
        f"{x:.12g}",
        "0.1",
    ]
    _check(d, "1.5 " + " ".join(toks[:7]) + "\n2.5 " + " ".join(toks[1:8]) + "\n", fast_expected=False)


@settings(max_examples=300, deadline=None)
@given(
    st.text(alphabet="0123456789", min_size=1, max_size=24),
    st.integers(0, 24),
    st.sampled_from(["", "-", "+"]),
    st.one_of(st.none(), st.integers(-45, 45)),
)
def test_digit_strings(tmp_path_factory, digits, cut, sign, exp):
    tok = sign + digits[:cut] + "." + digits[cut:]
    if exp is not None:
        tok += f"e{exp}"
    d = tmp_path_factory.mktemp("d")
    _check(d, f"1 {tok} {tok} {tok}\n2 0 {tok} 1\n", fast_expected=False)


def test_typical_files_take_the_fast_path(tmp_path):
    rng = np.random.default_rng(1)
    q = rng.normal(size=(500, 4))
    body = "".join(
        f"{1311868164.363181 + i * 0.033:.6f} {p[0]:.9f} {p[1]:.9f} {p[2]:.9f} {a:.9f} {b:.9f} {c:.9f} {w:.9f}\n"
        for i, (p, (a, b, c, w)) in enumerate(zip(rng.normal(size=(500, 3)), q))
    )
    _check(tmp_path, "# ground truth\n# timestamp tx ty tz qx qy qz qw\n" + body, arrow_expected=True)
    # numpy savetxt's %.18e (stamps too), as in evo's example files
    arr = np.column_stack([1.403715529112143517e09 + np.arange(400) * 0.1, rng.normal(size=(400, 7))])
    text = "".join(" ".join(f"{v:.18e}" for v in r) + "\n" for r in arr)
    _check(tmp_path, text, name="sci.txt", arrow_expected=True)


def test_commas_spaces_tabs_crlf_comments_blank_lines(tmp_path):
    rng = np.random.default_rng(2)
    tokens = _random_tokens(rng, 8 * 200)
    stamps = _stamps(rng, 200)
    rows = [[stamps[i]] + tokens[8 * i + 1 : 8 * i + 8] for i in range(200)]
    plain = "\n".join(" ".join(r) for r in rows) + "\n"
    _check(tmp_path, plain.replace("\n", "\r\n"), name="crlf.txt", arrow_expected=True)
    _check(tmp_path, "\n".join(",".join(r) for r in rows) + "\n", name="c.csv", arrow_expected=True)
    _check(tmp_path, "\n".join(", ".join(r) for r in rows) + "\r\n", name="cs.csv")
    _check(tmp_path, "\n".join("\t".join(r) for r in rows) + "\n", name="tab.txt")
    _check(tmp_path, "\n".join("  " + "   ".join(r) + " " for r in rows) + "\n\n\n", name="sp.txt")
    _check(tmp_path, plain.rstrip("\n"), name="noeol.txt")
    lines = plain.splitlines()
    lines.insert(50, "# a comment in the middle")
    lines.insert(70, "")
    lines[90] += "  # inline"
    lines.insert(120, "% matlab comment")
    _check(tmp_path, "\n".join(lines) + "\n", name="comments.txt", fast_expected=False)
    _check(tmp_path, "timestamp x y z qx qy qz qw\n" + plain, name="header.txt", arrow_expected=True)
    _check(
        tmp_path, "#timestamp [ns],x,y,z,qw,qx,qy,qz\n" + "\n".join(",".join(r) for r in rows) + "\n", name="hdr.csv"
    )


def test_euroc_integer_ns_and_position_only(tmp_path):
    rng = np.random.default_rng(3)
    ns = 1403636579758555392 + np.cumsum(rng.integers(1, 10**7, 300))
    v = rng.normal(size=(300, 16))
    text = "#timestamp [ns],p_RS_R_x [m]\n" + "".join(
        f"{s}," + ",".join(f"{x:.6f}" for x in r) + "\n" for s, r in zip(ns.tolist(), v)
    )
    fast = _check(tmp_path, text, columns=(8, 11, 14, 17), name="gt.csv", arrow_expected=True)
    assert np.array_equal(fast.stamps_ns, ns)
    text4 = "".join(f"{s} {a!r} {b!r} {c!r}\n" for s, (a, b, c) in zip(_stamps(rng, 300), v[:, :3].tolist()))
    _check(tmp_path, text4, name="pos.txt")


def test_kitti_and_times_files(tmp_path):
    rng = np.random.default_rng(4)
    m = rng.normal(size=(300, 12))
    _check(
        tmp_path, "".join(" ".join(f"{x:.6e}" for x in r) + "\n" for r in m), columns=(12,), stamps=False, name="k.txt"
    )
    _check(
        tmp_path, "".join(" ".join(f"{x:.9f}" for x in r) + "\n" for r in m), columns=(12,), stamps=False, name="k2.txt"
    )
    times = "".join(f"{t:e}\n" for t in np.cumsum(rng.random(300)))
    _check(tmp_path, times, columns=(1,), name="times.txt")


def test_exact_nanosecond_stamps(tmp_path):
    cases = [
        b"1305031910.771502",
        b"1.403715529112143517e+09",
        b"1403638158.1950969696",
        b"-1.5",
        b"12",
        b"+3.25E-1",
        b"0.0000000005",
        b"1700000000.000000000",
        b"1700000000.0000000004999",
        b"1700000000.0000000005",
        b"9.2e9",
        b"1403638158.195096969999999",
        b"0",
        b"-0.0",
    ]
    text = b"".join(c + b" 1 2 3\n" for c in cases)
    fast = _check(tmp_path, text)
    expected, ok = parse_seconds_ns(np.array(cases))
    assert ok.all()
    assert np.array_equal(fast.stamps_ns, expected)


def test_many_chunks_threads_and_mixed_chunks(tmp_path, monkeypatch):
    monkeypatch.setattr(chunked, "_CHUNK", 4096)
    monkeypatch.setattr(chunked, "_THREADS_FROM", 4 * 4096)
    monkeypatch.setattr(chunked, "_cores", lambda: 2)  # worker threads, even on one CPU
    rng = np.random.default_rng(5)
    n = 4000
    tokens = _random_tokens(rng, 7 * n)
    stamps = _stamps(rng, n)
    lines = [stamps[i] + " " + " ".join(tokens[7 * i : 7 * i + 7]) for i in range(n)]
    _check(tmp_path, "\n".join(lines) + "\n", name="many.txt")
    lines.insert(2000, "# a comment: this chunk is read by np.loadtxt")
    lines.insert(3000, "")
    _check(tmp_path, "\n".join(lines) + "\n", name="mixed.txt", fast_expected=False)
    table, declined = _read_fast_only(tmp_path / "mixed.txt", (8, 4), True)
    assert table is not None and declined == 1  # the blank line is fine for the fast parser
    # integer stamps in some chunks only: the whole file is decimal seconds
    mixed = [f"{1700000000 + i}" + (".5" if i > 3000 else "") + " 1 2 3" for i in range(n)]
    _check(tmp_path, "\n".join(mixed) + "\n", name="intmix.txt")


@pytest.mark.parametrize(
    "text",
    [
        "1 2 3 4 5 6 7 8\n1 2 3 4 5 6 7\n",
        "1 2 3 4 5 6 7 8\n1 2 3 4 x 6 7 8\n",
        "1 2 3 4 5 6 7 8\n1 2 3 4 5 6 7 1.2.3\n",
        "1 2 3 4 5 6 7 8\n1 2 3 4 5 6 7 nan\n",
        "1 2 3 4 5 6 7 8\n1 2 3 4 5 6 7 1e999\n",
        "1 2 3 4 5 6 7 8\nabc 2 3 4 5 6 7 8\n",
        "1 2 3 4 5 6 7 8\n1e 2 3 4 5 6 7 8\n",
        "1,2,3,4,5,6,7,8\n1,2,,4,5,6,7,8\n",
        "1,2,3,4,5,6,7,8,\n1,2,3,4,5,6,7,8,\n",
        "1 2 3 4 5 6 7 8\r1 2 3 4 5 6 7 8\n",
        "1 2 3 4 5 6 7 8\n1 2 3 4 5 6 7 8\r1 2 3 4 5 6 7 8\n",  # a lone CR after the first line
        "\ufeff1 2 3 4 5 6 7 8\n1 2 3 4 5 6 7 8\n",  # a byte-order mark
        "1403715273262142976 1 2 3 4 5 6 7\n0x137B0E1F2A3C4D5E 1 2 3 4 5 6 7\n",  # hexadecimal ns
        "1403715273262142976 1 2 3 4 5 6 7\n14037152732621429760 1 2 3 4 5 6 7\n",  # beyond int64
        "9999999999999999999 1 2 3 4 5 6 7\n",
        "1 2 3\n4 5 6\n",
        "# only comments\n",
        "",
    ],
)
def test_errors_are_those_of_the_loadtxt_path(tmp_path, text):
    path = tmp_path / "bad.txt"
    path.write_text(text)
    errors = []
    for read in (tx.read_table, read_table_loadtxt):
        try:
            table = read(str(path), _whole((8, 4), True) if read is tx.read_table else (8, 4), True, "TUM")
            stamps = None if table.stamps_ns is None else table.stamps_ns.tobytes()
            errors.append(("ok", _values(table).tobytes(), stamps))
        except SlamevalError as e:
            errors.append(("error", str(e)))
    assert errors[0] == errors[1]
    arrow = _arrow(path)
    assert arrow is None or errors[0] == ("ok", _values(arrow).tobytes(), arrow.stamps_ns.tobytes())


def test_bad_stamps_are_errors_of_the_loadtxt_path(tmp_path, monkeypatch):
    monkeypatch.setattr(chunked, "_CHUNK", 256)
    path = tmp_path / "s.txt"
    lines = [f"{1700000000 + i}.5 1 2 3" for i in range(100)]
    lines[60] = "1e99 1 2 3"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(SlamevalError) as fast:
        tx.read_table(str(path), _whole((8, 4), True), True, "TUM")
    with pytest.raises(SlamevalError) as ref:
        read_table_loadtxt(str(path), (8, 4), True, "TUM")
    assert str(fast.value) == str(ref.value) and ":61:" in str(fast.value)


def test_the_head_alone_scans_as_the_whole_file(tmp_path):
    long_comments = "".join(f"# comment line {i} " + "x" * 80 + "\n" for i in range(2000))
    for name, text in [
        ("a.txt", "# c\n1 2 3 4 5 6 7 8\n" * 3),
        ("b.txt", long_comments + "timestamp x y z\n" + "1 2 3 4\n" * 50000),
        ("c.txt", "1 2 3 4"),
        ("d.csv", "#timestamp [ns],x\n1403636579758555392,1,2,3,4,5,6,7\n"),
        ("e.txt", "x y z\n"),
    ]:
        path = tmp_path / name
        path.write_text(text)
        head = tx.read_bytes(str(path), head_only=True)
        assert tx.scan_head(head) == tx.scan_head(tx.read_bytes(str(path)))
        assert len(head) < path.stat().st_size or len(text) < 200_000
    with pytest.raises(SlamevalError, match="no such file"):
        tx.read_bytes(str(tmp_path / "missing.txt"), head_only=True)
    with pytest.raises(SlamevalError, match="directory"):
        tx.read_bytes(str(tmp_path), head_only=True)
    (tmp_path / "bin.txt").write_bytes(b"\x00\x01" * 100)
    with pytest.raises(SlamevalError, match="binary"):
        tx.read_bytes(str(tmp_path / "bin.txt"), head_only=True)


@pytest.mark.parametrize(
    "name, columns, stamps, ns_digits",
    [  # the fixtures are written in the spellings of the real files: TUM's 4 decimals and comment
        # lines, ORB-SLAM's 9 decimals, numpy's %.18e, EuRoC's integer ns CSV, KITTI's %e and %.9f
        ("tum_groundtruth.txt", (8, 4), True, tx.NS_DIGITS),
        ("tum_estimate.txt", (8, 4), True, tx.NS_DIGITS),
        ("tum_keyframes_mono.txt", (8, 4), True, tx.NS_DIGITS),
        ("euroc_estimate.txt", (8, 4), True, tx.NS_DIGITS),
        ("euroc_groundtruth.csv", (8, 11, 14, 17), True, 1),
        ("kitti_groundtruth.txt", (12,), False, tx.NS_DIGITS),
        ("kitti_estimate.txt", (12,), False, tx.NS_DIGITS),
        ("kitti_times.txt", (1,), True, tx.NS_DIGITS),
    ],
)
def test_pyarrow_reads_the_fixture_files_bit_identically(synthetic, name, columns, stamps, ns_digits):
    path = synthetic(name)
    arrow = _arrow(path, columns, stamps, ns_digits)
    assert arrow is not None, "pyarrow's reader declined"
    _same(arrow, read_table_loadtxt(path, columns, stamps, "TUM", ns_digits))


def test_large_files_go_to_pyarrow(tmp_path, monkeypatch):
    rng = np.random.default_rng(7)
    rows = [f"{1700000000 + i * 0.01:.9f} " + " ".join(map(repr, rng.normal(size=7).tolist())) for i in range(2000)]
    path = tmp_path / "big.txt"
    path.write_text("# big\n" + "\n".join(rows) + "\n")
    called = []
    monkeypatch.setattr(tx, "ARROW_MIN_BYTES", path.stat().st_size)
    monkeypatch.setattr(tx, "read_fast", lambda *a: called.append("numpy"))
    table = tx.read_table(str(path), _whole((8, 4), True), True, "TUM")
    assert called == [], "read by pyarrow"
    _same(table, read_table_loadtxt(str(path), (8, 4), True, "TUM"))
    monkeypatch.setattr(tx, "ARROW_MIN_BYTES", path.stat().st_size + 1)
    tx.read_table(str(path), _whole((8, 4), True), True, "TUM")
    assert called == ["numpy"], "smaller files go to the numpy reader"


def test_pyarrow_pieces_and_growth(tmp_path, monkeypatch):
    """Pieces cut at line ends, read into the three buffers, rows beyond the size estimate,
    and a bad line in a late piece (declined: numpy names it)."""
    import slameval.formats.text.arrow as ta

    monkeypatch.setattr(ta, "PIECE_BYTES", 50_000)
    sources = []
    real_read = ta._Read
    monkeypatch.setattr(ta, "_Read", lambda *a: sources.append("_Read") or real_read(*a))
    rng = np.random.default_rng(8)
    long_rows = [f"{1700000000 + i}.123456789 " + " ".join(map(repr, rng.normal(size=7).tolist())) for i in range(2000)]
    short_rows = [f"{1800000000 + i} 1 2 3 4 5 6 7" for i in range(30000)]
    text = "\n".join(long_rows + short_rows) + "\n"
    fast = _check(tmp_path, text, name="pieces.txt", arrow_expected=True)
    assert fast.n_rows == 32000
    lines = text.splitlines()
    lines[31000] = "1800031000 1 2 3 4 5 6 nan"
    path = tmp_path / "late_nan.txt"
    path.write_text("\n".join(lines) + "\n")
    assert _arrow(path) is None
    with pytest.raises(SlamevalError, match=":31001:"):
        tx.read_table(str(path), _whole((8, 4), True), True, "TUM")
    assert set(sources) == {"_Read"}
    # a line longer than a piece and its 64 KiB look-ahead: declined, and the numpy reader names it
    lines = text.splitlines()
    lines[100] = lines[100].split()[0] + " 1" * 40_000
    path = tmp_path / "long_line.txt"
    path.write_text("\n".join(lines) + "\n")
    assert _arrow(path) is None
    with pytest.raises(SlamevalError, match=":101:"):
        tx.read_table(str(path), _whole((8, 4), True), True, "TUM")



def test_pyarrow_declines_without_leaving_threads_or_state_behind(tmp_path, monkeypatch):
    import gc
    import threading
    import weakref

    import slameval.formats.text.arrow as ta

    monkeypatch.setattr(ta, "PIECE_BYTES", 20_000)
    outputs = []
    real_output = ta._Output
    monkeypatch.setattr(ta, "_Output", lambda *a: outputs.append(o := real_output(*a)) or o)
    rows = [f"{1800000000 + i} 1 2 3 4 5 6 7" for i in range(20000)]
    rows[15000] = "1800015000 1 2 3 4 5 6 x"  # Arrow raises on a helper thread, late in the file
    path = tmp_path / "late_bad.txt"
    path.write_text("\n".join(rows) + "\n")
    before = threading.active_count()
    gc.disable()  # so that nothing is freed but by reference counting, as in the command line
    try:
        assert _arrow(path) is None
        alive = weakref.ref(outputs.pop())
        assert alive() is None, "the reader's state outlived the call (a reference cycle)"
        assert threading.active_count() == before
    finally:
        gc.enable()


@pytest.mark.parametrize("where", ["waiting for a piece", "parsing"])
def test_pyarrow_reader_interrupted_raises_the_interrupt_not_a_decline(tmp_path, monkeypatch, where):
    """A Ctrl-C while pyarrow's reader waits for its helper thread, or while it parses (in the
    caller's thread), is the KeyboardInterrupt, never a declined file read again by numpy
    (issue 15, F9); the helper is stopped before the call returns."""
    import os
    import signal
    import threading
    import time

    import slameval.formats.text.arrow as ta

    monkeypatch.setattr(ta, "PIECE_BYTES", 20_000)
    rows = [f"{1800000000 + i} 1 2 3 4 5 6 7" for i in range(20000)]
    path = tmp_path / "ok.txt"
    path.write_text("\n".join(rows) + "\n")
    real_read = ta._Read

    class SlowRead(real_read):
        def __init__(self, *a):
            super().__init__(*a)
            pieces = self.pieces

            def slow():
                for i, piece in enumerate(pieces):
                    if i == 3 and where == "waiting for a piece":
                        threading.Timer(0.05, os.kill, (os.getpid(), signal.SIGINT)).start()
                        time.sleep(0.5)  # on the helper thread: the caller waits in result()
                    yield piece

            self.pieces = slow()

    monkeypatch.setattr(ta, "_Read", SlowRead)
    if where == "parsing":
        import pyarrow.csv as pc

        real_read_csv, calls = pc.read_csv, []

        def interrupted(*a, **kw):
            calls.append(1)
            if len(calls) == 3:
                raise KeyboardInterrupt  # as the handler raises it when read_csv returns
            return real_read_csv(*a, **kw)

        monkeypatch.setattr(pc, "read_csv", interrupted)
    before = threading.active_count()
    with pytest.raises(KeyboardInterrupt):
        _arrow(path)
    assert threading.active_count() == before, "the helper thread outlived the call"
    monkeypatch.undo()
    again = _arrow(path)  # and the reader works on: loadtxt's table
    assert again is not None
    _same(again, _both(path, (8, 4), True)[1])
