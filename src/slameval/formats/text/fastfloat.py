"""The hand-written fast float parser: one chunk of a numeric text table (whole lines, padded
with zero bytes) to float64 values, correctly rounded as ``np.loadtxt`` rounds them, and its
first column to exact nanoseconds, by numpy operations on the chunk's bytes (SWAR digits, x87
extended precision); None where it cannot decide and ``np.loadtxt`` must read the chunk."""

from __future__ import annotations

import re
import sys

import numpy as np

from slameval.core.timestamps import parse_seconds_ns

# ---------------------------------------------------------------------------------------------
# The vectorised reader.
#
# The file is read in chunks of whole lines; each chunk is parsed by numpy operations on its
# bytes, in worker threads for big files (numpy releases the GIL). Per chunk:
#   1. separators (bytes <= 32, and ',' for CSV) give the fields; the structure is checked
#      (every line has the same number of fields, every ',' between two of them);
#   2. each field's mantissa (sign, digits, '.') is gathered as a 24-byte window ending at its
#      last byte, masked to its digits (the dot read as a 0), validated and turned into three
#      8-digit groups with SWAR arithmetic on uint64 words; the exponent after 'e' likewise;
#   3. its value is -+M * 10**E with M < 2**64 an exact integer, computed by one x87 extended
#      operation on exact operands (M, and 10**|E| for |E| <= 27) rounded to 64 bits, then to
#      53: that double rounding is exact unless the first result lies half-way between two
#      doubles, which its low 11 bits show, and then Python's float() decides, as it does for
#      whatever else the fast path does not cover. Every path rounds correctly, as np.loadtxt
#      does (it calls PyOS_string_to_double), so the numbers are bit-identical to loadtxt's;
#   4. the first column's exact nanoseconds come from the same M and E, in integers, with
#      parse_seconds_ns's rounding (the 10th decimal, half up).
# A chunk with anything else (comments, odd separators, malformed fields) is read by
# np.loadtxt; a file with an error is read again by read_table_loadtxt, which names it.
# ---------------------------------------------------------------------------------------------

