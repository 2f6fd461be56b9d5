"""A guard in front of the estimator: each sensor sample is checked before it is fused.

Real sensor streams fail in ways a Kalman filter does not see by itself. :class:`StreamGuard`
checks every sample of one stream (an IMU, a pose-fix source) against the stream's own recent
past and returns the timestamp to fuse it at, or None to drop it:

- **not finite**: dropped (``invalid``).
- **frozen**: a sample whose values are bit for bit those of the one before. A sensor with any
  noise never repeats itself exactly, so a repeat means a stuck driver re-sending its buffer;
  from the ``frozen_after``-th repeat in a row on, repeats are dropped (``frozen``). Off
  (``frozen_after = 0``) for noiseless streams, whose repeats are genuine.
- **clock jump**: the offset between a sample's arrival and its stamp (the transport latency,
  steady for a healthy stream) moves by more than ``clock_tolerance`` from its running median:
  the sensor's clock jumped. The sample is re-stamped at its arrival minus the usual offset
  (``clock_jumps``: samples re-stamped; trusting the receiver's clock is what drivers do when a
  device clock is unreliable). Needs arrival times; without them (None) it is not checked.
- **out of order**: a stamp (after any re-stamping) not after the previous one, on a stream
  that must be ordered (the IMU): dropped (``out_of_order``). Pose fixes may come out of order;
  the estimator places them by their stamps.
- **gap**: a stamp more than ``gap_factor`` nominal periods after the previous one is kept and
  counted (``gaps``; a dropout seen from the consumer's side).

The counts are the guard's report (``counts``). Nothing here knows about simulation.
"""

from __future__ import annotations

import math
from collections import deque
from statistics import median

import numpy as np

from swell.errors import InvalidArgumentError

__all__ = ["StreamGuard"]


class StreamGuard:
    """Checks of one sensor stream (module docstring).

    Args:
        rate: the stream's nominal rate (Hz).
        ordered: stamps must increase (an IMU); False for pose fixes.
        frozen_after: drop repeats from this many in a row on (0: never).
        clock_tolerance: how far (s) the arrival-minus-stamp offset may move before the clock
            is taken to have jumped; default 2 nominal periods.
        gap_factor: a gap longer than this many periods is counted.
        history: samples in the running median of the offset.
    """

    def __init__(
        self,
        rate: float,
        ordered: bool = True,
        frozen_after: int = 1,
        clock_tolerance: float | None = None,
        gap_factor: float = 3.0,
        history: int = 15,
    ) -> None:
        if not (np.isfinite(rate) and rate > 0):
            raise InvalidArgumentError(f"StreamGuard rate must be > 0 Hz, got {rate!r}", "rate")
        if frozen_after < 0:
            raise InvalidArgumentError(
                f"frozen_after must be >= 0, got {frozen_after!r}", "frozen_after"
            )
        self.period = 1.0 / float(rate)
        self.ordered = bool(ordered)
        self.frozen_after = int(frozen_after)
        self.clock_tolerance = 2.0 * self.period if clock_tolerance is None else clock_tolerance
        self.gap_factor = float(gap_factor)
        self._offsets: deque[float] = deque(maxlen=int(history))
        self._last_values: np.ndarray | None = None
        self._repeats = 0
        self._last_stamp = -np.inf
        self.counts = {"accepted": 0, "invalid": 0, "frozen": 0, "clock_jumps": 0}
        self.counts |= {"out_of_order": 0, "gaps": 0}

    def check(self, stamp: float, values: np.ndarray, arrival: float | None = None) -> float | None:
        """The stamp to fuse this sample at, or None to drop it."""
        counts = self.counts
        values = np.asarray(values, dtype=float)
        if not (math.isfinite(stamp) and np.isfinite(values).all()):
            counts["invalid"] += 1
            return None
        last = self._last_values
        if last is not None and last.shape == values.shape and (values == last).all():
            self._repeats += 1
            if self.frozen_after and self._repeats >= self.frozen_after:
                counts["frozen"] += 1
                return None
        else:
            self._repeats = 0
        self._last_values = values.copy()
        if arrival is not None and math.isfinite(arrival):
            offset = arrival - stamp
            if len(self._offsets) >= 3:
                usual = float(median(self._offsets))  # of a few floats: no array built
                if abs(offset - usual) > self.clock_tolerance:
                    counts["clock_jumps"] += 1
                    stamp, offset = arrival - usual, usual
            self._offsets.append(offset)
        if self.ordered and stamp <= self._last_stamp:
            counts["out_of_order"] += 1
            return None
        if stamp - self._last_stamp > self.gap_factor * self.period and math.isfinite(
            self._last_stamp
        ):
            counts["gaps"] += 1
        self._last_stamp = max(stamp, self._last_stamp)
        counts["accepted"] += 1
        return float(stamp)
