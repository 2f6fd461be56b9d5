"""Simulation: plants, sensors, references and the closed loop (``run_closed_loop``)."""

from swell.sim.forecasting import OnlineForecast, PerfectForecast
from swell.sim.log import RunLog
from swell.sim.metrics import run_metrics
from swell.sim.plant import KinematicPlant
from swell.sim.reference import FixedPose, Waypoints, straight_line
from swell.sim.runner import LoopConfig, run_closed_loop
from swell.sim.sensor import BaseSensor, SensorConfig

__all__ = [
    "BaseSensor",
    "FixedPose",
    "KinematicPlant",
    "LoopConfig",
    "OnlineForecast",
    "PerfectForecast",
    "RunLog",
    "SensorConfig",
    "Waypoints",
    "run_closed_loop",
    "run_metrics",
    "straight_line",
]
