"""The statistics of a summary log (``LogConfig(summary=True)``, ``swell.sim.log``): what
``swell.sim.metrics`` reports of a run, folded from the log's buffer as the run goes
(``RunSummary``), and per-window statistics (``WindowSummary``).

What a summary keeps, and how exact it is:

- mean, min, max and rms (``Moments``): exact; the sums are accumulated per buffer (numpy's
  pairwise sums within a buffer, a running sum across them), so they agree with numpy over the
  whole series to about 1e-15 relative per buffer folded, not bit for bit;
- counts, maxima and the first tick at a joint limit: exact;
- step-time percentiles (``LogHistogram``): estimated from a histogram with logarithmic bins
  1 % wide (1e-7 s to 100 s), so within 0.5 % of the value (numpy's ``percentile``
  interpolates between the samples at the rank; this reports the middle of the bin holding
  it);
- per window of ``window`` seconds: position and angle error moments, each joint's closest
  approach to its position limits, the mean sum of |torque| and the ticks with a non-finite
  value, for checking that a long run neither drifts nor degrades.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from swell.sim.log_stats import LogHistogram, Moments

if TYPE_CHECKING:
    from swell.sim.log import LogConfig, RunLog

__all__ = ["RunSummary", "WindowSummary"]


@dataclass
class WindowSummary:
    """Statistics of one window of a summary log (ticks ``first`` .. ``first + ticks - 1``).

    Attributes:
        position_error_mm, angle_error_deg: moments of the errors of the ticks at or after the
            log's ``skip``.
        limit_margin: per joint, the closest approach of its position to either limit (rad or
            m; negative: beyond it).
        sum_abs_torque_Nm: moments of the sum over joints of |applied torque| (torque-level
            runs; ticks at or after ``skip``).
        nonfinite_ticks: ticks with a non-finite logged value.
    """

    first: int
    ticks: int = 0
    position_error_mm: Moments = field(default_factory=Moments)
    angle_error_deg: Moments = field(default_factory=Moments)
    limit_margin: np.ndarray | None = None
    sum_abs_torque_Nm: Moments = field(default_factory=Moments)
    nonfinite_ticks: int = 0

    def to_dict(self, dt: float, lower: np.ndarray, upper: np.ndarray) -> dict:
        """The window as plain numbers: its span (s), the error statistics, the closest
        approach to the limits (per joint and the least, also as a fraction of the joint's
        range)."""
        margin = self.limit_margin
        span = upper - lower
        fraction = np.where(np.isfinite(span), margin / span, np.inf)
        joint = int(np.argmin(fraction))
        out = {
            "t_start_s": self.first * dt,
            "t_end_s": (self.first + self.ticks) * dt,
            "ticks": self.ticks,
            "position_error_mm": self.position_error_mm.stats(),
            "angle_error_deg": self.angle_error_deg.stats(),
            "limit_margin_per_joint": margin.tolist(),
            "closest_joint": joint + 1,
            "closest_margin": float(margin[joint]),
            "closest_margin_fraction": float(fraction[joint]),
            "nonfinite_ticks": self.nonfinite_ticks,
        }
        if self.sum_abs_torque_Nm.count:
            out["sum_abs_torque_Nm"] = self.sum_abs_torque_Nm.stats()
        return out


class RunSummary:
    """Running statistics of a run's time series, folded in a buffer at a time (module
    docstring): everything ``swell.sim.metrics`` reports of a run, and per-window statistics."""

    def __init__(
        self,
        config: LogConfig,
        dt: float,
        velocity_limit: np.ndarray,
        lower: np.ndarray,
        upper: np.ndarray,
    ) -> None:
        nv = velocity_limit.shape[0]
        self.config = config
        self.skip_ticks = int(round(config.skip / dt))
        self.window_ticks = max(int(round(config.window / dt)), 1)
        self.velocity_limit = velocity_limit
        self.lower, self.upper = lower, upper
        self.position_error_mm = Moments()
        self.angle_error_deg = Moments()
        self.step_time = LogHistogram()
        self.max_speed_ratio = -np.inf
        self.speed_violations = 0
        self.saturated = 0
        self.nonfinite_ticks = 0
        self.windows: list[WindowSummary] = []
        # torque-level runs
        self.effort_limit: np.ndarray | None = None
        self.max_torque_ratio = np.full(nv, -np.inf)
        self.limit_ticks = np.zeros(nv, dtype=np.int64)
        self.first_limit: tuple[int, int] | None = None  # (tick, joint), 0-based
        self.sum_abs_torque_Nm = Moments()
        self.abs_torque_Nm = Moments((nv,))
        self.torque_violations = 0
        self.max_actual_speed_ratio = -np.inf
        self.actual_speed_violations = 0
        self.roughness_sum = 0.0  # sum over ticks of |second difference of tau|^2
        self.roughness_count = 0
        self._tail: np.ndarray | None = None  # the last two applied torques at or after skip

    def fold(self, first: int, log: RunLog, count: int) -> None:
        """Fold in ticks ``first`` .. ``first + count - 1``, rows 0 .. count - 1 of ``log``'s
        buffers."""
        if count == 0:
            return
        ticks = first + np.arange(count)
        measured = ticks >= self.skip_ticks
        err = np.linalg.norm(log.position_error[:count], axis=1) * 1000.0
        ang = np.degrees(log.angle_error[:count])
        self.position_error_mm.add(err[measured])
        self.angle_error_deg.add(ang[measured])
        ratio = np.abs(log.dq_command[:count]) / self.velocity_limit
        self.max_speed_ratio = max(self.max_speed_ratio, float(ratio.max()))
        self.speed_violations += int(np.sum(np.any(ratio > 1.0 + 1e-9, axis=1)))
        self.step_time.add(log.step_time[:count])
        self.saturated += int(np.sum(log.saturated[:count]))
        q = log.q[:count]
        finite = (
            np.isfinite(err)
            & np.isfinite(ang)
            & np.isfinite(q).all(axis=1)
            & np.isfinite(log.dq[:count]).all(axis=1)
            & np.isfinite(log.dq_command[:count]).all(axis=1)
        )
        margin = np.minimum(q - self.lower, self.upper - q)
        applied = None
        if log.tau_applied is not None:
            applied = np.abs(log.tau_applied[:count])
            finite &= np.isfinite(applied).all(axis=1)
            self._fold_torque(ticks, measured, log, count)
        self.nonfinite_ticks += int(np.sum(~finite))
        # per window
        for w in np.unique(ticks // self.window_ticks):
            rows = (ticks // self.window_ticks) == w
            if not self.windows or self.windows[-1].first != w * self.window_ticks:
                self.windows.append(WindowSummary(int(w * self.window_ticks)))
            window = self.windows[-1]
            window.ticks += int(rows.sum())
            window.position_error_mm.add(err[rows & measured])
            window.angle_error_deg.add(ang[rows & measured])
            least = margin[rows].min(axis=0)
            window.limit_margin = (
                least if window.limit_margin is None else np.minimum(window.limit_margin, least)
            )
            if applied is not None:
                window.sum_abs_torque_Nm.add(applied[rows & measured].sum(axis=1))
            window.nonfinite_ticks += int(np.sum(~finite[rows]))

    def _fold_torque(self, ticks: np.ndarray, measured: np.ndarray, log: RunLog, count: int):
        commanded = np.abs(log.tau_command[:count]) / self.effort_limit
        self.max_torque_ratio = np.maximum(self.max_torque_ratio, commanded.max(axis=0))
        self.torque_violations += int(np.sum(np.any(commanded > 1.0 + 1e-9, axis=1)))
        q = log.q[:count]
        at_limit = (q <= self.lower + 1e-9) | (q >= self.upper - 1e-9)
        self.limit_ticks += at_limit.sum(axis=0)
        hit = np.flatnonzero(at_limit.any(axis=1))
        if self.first_limit is None and hit.size:
            self.first_limit = (int(ticks[hit[0]]), int(np.flatnonzero(at_limit[hit[0]])[0]))
        speed = np.abs(log.dq[:count]) / self.velocity_limit
        self.max_actual_speed_ratio = max(self.max_actual_speed_ratio, float(speed.max()))
        self.actual_speed_violations += int(np.sum(np.any(speed > 1.0 + 1e-9, axis=1)))
        applied = log.tau_applied[:count][measured]
        self.sum_abs_torque_Nm.add(np.abs(applied).sum(axis=1))
        self.abs_torque_Nm.add(np.abs(applied))
        tau = applied if self._tail is None else np.concatenate((self._tail, applied))
        if tau.shape[0] >= 3:
            second = tau[2:] - 2.0 * tau[1:-1] + tau[:-2]
            self.roughness_sum += float(np.sum(second**2))
            self.roughness_count += second.shape[0]
        self._tail = tau[-2:].copy()

    def windows_dict(self, dt: float) -> list[dict]:
        """Every window's statistics (``WindowSummary.to_dict``)."""
        return [w.to_dict(dt, self.lower, self.upper) for w in self.windows]
