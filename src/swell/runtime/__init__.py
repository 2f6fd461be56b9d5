"""The real-time runtime: one controller at a fixed rate against a clock, safety at the output
stage, swappable parts.

- ``clock``: the ``Clock`` protocol, the wall clock, a fake clock, the deadline grid;
- ``stats``: overruns, jitter, latency, data ages, part costs, in bounded memory;
- ``interfaces``: ``BaseSource``, ``ArmInterface`` (``JointState``), ``ReferenceSource``,
  ``Forecaster``;
- ``forecasting``: a pose forecaster in the runtime;
- ``safety``: limits on every command, the watchdog, the controlled stop;
- ``runtime``: the ``Runtime`` that composes them;
- ``sim``: a simulated arm and base built from a scenario (``swell serve --sim``);
- ``estimated_source``: the base state estimator live, as a base source;
- ``ur``: Universal Robots arms through ``ur_rtde`` (the ``ur`` extra; not tested on a robot);
- ``ros2``: ROS 2 I/O over DDS without a ROS installation (the ``ros`` extra: Cyclone DDS), and
  the simulator as a ROS 2 robot (``swell simnode``);
- ``recording``, ``recording_decorators``, ``bag_format``: a run recorded as a ROS 2 bag (MCAP)
  (``swell serve --record``); ``replay``: the controller re-run on a recording (``swell replay``).
"""

from swell.runtime.clock import Clock, DeadlineGrid, FakeClock, MonotonicClock
from swell.runtime.estimated_source import EstimatedBaseSource
from swell.runtime.forecasting import OnlineForecaster
from swell.runtime.interfaces import (
    ArmInterface,
    BaseSample,
    BaseSource,
    Forecaster,
    JointState,
    ReferenceSource,
    StopFlag,
    StopInput,
)
from swell.runtime.runtime import RunSummary, Runtime
from swell.runtime.safety import SafetyConfig, SafetyStage
from swell.runtime.stats import LogHistogram, RuntimeStats

__all__ = [
    "ArmInterface",
    "BaseSample",
    "BaseSource",
    "Clock",
    "DeadlineGrid",
    "EstimatedBaseSource",
    "FakeClock",
    "Forecaster",
    "JointState",
    "LogHistogram",
    "MonotonicClock",
    "OnlineForecaster",
    "ReferenceSource",
    "RunSummary",
    "Runtime",
    "RuntimeStats",
    "SafetyConfig",
    "SafetyStage",
    "StopFlag",
    "StopInput",
]
