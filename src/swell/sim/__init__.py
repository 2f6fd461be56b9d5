"""Simulation: the closed loop (one skeleton for the kinematic and the torque-level plant),
plants, sensors, references, scenarios and sweeps."""

from swell.sim.forecasting import OnlineForecast, PerfectForecast
from swell.sim.kinematic_plant import KinematicPlant, KinematicPlantConfig
from swell.sim.log import RunLog
from swell.sim.loop import LoopConfig, run_closed_loop
from swell.sim.metrics import run_metrics
from swell.sim.plant import Plant, TickReport
from swell.sim.reference import FixedPose, Waypoints, straight_line
from swell.sim.sensor import BaseSensor, SensorConfig
from swell.sim.torque_plant import BaseSamples, TorquePlant, TorquePlantConfig

__all__ = [
    "BaseSamples",
    "BaseSensor",
    "FixedPose",
    "KinematicPlant",
    "KinematicPlantConfig",
    "LoopConfig",
    "OnlineForecast",
    "PerfectForecast",
    "Plant",
    "RunLog",
    "SensorConfig",
    "TickReport",
    "TorquePlant",
    "TorquePlantConfig",
    "Waypoints",
    "run_closed_loop",
    "run_metrics",
    "straight_line",
]
