"""What the runtime measures at every tick, in bounded memory.

- *jitter*: actual start of a tick minus its deadline (s; >= 0 with a clock that never wakes
  early);
- *latency*: input-to-command, the time the command was sent minus the arrival of the newest
  input (base or arm data) it was computed from;
- *data ages*: at the start of each tick, the age of the newest base and arm data (tick start
  minus the data's stamp);
- *part costs*: the time each part of a tick took (base source, arm read, safety, forecaster,
  controller, send, and the garbage collections);
- *work*: a tick's start to its end (its parts and the clock reads between them);
- counts: ticks, overruns, skipped grid points (``swell.runtime.clock.DeadlineGrid``), and the
  overruns by cause: ``long_tick`` (the tick's own work took more than a period) or
  ``late_start`` (it started so late after its deadline, the scheduler running something else,
  that its work, shorter than a period, ended past the next one).

Percentiles come from a ``LogHistogram``: fixed log-spaced bins, so memory does not grow with
the run and the p50 and p99 are exact to the bin width (``RELATIVE_WIDTH``, 1%); the maximum and
the count are kept exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

LOWEST = 1e-7
"""s: the smallest value the histograms resolve (0.1 us); smaller ones (and 0) count as 0."""
HIGHEST = 1e3
"""s: the largest value they resolve; larger ones fall in the last bin (the max stays exact)."""
RELATIVE_WIDTH = 0.01
"""Relative width of a bin: a percentile is within this fraction of the exact one."""

_LOG_STEP = math.log1p(RELATIVE_WIDTH)
_BINS = int(math.ceil(math.log(HIGHEST / LOWEST) / _LOG_STEP)) + 1
PARTS = ("base", "arm", "safety", "forecaster", "controller", "send", "gc")
"""The parts of a tick whose cost is measured, in the order they run (``safety``: the checks
before the controller and the limits after it; ``gc``: only the ticks that collect)."""


class LogHistogram:
    """Counts of non-negative durations (s) in log-spaced bins, with the exact max.

    Bin 0 holds everything below ``LOWEST`` (reported as 0); bin i >= 1 holds
    [LOWEST (1 + w)^(i - 1), LOWEST (1 + w)^i), reported as its geometric middle.
    """

    def __init__(self) -> None:
        self.counts = np.zeros(_BINS + 1, dtype=np.int64)
        self.n = 0
        self.max = -math.inf

    def add(self, value: float) -> None:
        self.n += 1
        if value > self.max:
            self.max = value
        if value < LOWEST:  # also NaN-free: callers pass clock differences
            self.counts[0] += 1
            return
        i = 1 + int(math.log(value / LOWEST) / _LOG_STEP)
        self.counts[min(i, _BINS)] += 1

    def percentile(self, q: float) -> float:
        """The q-th percentile (0-100), ranks as numpy's ``inverted_cdf`` (the smallest value
        with at least q% of the samples at or below it), to the bin width; NaN if empty."""
        if self.n == 0:
            return math.nan
        rank = max(1, math.ceil(q / 100.0 * self.n))
        i = int(np.searchsorted(np.cumsum(self.counts), rank))
        if i == 0:
            return 0.0
        value = LOWEST * math.exp((i - 0.5) * _LOG_STEP)
        return min(value, self.max)

    def summary(self, scale: float) -> dict:
        """{p50, p99, max} times ``scale`` (1e6: microseconds); NaN-free: None when empty."""
        if self.n == 0:
            return {"p50": None, "p99": None, "max": None}
        return {
            "p50": self.percentile(50) * scale,
            "p99": self.percentile(99) * scale,
            "max": self.max * scale,
        }


@dataclass
class RuntimeStats:
    """Every figure of a run (module docstring); ``as_dict`` is the stats JSON."""

    period: float
    ticks: int = 0
    overruns: int = 0
    skipped: int = 0
    jitter: LogHistogram = field(default_factory=LogHistogram)
    work: LogHistogram = field(default_factory=LogHistogram)
    overrun_causes: dict[str, int] = field(
        default_factory=lambda: {"long_tick": 0, "late_start": 0}
    )
    latency: LogHistogram = field(default_factory=LogHistogram)
    base_age: LogHistogram = field(default_factory=LogHistogram)
    arm_age: LogHistogram = field(default_factory=LogHistogram)
    parts: dict[str, LogHistogram] = field(
        default_factory=lambda: {name: LogHistogram() for name in PARTS}
    )

    def tick(self, jitter: float, latency: float | None) -> None:
        """One tick's jitter and latency (None: no input arrived yet, nothing to measure)."""
        self.ticks += 1
        self.jitter.add(max(jitter, 0.0))
        if latency is not None:
            self.latency.add(max(latency, 0.0))

    def ages(self, base: float | None, arm: float | None) -> None:
        """The newest data's ages at a tick's start (None: none received yet)."""
        if base is not None:
            self.base_age.add(max(base, 0.0))
        if arm is not None:
            self.arm_age.add(max(arm, 0.0))

    def as_dict(self) -> dict:
        """The stats JSON: ``ticks``, ``overruns``, ``skipped``, ``overrun_fraction``,
        ``overrun_causes``; ``jitter_us``, ``work_us`` and ``latency_us`` {p50, p99, max};
        ``data_age_ms`` {base, arm} of {p50, p99, max}; ``part_us`` {part: {p50, p99, max}};
        ``period_s``."""
        return {
            "period_s": self.period,
            "ticks": self.ticks,
            "overruns": self.overruns,
            "skipped": self.skipped,
            "overrun_fraction": self.overruns / self.ticks if self.ticks else 0.0,
            "overrun_causes": dict(self.overrun_causes),
            "jitter_us": self.jitter.summary(1e6),
            "work_us": self.work.summary(1e6),
            "latency_us": self.latency.summary(1e6),
            "data_age_ms": {
                "base": self.base_age.summary(1e3),
                "arm": self.arm_age.summary(1e3),
            },
            "part_us": {name: h.summary(1e6) for name, h in self.parts.items()},
        }
