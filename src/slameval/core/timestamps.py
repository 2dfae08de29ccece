"""Exact timestamps: decimal text to int64 nanoseconds without passing through float.

``1305031910.771502`` and ``1.403715529112143517e+09`` become exact integers of nanoseconds
(digits beyond 1 ns are rounded half up). The parser works on whole columns at once.
"""

from __future__ import annotations

import numpy as np

from slameval.core.errors import SlamevalError
from slameval.core.stats import median

_CHUNK = 1 << 18
_POW10 = 10 ** np.arange(19, dtype=np.int64)


def parse_seconds_ns(tokens: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Decimal-second strings (a bytes array, dtype ``S``) -> (int64 ns, ok mask).

    A token is ``[+-]digits[.digits][(e|E)[+-]digits]``; ``ok`` is False for anything else
    or for values beyond +-9.2e9 s.
    """
    tokens = np.asarray(tokens)
    if tokens.dtype.kind != "S":
        tokens = tokens.astype("S")
    out = np.empty(tokens.size, dtype=np.int64)
    ok = np.empty(tokens.size, dtype=bool)
    for start in range(0, tokens.size, _CHUNK):
        sl = slice(start, start + _CHUNK)
        out[sl], ok[sl] = _parse_chunk(tokens[sl])
    return out, ok


def _parse_chunk(tokens: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n, w = tokens.size, max(tokens.dtype.itemsize, 1)
    b = np.frombuffer(tokens.tobytes(), dtype=np.uint8).reshape(n, w).astype(np.int16)
    col = np.arange(w, dtype=np.int16)[None, :]
    length = (b != 0).sum(axis=1)
    sign_char = (b[:, 0] == 45) | (b[:, 0] == 43)
    neg = b[:, 0] == 45
    is_e = (b == 101) | (b == 69)
    has_e = is_e.any(axis=1)
    e_pos = np.where(has_e, is_e.argmax(axis=1), length)
    first = sign_char.astype(np.int16)[:, None]
    in_mant = (col >= first) & (col < e_pos[:, None])
    digit = (b >= 48) & (b <= 57)
    is_dot = (b == 46) & in_mant
    n_dots = is_dot.sum(axis=1)
    dot_pos = np.where(n_dots > 0, is_dot.argmax(axis=1), e_pos)
    mant_digit = digit & in_mant
    n_mant = mant_digit.sum(axis=1)
    # exponent: optional sign then digits after the e
    after_e = col > e_pos[:, None]
    exp_first = e_pos + 1
    exp_sign_char = np.zeros(n, dtype=bool)
    idx = np.minimum(exp_first, w - 1)
    exp_sign_char = has_e & ((b[np.arange(n), idx] == 45) | (b[np.arange(n), idx] == 43))
    exp_neg = has_e & (b[np.arange(n), idx] == 45)
    exp_digit = digit & after_e & (col < length[:, None]) & ~(
        (col == exp_first[:, None]) & exp_sign_char[:, None]
    )
    n_exp = exp_digit.sum(axis=1)
    exp_place = np.cumsum(exp_digit[:, ::-1], axis=1)[:, ::-1] - 1
    exp_val = np.where(exp_digit, (b - 48) * (10 ** np.clip(exp_place, 0, 4)), 0).sum(axis=1)
    exp_val = np.where(exp_neg, -exp_val, exp_val)
    ok = (
        (length > 0)
        & (n_mant > 0)
        & (n_dots <= 1)
        & (mant_digit.sum(axis=1) + is_dot.sum(axis=1) == e_pos - first[:, 0])
        & (~has_e | ((n_exp > 0) & (n_exp <= 4)))
        & (~has_e | (n_exp + exp_sign_char + 1 == length - e_pos))
    )
    # place value of each mantissa digit relative to 1 ns: 10 ** (power + 9)
    power = np.where(col < dot_pos[:, None], dot_pos[:, None] - col - 1, dot_pos[:, None] - col)
    p9 = power.astype(np.int32) + exp_val[:, None].astype(np.int32) + 9
    d = np.where(mant_digit, b - 48, 0).astype(np.int64)
    # beyond int64 (+-9.22e18 ns, 292 years from 1970): refuse rather than wrap around
    approx = (d * np.where(mant_digit & (p9 >= -1), 10.0 ** np.clip(p9, -1, 30), 0.0)).sum(axis=1)
    too_big = (mant_digit & (d > 0) & (p9 > 18)).any(axis=1) | (approx > 9.2233720368547e18)
    ok &= ~too_big
    keep = mant_digit & (p9 >= 0) & (p9 <= 18)
    ns = (d * np.where(keep, _POW10[np.clip(p9, 0, 18)], 0)).sum(axis=1)
    round_up = (np.where(mant_digit & (p9 == -1), d, 0).sum(axis=1) >= 5).astype(np.int64)
    ns = ns + round_up
    ns = np.where(neg, -ns, ns)
    return np.where(ok, ns, 0), ok


def ns_to_seconds_text(stamps_ns: np.ndarray) -> list[str]:
    """int64 ns -> exact decimal seconds with 9 fractional digits (``1305031910.771502000``)."""
    s = np.asarray(stamps_ns, dtype=np.int64)
    sec, frac = np.divmod(np.abs(s), 1_000_000_000)
    sign = np.where(s < 0, "-", "").tolist()
    return [f"{g}{a}.{b:09d}" for g, a, b in zip(sign, sec.tolist(), frac.tolist())]


def ns_to_float_seconds(stamps_ns: np.ndarray) -> np.ndarray:
    """float64 seconds nearest to the exact stamps: the value a text parser (and so evo) has."""
    sec, rem = np.divmod(np.asarray(stamps_ns, dtype=np.int64), 1_000_000_000)
    return sec.astype(np.float64) + rem / 1e9


def float_seconds_to_ns(seconds: np.ndarray) -> np.ndarray:
    """float64 seconds (finite, within int64 ns) -> the int64 ns nearest to each value, the
    whole seconds and the fraction converted apart so that no precision is lost: back through
    :func:`ns_to_float_seconds` they are the same floats to within 0.5 ns (exactly for Unix
    times, whose float64 spacing is over 100 ns)."""
    s = np.asarray(seconds, dtype=np.float64)
    whole = np.floor(s)
    ns: np.ndarray = whole.astype(np.int64) * np.int64(1_000_000_000) + np.rint((s - whole) * 1e9).astype(np.int64)
    return ns


def seconds_to_ns(seconds: float) -> int:
    """A duration or instant in seconds given as a float option -> int64 ns (rounded)."""
    return int(round(float(seconds) * 1e9))


INT64_MIN, INT64_MAX = -(2**63), 2**63 - 1


def shift_stamps(stamps_ns: np.ndarray, by_ns: int, why: str) -> np.ndarray:
    """``stamps_ns + by_ns`` (int64 ns), refused with a :class:`SlamevalError` naming ``why`` (e.g.
    "`offset` 3e8 s") where a stamp would leave int64's range (+-292 years around 1970) instead
    of wrapping round."""
    if len(stamps_ns):
        lo, hi = int(stamps_ns.min()) + by_ns, int(stamps_ns.max()) + by_ns
        if lo < INT64_MIN or hi > INT64_MAX:
            raise SlamevalError(f"{why} moves stamps of {int(stamps_ns.min()) / 1e9:.3f} .. "
                                f"{int(stamps_ns.max()) / 1e9:.3f} s beyond what int64 nanoseconds hold "
                                "(+-9.22e9 s): give a smaller value")
    out: np.ndarray = stamps_ns + np.int64(by_ns)
    return out


def check_span(why: str, *sorted_stamps_ns: np.ndarray) -> None:
    """Refuse (naming ``why``) sorted int64 stamp arrays whose joint span is beyond int64 (their
    differences would wrap round)."""
    ends = [int(x) for s in sorted_stamps_ns if len(s) for x in (s[0], s[-1])]
    if ends and max(ends) - min(ends) > INT64_MAX:
        raise SlamevalError(f"{why}: the stamps span {(max(ends) - min(ends)) / 1e9:.4g} s, more than int64 "
                            "nanoseconds can difference (9.22e9 s); check the inputs' time units and the offset")


def saturating_add(stamps_ns: np.ndarray, by_ns: int) -> np.ndarray:
    """``stamps_ns + by_ns`` clipped to int64's range (for search bounds, which may saturate)."""
    by_ns = max(min(by_ns, INT64_MAX), INT64_MIN)
    if by_ns >= 0:
        out: np.ndarray = np.where(stamps_ns > INT64_MAX - by_ns, INT64_MAX, stamps_ns + np.int64(by_ns))
    else:
        out = np.where(stamps_ns < INT64_MIN - by_ns, INT64_MIN, stamps_ns + np.int64(by_ns))
    return out


def median_period(stamps: np.ndarray) -> float:
    """The median of the positive steps between consecutive sorted ``stamps`` (in their unit:
    seconds, ns or frame indices); 0.0 when there is none (all stamps equal, or fewer than 2)."""
    steps = np.diff(stamps)
    steps = steps[steps > 0]
    return median(steps) if steps.size else 0.0
