"""Simulation: plants, sensors, references and the closed loops (``run_closed_loop``, and
``run_torque_loop`` for torque-level control)."""

from swell.sim.forecasting import OnlineForecast, PerfectForecast
from swell.sim.log import RunLog
from swell.sim.metrics import run_metrics
from swell.sim.plant import KinematicPlant
from swell.sim.reference import FixedPose, Waypoints, straight_line
from swell.sim.runner import LoopConfig, run_closed_loop
from swell.sim.sensor import BaseSensor, SensorConfig
from swell.sim.sweep import (
    SweepError,
    SweepParameter,
    SweepResult,
    build_variants,
    parse_set,
    run_sweep,
)
from swell.sim.torque_plant import BaseSamples, TorquePlant
from swell.sim.torque_runner import TorqueLoopConfig, run_torque_loop

__all__ = [
    "BaseSamples",
    "BaseSensor",
    "TorqueLoopConfig",
    "TorquePlant",
    "run_torque_loop",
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
    "SweepError",
    "SweepParameter",
    "SweepResult",
    "build_variants",
    "parse_set",
    "run_sweep",
]
