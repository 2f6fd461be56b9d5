"""The last-value (naive, random-walk) predictor: the baseline of Theil's U (Eq. 2.4)."""

from __future__ import annotations

import math

import numpy as np

from swell.errors import InvalidArgumentError, NotReadyError
from swell.forecast.base import check_nan_policy, check_steps, sample_is_missing

__all__ = ["LastValue"]


class LastValue:
    """Forecast the last sample for every lead; variance of a random walk, ``h * d2``.

    ``d2`` is the mean squared one-step increment over the last ``window`` samples (an
    exponentially weighted mean with that memory), so the 95% interval is honest for a signal
    that moves like a random walk. Theil's U (Eq. 2.4) of this predictor is 1 by construction.
    ``ready`` after two samples; with one sample the variance uses a tiny floor. Missing samples
    (``nan_policy="predict"``) keep the last value and add one step to every lead's variance.
    """

    def __init__(self, window: int = 250, nan_policy: str = "raise") -> None:
        if int(window) != window or window < 2:
            raise InvalidArgumentError(
                f"window must be an integer >= 2, got {window!r}", name="window"
            )
        self.window = int(window)
        self.nan_policy = check_nan_policy(nan_policy)
        self.reset()

    def __repr__(self) -> str:
        return f"LastValue(window={self.window})"

    def reset(self) -> None:
        self._last = 0.0
        self._n = 0
        self._d2 = 0.0
        self._gap = 0
        self.n_missing = 0

    @property
    def ready(self) -> bool:
        return self._n >= 2

    def update(self, y: float) -> None:
        y = float(y)
        if sample_is_missing(y, "LastValue", self._n + self.n_missing, self.nan_policy):
            self.n_missing += 1
            self._gap += 1
            return
        if self._n:
            d = (y - self._last) / math.sqrt(self._gap + 1)
            k = min(self._n, self.window)
            self._d2 += (d * d - self._d2) / k
        self._last = y
        self._n += 1
        self._gap = 0

    def forecast(self, steps: int) -> tuple[np.ndarray, np.ndarray]:
        steps = check_steps(steps)
        if self._n == 0:
            raise NotReadyError("LastValue.forecast called before any update()")
        d2 = max(self._d2, 1e-12 * max(1.0, self._last * self._last))
        mean = np.full(steps, self._last)
        var = d2 * np.arange(1 + self._gap, steps + 1 + self._gap, dtype=float)
        return mean, var
