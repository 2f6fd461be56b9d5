"""Running statistics in fixed memory, folded a block of values at a time: the moments of a
series (``Moments``: count, mean, min, max, rms) and its percentiles from a histogram with
logarithmic bins (``LogHistogram``). A summary log (``swell.sim.log_summary``) keeps its
statistics in these.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["LogHistogram", "Moments"]


class Moments:
    """Running count, sum, sum of squares, min and max of a series of values (or of vectors,
    column by column: ``shape`` is the shape of one value)."""

    def __init__(self, shape: tuple[int, ...] = ()) -> None:
        self.count = 0
        self.sum = np.zeros(shape)
        self.sum_squares = np.zeros(shape)
        self.min = np.full(shape, np.inf)
        self.max = np.full(shape, -np.inf)

    def add(self, values: np.ndarray) -> None:
        """Fold in ``values`` (count x shape)."""
        values = np.asarray(values, dtype=float)
        if values.shape[0] == 0:
            return
        self.count += values.shape[0]
        self.sum = self.sum + values.sum(axis=0)
        self.sum_squares = self.sum_squares + (values * values).sum(axis=0)
        self.min = np.minimum(self.min, values.min(axis=0))
        self.max = np.maximum(self.max, values.max(axis=0))

    @property
    def mean(self) -> np.ndarray | float:
        return self.sum / self.count if self.count else np.full_like(self.sum, np.nan)

    @property
    def rms(self) -> np.ndarray | float:
        if not self.count:
            return np.full_like(self.sum, np.nan)
        return np.sqrt(self.sum_squares / self.count)

    def stats(self) -> dict[str, float]:
        """mean, min, max and rms of a scalar series (NaN when empty)."""
        if not self.count:
            return {k: float("nan") for k in ("mean", "min", "max", "rms")}
        return {
            "mean": float(self.mean),
            "min": float(self.min),
            "max": float(self.max),
            "rms": float(self.rms),
        }


class LogHistogram:
    """Counts of positive values in logarithmic bins ``ratio`` wide from ``low`` to ``high``
    (values outside go to the end bins): percentiles in fixed memory, each within
    ``(ratio - 1) / 2`` relative of the value at that rank."""

    def __init__(self, low: float = 1e-7, high: float = 100.0, ratio: float = 1.01) -> None:
        self.low, self.ratio = float(low), float(ratio)
        self.bins = int(math.ceil(math.log(high / low) / math.log(ratio)))
        self.counts = np.zeros(self.bins, dtype=np.int64)

    def add(self, values: np.ndarray) -> None:
        values = np.asarray(values, dtype=float)
        values = values[np.isfinite(values)]
        with np.errstate(divide="ignore"):
            index = np.floor(np.log(np.maximum(values, 0.0) / self.low) / math.log(self.ratio))
        index = np.clip(index, 0, self.bins - 1).astype(np.int64)
        self.counts += np.bincount(index, minlength=self.bins)

    @property
    def count(self) -> int:
        return int(self.counts.sum())

    def percentile(self, q: float) -> float:
        """The geometric middle of the bin holding the value at rank ``q`` % (numpy's
        ``percentile`` rank, (n - 1) q / 100, rounded to the nearest sample); NaN if empty."""
        n = self.count
        if n == 0:
            return float("nan")
        rank = int(round((n - 1) * q / 100.0))
        b = int(np.searchsorted(np.cumsum(self.counts), rank + 1))
        return self.low * self.ratio ** (b + 0.5)
