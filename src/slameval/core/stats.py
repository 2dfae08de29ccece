"""Summary statistics of a vector of errors."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

# 1 / Phi^-1(3/4): the standard deviation of a normal distribution is MAD_TO_SIGMA x its median
# absolute deviation
MAD_TO_SIGMA = 1.482602218505602


@dataclass(frozen=True)
class ErrorStats:
    """rmse = sqrt(mean(e^2)), mean, median, std (population, ddof = 0), min, max,
    sse = sum(e^2), n."""

    rmse: float
    mean: float
    median: float
    std: float
    min: float
    max: float
    sse: float
    n: int

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def to_json_text(obj: Any) -> str:
    """``obj`` as JSON text (numpy scalars and arrays included; NaN refused, as JSON has none)."""
    import json

    def default(o: object) -> Any:
        if isinstance(o, np.generic):
            return o.item()
        if isinstance(o, np.ndarray):
            return o.tolist()
        raise TypeError(type(o).__name__)

    return json.dumps(obj, indent=1, allow_nan=False, default=default) + "\n"


def median(e: np.ndarray) -> float:
    """np.median's value (the mean of the two middle values for an even count), by
    np.partition: np.median itself imports numpy.ma, ~20 ms of a short command's start."""
    n = e.size
    k = n // 2
    if n % 2:
        return float(np.partition(e, k)[k])
    part = np.partition(e, (k - 1, k))
    return float((part[k - 1] + part[k]) / 2.0)


def quantile(e: np.ndarray, p: float) -> float:
    """np.quantile's value at ``p`` (0 .. 1; its default linear method: at the sorted position
    (n - 1) p = k + g, v_k + g (v_k+1 - v_k), computed as numpy does), by np.partition:
    np.quantile imports numpy.ma (through np.unique), 10 to 40 ms of a short command."""
    n = e.size
    pos = (n - 1) * p
    if np.isnan(e).any():
        return float("nan")
    if pos >= n - 1:
        return float(np.partition(e, n - 1)[n - 1])
    k = int(pos)
    part = np.partition(e, (k, k + 1))
    a, b, g = part[k], part[k + 1], pos - k
    return float(b - (b - a) * (1 - g) if g >= 0.5 else a + (b - a) * g)


def error_stats(errors: np.ndarray) -> ErrorStats:
    """Statistics of ``errors`` (at least one value)."""
    e = np.asarray(errors, dtype=np.float64)
    if e.size == 0:
        raise ValueError("no error values")
    # numpy's pairwise sum, not BLAS's dot: its rounding would depend on the thread count, and
    # sqrt(sum(e^2) / n) is then evo's rmse, sqrt(mean(e^2)), to the last bit
    sse = float(np.add.reduce(e * e))
    return ErrorStats(
        rmse=float(np.sqrt(sse / e.size)),
        mean=float(np.mean(e)),
        median=median(e),
        std=float(np.std(e)),
        min=float(np.min(e)),
        max=float(np.max(e)),
        sse=sse,
        n=int(e.size),
    )
