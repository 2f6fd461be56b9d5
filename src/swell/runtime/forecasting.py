"""The runtime's forecaster: a pose forecaster fed the base samples resampled to the control
period.

``OnlineForecaster`` wraps anything with ``update(position, quaternion_xyzw)`` and
``forecast(steps)`` (``swell.forecast.PoseForecaster``), built with dt = the runtime's period.
Such a forecaster assumes one sample per period: its AR coefficients, its Fourier phases and
its GP's time axis count samples, not seconds. The runtime does not hand it one sample per
period: a tick that overruns skips grid points (no read, no sample), a base stream slower than
the control rate repeats a sample over several ticks, a real stream's stamps jitter. So the
forecaster is fed at its own grid of stamps s_0 + m period (s_0: the first sample's stamp),
whatever the ticks do:

- each new sample (stamp s, newer than the last one seen, stamp a) feeds every grid point
  t in (a, s] the forecaster has not had, the pose interpolated between the two samples
  (position linearly, attitude by slerp, at alpha = (t - a) / (s - a); a grid point at s
  itself is fed the sample as it is, bit for bit);
- a sample less than a period after the last grid point fed feeds nothing (it becomes the
  next interpolation's start);
- a gap longer than ``max_fill`` periods (a dropout, not an overrun) feeds only its last
  ``max_fill`` grid points: filling seconds of interpolated motion would cost a burst of
  updates in one tick and teach the forecaster a straight line; it is counted in ``gaps``.

Leads. The newest grid point fed, s_m, is d = round((now - s_m) / period) periods before the
tick's deadline ``now``, so the forecaster forecasts d + L steps and returns leads d + 1 .. d + L:
the forecast spans the data's age as well as the horizon, as ``swell.sim.forecasting.
OnlineForecast`` does for a sensor's latency.

Interpolating between the two newest samples adds no lag (nothing later than the newest sample
is fed); a stream much slower than the control rate still reaches the forecaster as straight
segments between its samples, which a forecaster fitted at the control rate models poorly:
feed such a stream through the estimator, which answers at any time.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from swell.control.base import StaticForecast
from swell.errors import InvalidArgumentError
from swell.runtime.interfaces import BaseSample
from swell.sim.forecasting import PoseForecasterLike

_EPS = 1e-6  # of a period: stamps this close to a grid point are on it


class OnlineForecaster:
    """A pose forecaster in the runtime (module docstring).

    Args:
        forecaster: the pose forecaster (dt = the runtime's period).
        period: the runtime's period (s).
        max_fill: the most grid points one sample fills (a longer gap is a dropout).

    Attributes:
        last_stamp: the newest grid point fed (s; -inf before the first sample).
        fed: grid points fed; ``interpolated``: those fed an interpolated pose;
        gaps: gaps longer than ``max_fill`` periods.
    """

    def __init__(self, forecaster: PoseForecasterLike, period: float, max_fill: int = 50) -> None:
        if not period > 0:
            raise InvalidArgumentError(f"period must be > 0 s, got {period}", "period")
        if max_fill < 1:
            raise InvalidArgumentError(f"max_fill must be >= 1, got {max_fill}", "max_fill")
        self.forecaster = forecaster
        self.period = float(period)
        self.max_fill = int(max_fill)
        self.last_stamp = -math.inf
        self.fed = 0
        self.interpolated = 0
        self.gaps = 0
        self._anchor: tuple[float, np.ndarray, np.ndarray] | None = None  # stamp, p, q (xyzw)
        self._origin = 0.0  # s_0, the first sample's stamp: grid point m is s_0 + m period
        self._m = -1  # the index of the newest grid point fed

    def observe(self, sample: BaseSample) -> None:
        """Feed the grid points up to ``sample``'s stamp (module docstring)."""
        s = sample.stamp
        anchor = self._anchor
        if anchor is not None and s <= anchor[0]:
            return  # read again, or older
        p = sample.measurement.T_world_base.translation
        q = sample.attitude()
        if anchor is None:
            self._origin = s
            self._feed(0, p, q)
            self._anchor = (s, p.copy(), np.array(q, dtype=float))
            return
        period, origin, m0 = self.period, self._origin, self._m
        n = math.floor((s - origin) / period + _EPS) - m0  # grid points up to s not yet fed
        if n == 1 and abs(origin + (m0 + 1) * period - s) <= _EPS * period:
            self._feed(m0 + 1, p, q)  # the usual tick: the next grid point's own sample
        elif n >= 1:
            first = 1
            if n > self.max_fill:
                self.gaps += 1
                first = n - self.max_fill + 1
            a, pa, qa = anchor
            quat_a, quat_s = _quaternion(qa), _quaternion(q)
            for m in range(first, n + 1):
                t = origin + (m0 + m) * period
                if m == n and abs(t - s) <= _EPS * period:
                    self._feed(m0 + m, p, q)
                    continue
                alpha = (t - a) / (s - a)
                position = pa + alpha * (p - pa)
                quat = quat_a.slerp(alpha, quat_s)
                self._feed(m0 + m, position, quat.coeffs())
                self.interpolated += 1
        self._anchor = (s, p.copy(), np.array(q, dtype=float))

    def _feed(self, m: int, position: np.ndarray, quaternion: np.ndarray) -> None:
        """Feed grid point ``m``."""
        self.forecaster.update(position, quaternion)
        self._m = m
        self.last_stamp = self._origin + m * self.period
        self.fed += 1

    def forecast(self, sample: BaseSample, now: float, horizon: int) -> StaticForecast:
        self.observe(sample)
        d = max(int(round((now - self.last_stamp) / self.period)), 0)
        fc = self.forecaster.forecast(d + horizon)
        variance = getattr(fc, "variance", None)
        return StaticForecast(
            fc.positions[d : d + horizon],
            fc.rotations[d : d + horizon],
            None if variance is None else variance[d : d + horizon],
        )


def _quaternion(q_xyzw: np.ndarray) -> pin.Quaternion:
    x, y, z, w = (float(v) for v in q_xyzw)
    return pin.Quaternion(w, x, y, z)
