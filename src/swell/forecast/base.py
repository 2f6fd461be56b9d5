"""The forecaster interface shared by every model, and small helpers they all use.

A *scalar forecaster* takes one new sample per control tick and returns, for ``steps`` ticks
ahead, the mean and the variance of each lead (lead 1 is the next sample). Models that need the
sample period take ``dt`` (seconds) at construction; the interface itself is tick based.

Missing samples
---------------
``update(y)`` with a non-finite ``y`` (NaN or inf) is handled according to ``nan_policy``:

``"raise"`` (default)
    raise :class:`~swell.errors.InvalidArgumentError` naming the forecaster and the tick index.
``"predict"``
    treat the sample as missing: the model runs its prediction step without a correction
    (Kalman-based models let their uncertainty grow), substitutes the one-step prediction where
    a value is needed, logs a warning on the ``swell.forecast`` logger and counts it in
    ``n_missing``. A forecast is never NaN.
"""

from __future__ import annotations

import logging
import math
from typing import Protocol, runtime_checkable

import numpy as np

from swell.errors import InvalidArgumentError, NotReadyError

logger = logging.getLogger("swell.forecast")

NAN_POLICIES = ("raise", "predict")


@runtime_checkable
class ScalarForecaster(Protocol):
    """One-DOF online forecaster: ``update`` each tick, ``forecast`` L steps ahead."""

    def update(self, y: float) -> None:
        """Feed the newest sample."""
        ...

    def forecast(self, steps: int) -> tuple[np.ndarray, np.ndarray]:
        """Return ``(mean, var)``, each shape ``(steps,)``, for leads 1..steps."""
        ...

    @property
    def ready(self) -> bool:
        """True once the model has enough samples to produce a model-based forecast."""
        ...

    def reset(self) -> None:
        """Forget every sample."""
        ...


def check_nan_policy(nan_policy: str) -> str:
    if nan_policy not in NAN_POLICIES:
        raise InvalidArgumentError(
            f"nan_policy must be one of {NAN_POLICIES}, got {nan_policy!r}", name="nan_policy"
        )
    return nan_policy


def check_positive_int(value: int, name: str) -> int:
    """``value`` as an ``int`` if it is a positive integer; else raise naming ``name``."""
    if int(value) != value or value < 1:
        raise InvalidArgumentError(f"{name} must be a positive integer, got {value!r}", name=name)
    return int(value)


def check_dt(dt: float) -> float:
    """A sample period ``dt`` in seconds: positive and finite, else raise."""
    if not (dt > 0 and math.isfinite(dt)):
        raise InvalidArgumentError(
            f"dt must be a positive number of seconds, got {dt!r}", name="dt"
        )
    return float(dt)


def check_steps(steps: int) -> int:
    """Validate a forecast horizon (number of leads)."""
    if isinstance(steps, bool) or int(steps) != steps or steps < 1:
        raise InvalidArgumentError(f"steps must be a positive integer, got {steps!r}", name="steps")
    return int(steps)


def sample_is_missing(y: float, name: str, tick: int, nan_policy: str) -> bool:
    """Return True when ``y`` is non-finite and the policy says to treat it as missing.

    Raises :class:`~swell.errors.InvalidArgumentError` under ``nan_policy="raise"``.
    """
    if math.isfinite(y):
        return False
    if nan_policy == "raise":
        raise InvalidArgumentError(
            f"{name}.update: sample at tick {tick} is {y!r}; pass nan_policy='predict' to treat "
            "non-finite samples as missing observations",
            name="y",
        )
    logger.warning("%s: non-finite sample at tick %d treated as missing", name, tick)
    return True


class RandomWalkWarmup:
    """Running mean squared increment, for the not-yet-ready fallback forecast.

    Before a model is ``ready`` every forecaster in swell returns the last value as the mean and
    a random-walk variance ``h * d2`` for lead ``h``, where ``d2`` is the mean squared increment
    seen so far (floored at ``1e-12 * max(1, y^2)`` so it is never zero). The variance grows with
    the lead, is finite, and tells a consumer that this is not a model forecast.
    """

    __slots__ = ("last", "n", "_sum_d2")

    def __init__(self) -> None:
        self.last = 0.0
        self.n = 0
        self._sum_d2 = 0.0

    def reset(self) -> None:
        self.last = 0.0
        self.n = 0
        self._sum_d2 = 0.0

    def push(self, y: float) -> None:
        if self.n:
            d = y - self.last
            self._sum_d2 += d * d
        self.last = y
        self.n += 1

    def increment_var(self) -> float:
        d2 = self._sum_d2 / (self.n - 1) if self.n > 1 else 0.0
        return max(d2, 1e-12 * max(1.0, self.last * self.last))

    def forecast(self, steps: int, name: str = "forecaster") -> tuple[np.ndarray, np.ndarray]:
        if self.n == 0:
            raise NotReadyError(f"{name}.forecast called before any update()")
        mean = np.full(steps, self.last)
        var = self.increment_var() * np.arange(1, steps + 1, dtype=float)
        return mean, var
