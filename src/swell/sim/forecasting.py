"""Where the controller's base forecast comes from in a simulation.

- ``PerfectForecast``: the true future base poses (an upper bound on what prediction can give,
  and the reference for tests).
- ``OnlineForecast``: a pose forecaster (``swell.forecast.PoseForecaster`` or anything with
  ``update(position, quaternion_xyzw)`` and ``forecast(steps)``) fed the *measured* base pose
  each tick. With a sensor latency of d steps its newest sample is d steps old, so it forecasts
  d + L steps and the controller gets leads d+1 .. d+L: the forecast spans the latency as well as
  the horizon.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import pinocchio as pin

from swell.control.base import BaseForecast, StaticForecast


class PoseForecasterLike(Protocol):
    def update(self, position: np.ndarray, quaternion_xyzw: np.ndarray) -> None: ...

    def forecast(self, steps: int) -> BaseForecast: ...


class ForecastSource(Protocol):
    def observe(
        self, tick: int, T_world_base: pin.SE3, quaternion_xyzw: np.ndarray | None = None
    ) -> None: ...

    def forecast(self, tick: int, horizon: int) -> StaticForecast: ...


class PerfectForecast:
    """True base poses at ticks t+1 .. t+L."""

    def __init__(self, positions: np.ndarray, rotations: np.ndarray) -> None:
        self.positions = positions
        self.rotations = rotations

    def observe(
        self, tick: int, T_world_base: pin.SE3, quaternion_xyzw: np.ndarray | None = None
    ) -> None:
        return None

    def forecast(self, tick: int, horizon: int) -> StaticForecast:
        sl = slice(tick + 1, tick + 1 + horizon)
        return StaticForecast(self.positions[sl], self.rotations[sl])


class OnlineForecast:
    """A pose forecaster fed the measured base pose; forecasts across latency and horizon."""

    def __init__(self, forecaster: PoseForecasterLike, latency_steps: int = 0) -> None:
        self.forecaster = forecaster
        self.latency_steps = int(latency_steps)

    def observe(
        self, tick: int, T_world_base: pin.SE3, quaternion_xyzw: np.ndarray | None = None
    ) -> None:
        if quaternion_xyzw is None:
            quaternion_xyzw = pin.Quaternion(T_world_base.rotation).coeffs()
        self.forecaster.update(T_world_base.translation, quaternion_xyzw)

    def forecast(self, tick: int, horizon: int) -> StaticForecast:
        d = self.latency_steps
        fc = self.forecaster.forecast(d + horizon)
        variance = getattr(fc, "variance", None)
        return StaticForecast(
            fc.positions[d : d + horizon],
            fc.rotations[d : d + horizon],
            None if variance is None else variance[d : d + horizon],
        )