PAD = 32  # zero bytes before and after a chunk, so that every window stays inside
_WIN = 24  # bytes of the mantissa window (sign, digits and dot)
_NMASK = (_WIN + 1) * (_WIN + 1) * 2  # mask rows by (mantissa length, digits after dot, sign)
_U64 = np.uint64
_ZEROS = _U64(0x3030303030303030)
_ADD76 = _U64(0x7676767676767676)
_HIGH = _U64(0x8080808080808080)
_LANES8 = _U64(0x00FF00FF00FF00FF)
_LANES16 = _U64(0x0000FFFF0000FFFF)
_MUL1, _MUL2, _MUL3 = _U64(10 * 256 + 1), _U64(100 * 65536 + 1), _U64(10000 * 2**32 + 1)
_SH8, _SH16, _SH32 = _U64(8), _U64(16), _U64(32)
_TWO53 = _U64(1 << 53)
_I64_MAX = (1 << 63) - 1
# a decimal number that loadtxt and float() both take
_NUMBER = re.compile(rb"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_tables_cache: dict = {}


def _tables() -> dict:
    """Masks and powers of ten, built on first use (nothing at import)."""
    if _tables_cache:
        return _tables_cache
    t: dict = {}
    pos = np.arange(_WIN)
    lm = np.arange(_WIN + 1)[:, None, None, None]  # mantissa length
    code = np.arange(_WIN + 1)[None, :, None, None]  # digits after the dot; _WIN: no dot
    sign = np.arange(2)[None, None, :, None]
    keep = (pos >= _WIN - lm) & ~((sign == 1) & (pos == _WIN - lm)) & (pos != _WIN - 1 - code)
    masks = np.where(keep, 0xFF, 0).astype(np.uint8).reshape(_NMASK, _WIN)
    masks = np.concatenate([masks, np.zeros((1, _WIN), np.uint8)])  # row _NMASK: nothing
    t["masks"] = np.ascontiguousarray(masks).view("<u8").astype(np.uint64)
    pos8 = np.arange(8)
    le = np.arange(9)[:, None, None]  # exponent length after the 'e' (sign and digits)
    esign = np.arange(2)[None, :, None]
    ekeep = (pos8 >= 8 - le) & ~((esign == 1) & (pos8 == 8 - le))
    emasks = np.where(ekeep, 0xFF, 0).astype(np.uint8).reshape(-1, 8)
    t["emasks"] = np.ascontiguousarray(emasks).view("<u8").reshape(-1).astype(np.uint64)
    t["p10f"] = 10.0 ** np.arange(_WIN + 2)
    t["p10f_signed"] = (t["p10f"][:23, None] * np.array([1.0, -1.0])[None, :]).reshape(-1)
    t["p10u"] = np.array([10**k for k in range(20)], dtype=np.uint64)
    t["p9u"] = np.array([9 * 10**k % 2**64 for k in range(_WIN + 1)], dtype=np.uint64)
    t["ns_limit"] = np.array([_I64_MAX // 10**k for k in range(19)], dtype=np.uint64)
    t["group"] = np.array([1e16, 1e8, 1.0])
    t["group_u"] = np.array([10**16, 10**8, 1], dtype=np.uint64)
    ld = np.longdouble
    p10l = ld(10) ** np.arange(28).astype(ld)  # exact up to 10**27 with a 64-bit mantissa
    t["p10l_signed"] = (p10l[:, None] * np.array([1, -1]).astype(ld)[None, :]).reshape(-1)
    probe = np.array([1.5, 3.0], dtype=ld)
    # x87 extended precision stored in 16 bytes: the first 8 are the 64-bit mantissa
    t["x87"] = bool(
        np.finfo(ld).nmant == 63
        and ld().itemsize == 16
        and sys.byteorder == "little"
        and probe.view(np.uint64)[::2].tolist() == [0xC000000000000000, 0xC000000000000000]
    )
    _tables_cache.update(t)
    return _tables_cache


class Chunk:
    """One chunk's rows, and its first column as stamps when asked for (a plain class: a
    dataclass costs import time)."""

    __slots__ = ("values", "ns", "ns_ok", "ints", "integral", "first_len")

    def __init__(self, values: np.ndarray):
        self.values = values
        self.ns: np.ndarray | None = None  # first column as decimal seconds -> ns
        self.ns_ok = True  # every one of them ok for parse_seconds_ns
        self.ints: np.ndarray | None = None  # first column as integers, when all are
        self.integral = False  # every first-column field is [-]digits
        self.first_len = 0  # length of the first field without its leading '-'


def stamps_of_tokens(chunk: Chunk, tokens: np.ndarray) -> None:
    """The stamp fields of ``chunk`` from their text, as stamps_from_tokens treats them."""
    chunk.integral = bool(np.char.isdigit(np.char.lstrip(tokens, b"-")).all())
    chunk.first_len = len(tokens[0].lstrip(b"-"))
    chunk.ints = None
    if chunk.integral:
        try:
            chunk.ints = tokens.astype(np.int64)
        except (ValueError, OverflowError):
            pass
    chunk.ns, ok = parse_seconds_ns(tokens)
    chunk.ns_ok = bool(ok.all())


def _tokens(b: np.ndarray, lo: int, hi: int, ncols: int, comma: bool) -> tuple[np.ndarray, np.ndarray] | None:
    """(start, end) byte offsets of every field in row-major order, or None."""
    region = b[lo:hi]
    sep = region <= 32
    if comma:
        sep |= region == 44
    seps = np.flatnonzero(sep)
    seps += lo
    sb = b.take(seps)
    if seps.size % ncols == 0:
        grid = sb.reshape(-1, ncols)
        if (grid[:, -1] == 10).all() and (ncols == 1 or (grid[:, :-1] == (44 if comma else 32)).all()):
            starts = np.empty_like(seps)
            starts[0] = lo
            np.add(seps[:-1], 1, out=starts[1:])
            if (seps > starts).all():
                return starts, seps
    return _tokens_general(b, lo, seps, sb, ncols, comma)


def _tokens_general(
    b: np.ndarray, lo: int, seps: np.ndarray, sb: np.ndarray, ncols: int, comma: bool
) -> tuple[np.ndarray, np.ndarray] | None:
    """Fields when separators are not one byte each (CRLF, tabs, runs of blanks, blank lines)."""
    allowed = (sb == 32) | (sb == 9) | (sb == 10) | (sb == 13)
    if comma:
        allowed |= sb == 44
    if not allowed.all():
        return None
    cr = np.flatnonzero(sb == 13)
    if cr.size and not (b.take(seps.take(cr) + 1) == 10).all():
        return None  # a lone CR ends a line for loadtxt
    nl = sb == 10
    starts_all = np.empty_like(seps)
    starts_all[0] = lo
    np.add(seps[:-1], 1, out=starts_all[1:])
    tok = np.flatnonzero(seps > starts_all)
    if tok.size == 0 or tok.size % ncols:
        return None
    line_of_sep = np.cumsum(nl) - nl
    count = np.bincount(line_of_sep.take(tok), minlength=int(nl.sum()))
    if not ((count == ncols) | (count == 0)).all():
        return None
    if comma:
        if (count == 0).any():
            return None  # a blank line in a CSV: loadtxt decides
        com = np.zeros(seps.size + 1, dtype=np.int64)
        np.cumsum(sb == 44, out=com[1:])
        per_line = np.diff(np.concatenate([[0], com[1:][nl]]))
        grid = tok.reshape(-1, ncols)
        if not (per_line == ncols - 1).all() or not (com[grid[:, 1:]] - com[grid[:, :-1]] >= 1).all():
            return None  # every ',' between two fields of a line, one each
    return starts_all.take(tok), seps.take(tok)


def fast_values(buf: bytes, ncols: int, comma: bool, stamps: bool) -> Chunk | None:
    t = _tables()
    b = np.frombuffer(buf, dtype=np.uint8)
    lo, hi = PAD, len(buf) - PAD
    found = _tokens(b, lo, hi, ncols, comma)
    if found is None:
        return None
    s, e = found
    ntok = s.size
    first = b.take(s)
    neg = first == 45
    signed = neg | (first == 43)
    # exponent markers and dots, matched to their fields
    mend = e  # end of the mantissa
    exp = expdig = None
    if b"e" in buf or b"E" in buf:
        xs = _sparse_positions(b, lo, hi, (101, 69) if b"E" in buf else (101,))
        if xs.size == ntok and ((xs > s) & (xs < e)).all():  # one in every field
            found = _exponents(buf, b, xs, e, t)
            if found is None:
                return None
            mend = xs
            exp, expdig = found
        else:
            xt = np.searchsorted(e, xs, side="right")
            if xs.size > 1 and not (np.diff(xt) > 0).all():
                return None  # two in a field
            found = _exponents(buf, b, xs, e.take(xt), t)
            if found is None:
                return None
            mend = e.copy()
            mend[xt] = xs
            exp = np.zeros(ntok, dtype=np.int64)
            expdig = np.zeros(ntok, dtype=np.int64)
            exp[xt], expdig[xt] = found
    dots = np.flatnonzero(b[lo:hi] == 46)
    dots += lo
    if dots.size == ntok and ((dots >= s) & (dots < mend)).all():
        dot, has_dot = dots, None  # one in every field
    else:
        dt = np.searchsorted(e, dots, side="right")
        if dots.size > 1 and not (np.diff(dt) > 0).all():
            return None  # two in a field
        if not (dots < mend.take(dt)).all():
            return None  # in an exponent
        dot = mend.copy()
        dot[dt] = dots
        has_dot = np.zeros(ntok, dtype=bool)
        has_dot[dt] = True
    lm = mend - s  # mantissa length
    frac = mend - dot  # digits after the dot, + 1
    frac -= 1
    if has_dot is None:
        code = frac
    else:
        np.maximum(frac, 0, out=frac)
        code = np.where(has_dot, frac, _WIN)
    nint = dot - s  # digits before the dot (or all digits)
    nint -= signed
    ndig = nint + frac
    if ndig.min() < 1:
        return None  # no digits: not a number
    # fields beyond the window or with a long integer part go to float() below
    py = None
    long_m = lm > _WIN
    long_i = nint > 12 if has_dot is None else (nint > 12) & has_dot
    if long_m.any() or long_i.any():
        py = long_m | long_i
    index = np.minimum(lm, _WIN)
    index *= _WIN + 1
    index += np.minimum(code, _WIN)
    index *= 2
    index += signed
    if py is not None:
        index[py] = _NMASK
    # the window of each mantissa, masked to its digits, as three 8-digit groups
    win = np.ndarray((b.size - _WIN + 1,), dtype="V24", buffer=buf, strides=(1,))
    x = win[mend - _WIN].view("<u8").reshape(ntok, 3)
    if x.dtype != np.uint64:
        x = x.astype(np.uint64)
    x ^= _ZEROS
    x &= np.take(t["masks"], index, axis=0)
    if _bad_digits(x):
        return None
    groups = _swar(x)
    n = groups @ t["group_u"]  # wraps modulo 2**64
    # With the dot read as a 0 digit, N = I * 10**(f + 1) + F for M = I * 10**f + F, so
    # M = N - 9 I 10**f (mod 2**64, exact when M < 2**64). The integer part I is the digit
    # before the dot when there is one; otherwise N / 10**(f + 1) in float64, exact for
    # I < 10**12 (its fraction F / 10**(f + 1) < 0.1 stays clear of the rounding).
    one = nint == 1
    if has_dot is not None:
        one &= has_dot
    whole = b.take(dot - 1) ^ np.uint8(48)
    whole = whole.astype(np.uint64)
    whole *= one
    several = nint > 1
    if has_dot is not None:
        several &= has_dot
    if several.any():
        idx = np.flatnonzero(several)
        w = _group_floats(groups.take(idx, axis=0)) / t["p10f"].take(frac.take(idx) + 1)
        w -= 0.05
        whole[idx] = np.rint(w).astype(np.uint64)
    m = n - whole * t["p9u"].take(frac)
    if ndig.max() >= 20:  # leading zeros may keep M below 2**64: check, or Python's float()
        big = np.flatnonzero(ndig >= 20)
        fb, wb = frac.take(big), whole.take(big).astype(np.float64)
        mf = _group_floats(groups.take(big, axis=0)) - 9.0 * wb * t["p10f"].take(fb)
        over = mf >= 1.8e19
        if over.any():
            py = np.zeros(ntok, dtype=bool) if py is None else py
            py[big[over]] = True
    power = -frac if exp is None else exp - frac
    values = _to_float(m, power, neg, t)
    slow = np.isnan(values)
    if py is not None:
        slow |= py
    slow_idx = np.flatnonzero(slow)
    if slow_idx.size and not _python_floats(buf, s, e, slow_idx, values):
        return None
    chunk = Chunk(values.reshape(-1, ncols))
    if stamps:
        col = slice(None, None, ncols)
        if (py is not None and py[col].any()) or (expdig is not None and expdig[col].max() > 4):
            if (e[col] - s[col]).max() > 40:
                return None
            tokens = np.array([buf[i:j] for i, j in zip(s[col].tolist(), e[col].tolist())], dtype="S40")
            stamps_of_tokens(chunk, tokens)
        else:
            integral = first[col] != 43
            if has_dot is not None:
                integral &= ~has_dot[col]
            else:
                integral[:] = False
            if expdig is not None:
                integral &= expdig[col] == 0
            _fast_stamps(chunk, m[col], power[col], neg[col], integral, t)
            chunk.first_len = int(lm[0] - neg[0])
    return chunk


def _python_floats(buf: bytes, s: np.ndarray, e: np.ndarray, idx: np.ndarray, values: np.ndarray) -> bool:
    """Fields the fast paths do not cover, by Python's float() (correctly rounded, as
    loadtxt); False when one is not a plain decimal number (loadtxt must judge it)."""
    for i, a, z in zip(idx.tolist(), s.take(idx).tolist(), e.take(idx).tolist()):
        tok = buf[a:z]
        if not _NUMBER.fullmatch(tok):
            return False
        v = float(tok)
        if v != v or v in (np.inf, -np.inf):
            return False  # not finite: an error of the loadtxt path
        values[i] = v
    return True


def _fast_stamps(chunk: Chunk, m: np.ndarray, power: np.ndarray, neg: np.ndarray, integral: np.ndarray,
                 t: dict) -> None:
    """Exact ns of the first column from its exact M and power of ten, as parse_seconds_ns
    computes them (digits past 1 ns dropped, the 10th decimal rounded half up); and the
    integers themselves when all are integers."""
    k = power + 9
    up = k >= 0
    ns = np.zeros(m.size, dtype=np.uint64)
    ok = True
    if up.any():
        ku = k[up]
        mu = m[up]
        kc = np.minimum(ku, 18)
        ok = bool(((mu <= t["ns_limit"].take(kc)) & ((ku <= 18) | (mu == 0))).all())
        ns[up] = mu * t["p10u"].take(kc)
    down = ~up
    if down.any():
        j = -k[down] - 1
        q = m[down] // t["p10u"].take(np.minimum(j, 19))
        q[j > 19] = 0
        ns[down] = q // _U64(10) + (q % _U64(10) >= _U64(5))
    out = ns.astype(np.int64)
    chunk.ns, chunk.ns_ok = np.where(neg, -out, out), ok
    chunk.integral = bool(integral.all())
    if chunk.integral and (m <= _U64(_I64_MAX)).all():
        ints = m.astype(np.int64)
        chunk.ints = np.where(neg, -ints, ints)


def _group_floats(groups: np.ndarray) -> np.ndarray:
    """The digit groups (g0, g1, g2) as g0 1e16 + g1 1e8 + g2 in float64 (not a matmul: BLAS
    would start threads of its own)."""
    gf = groups.astype(np.float64)
    nf = gf[:, 0] * 1e16
    nf += gf[:, 1] * 1e8
    nf += gf[:, 2]
    return nf


def _bad_digits(x: np.ndarray) -> bool:
    """Whether a masked byte (digit ^ '0') is not 0..9."""
    bad = x + _ADD76
    bad |= x
    return bool(np.bitwise_or.reduce(bad, axis=None) & _HIGH)


def _swar(x: np.ndarray) -> np.ndarray:
    """Eight digit values per uint64 (the first in the lowest byte) -> their 8-digit number,
    in place: pairs, then quadruples, then the eight (Lemire's method)."""
    x *= _MUL1
    x >>= _SH8
    x &= _LANES8
    x *= _MUL2
    x >>= _SH16
    x &= _LANES16
    x *= _MUL3
    x >>= _SH32
    return x


def _exponents(
    buf: bytes, b: np.ndarray, xs: np.ndarray, ends: np.ndarray, t: dict
) -> tuple[np.ndarray, np.ndarray] | None:
    """(exponent, digit count) of each marker ``xs`` in fields ending at ``ends``, or None."""
    if xs.size == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    le = ends - xs - 1
    if le.min() < 1 or le.max() > 8:
        return None
    c = b.take(xs + 1)
    esign = (c == 45) | (c == 43)
    if (le - esign).min() < 1:
        return None
    win = np.ndarray((b.size - 7,), dtype="V8", buffer=buf, strides=(1,))
    x = win[ends - 8].view("<u8").astype(np.uint64)
    x ^= _ZEROS
    x &= t["emasks"].take(le * 2 + esign)
    if _bad_digits(x):
        return None
    v = _swar(x).astype(np.int64)
    return np.where(c == 45, -v, v), le - esign


def _to_float(m: np.ndarray, power: np.ndarray, neg: np.ndarray, t: dict) -> np.ndarray:
    """Correctly rounded float64 of -+M * 10**power (M < 2**64); NaN where the fast paths do
    not decide (Python's float() does then)."""
    lo, hi = int(power.min()), int(power.max())
    p = power if lo >= -22 and hi <= 22 else np.clip(power, -22, 22)
    wide = m >= _TWO53
    if p is not power:
        wide |= p != power
    nwide = int(np.count_nonzero(wide))
    if t["x87"] and nwide * 2 > m.size:
        return _x87(m, power, neg, t)
    # Clinger's fast path: M < 2**53 and 10**|p| exact, so one correctly rounded operation
    values = _scaled(m.astype(np.float64), p, neg, hi, t["p10f_signed"])
    if nwide:
        idx = np.flatnonzero(wide)
        values[idx] = _x87(m.take(idx), power.take(idx), neg.take(idx), t)
    return values


def _scaled(x: np.ndarray, p: np.ndarray, neg: np.ndarray, hi: int, p10_signed: np.ndarray) -> np.ndarray:
    """x * 10**p with the sign: one exact-operand multiplication or division per value
    (``p10_signed[2 |p| + neg]`` is +-10**|p|; ``hi`` = max(p))."""
    if hi <= 0:
        x /= p10_signed.take(p * -2 + neg)
        return x
    k = np.abs(p) * 2 + neg
    return np.where(p < 0, x / p10_signed.take(k), x * p10_signed.take(k))


def _x87(m: np.ndarray, power: np.ndarray, neg: np.ndarray, t: dict) -> np.ndarray:
    """-+M * 10**power by one x87 extended operation on exact operands (M in 64 bits, 10**|p|
    for |p| <= 27), rounded to 64 bits and then to 53: that is the correctly rounded value
    unless the first result is half-way between two doubles, which its 11 low bits show
    (10000000000). NaN there, beyond |p| <= 27, and everywhere without x87."""
    if not t["x87"]:
        return np.full(m.size, np.nan)
    lo, hi = int(power.min()), int(power.max())
    p = power if lo >= -27 and hi <= 27 else np.clip(power, -27, 27)
    x = _scaled(m.astype(np.longdouble), p, neg, hi, t["p10l_signed"])
    values = x.astype(np.float64)
    bad = x.view(np.uint64)[::2] & _U64(0x7FF) == _U64(0x400)
    if p is not power:
        bad |= p != power
    if bad.any():
        values[bad] = np.nan
    return values


def _sparse_positions(b: np.ndarray, lo: int, hi: int, codes: tuple[int, ...]) -> np.ndarray:
    """Offsets (from the start of ``b``) of the bytes in ``codes`` within ``b[lo:hi]``, quick
    when they are few: the 8-byte words holding one are found first (``b`` is padded)."""
    n8 = (hi - lo + 7) // 8 * 8
    region = b[lo : lo + n8]
    hit = region == codes[0]
    for c in codes[1:]:
        hit |= region == c
    if np.count_nonzero(hit) * 64 > hit.size:
        pos = np.flatnonzero(hit)
    else:
        words = hit.view(np.uint64)
        nz = np.flatnonzero(words != 0)
        k = np.flatnonzero(words.take(nz).view(np.uint8))
        pos = nz.take(k >> 3) * 8 + (k & 7)
    pos += lo
    return pos
