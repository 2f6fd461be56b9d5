"""The parts of the runtime a user swaps: where the base motion and the arm state come from,
where the commands go, what the end-effector should do, and how the base is forecast.

Times. Every ``stamp`` and ``arrival`` is on the runtime's clock (``swell.runtime.clock``): an
adapter for a real sensor converts its own time base once, where it receives the data. The
*stamp* is when the data describes the world (the measurement instant); the *arrival* is when the
runtime got it (None: when ``read`` returned it). Data ages are measured from stamps, the
input-to-command latency from arrivals.

Each part implements one protocol:

- ``BaseSource``: the newest base measurement (pose, and twist and acceleration where known),
  from a pose stream, or an IMU and pose fixes through the base state estimator
  (``swell.estimate``). ``read`` returns the newest, or None before the first.
- ``ArmInterface``: ``read`` the newest ``JointState``; ``send`` a ``Command`` (joint velocity, or
  joint torque when ``torque_level``). The runtime's safety stage (``swell.runtime.safety``)
  checks what comes in and limits what goes out; the interface just moves data.
- ``ReferenceSource``: the world-frame end-effector reference over the horizon at run time tau.
- ``Forecaster``: the base forecast over the horizon from the newest base sample.
- ``StopInput``: anything that can ask for the controlled stop (a stop topic, a button, a
  watchdog of another process), polled once per tick; ``StopFlag`` is one an adapter can set
  from any thread (a ROS 2 subscription's callback).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pinocchio as pin

from swell.control.acceleration import BaseMotionMeasurement
from swell.control.base import BaseForecast, Command, Reference


@dataclass(frozen=True)
class JointState:
    """One arm message: joint positions (rad or m), velocities and, where measured, efforts.

    Attributes:
        stamp: measurement time (runtime clock, s).
        names: joint names, in the order of the arrays.
        q, dq: joint positions (``nv``: a continuous joint as its angle, as ROS sends it) and
            velocities.
        effort: measured joint torques (N m), or None.
        arrival: when the runtime received it (runtime clock, s), or None (at ``read``).
    """

    stamp: float
    names: tuple[str, ...]
    q: np.ndarray
    dq: np.ndarray
    effort: np.ndarray | None = None
    arrival: float | None = None


@dataclass(frozen=True)
class BaseSample:
    """One base measurement.

    Attributes:
        stamp: the instant it describes (runtime clock, s).
        measurement: pose ``T_world_base``, twist and acceleration (world frame; None where not
            known).
        quaternion: the attitude as (x, y, z, w), the forecaster's input (None: from the pose).
        arrival: when the runtime received it (runtime clock, s), or None (at ``read``).
    """

    stamp: float
    measurement: BaseMotionMeasurement
    quaternion: np.ndarray | None = None
    arrival: float | None = None

    def attitude(self) -> np.ndarray:
        """The attitude quaternion (x, y, z, w)."""
        if self.quaternion is not None:
            return self.quaternion
        return pin.Quaternion(self.measurement.T_world_base.rotation).coeffs()


class BaseSource(Protocol):
    """Where the base motion comes from."""

    def read(self) -> BaseSample | None:
        """The newest base sample, or None before the first."""
        ...


class ArmInterface(Protocol):
    """The arm: joint state in, commands out.

    Attributes:
        joint_names: the joints the commands address, in command order.
        torque_level: True if ``send`` takes joint torques, False for joint velocities.
    """

    joint_names: tuple[str, ...]
    torque_level: bool

    def read(self) -> JointState | None:
        """The newest joint state, or None before the first."""
        ...

    def send(self, command: Command) -> None:
        """Send ``command`` (already limited by the safety stage)."""
        ...


class ReferenceSource(Protocol):
    """The end-effector task."""

    def reference(self, tau: float, horizon: int, period: float) -> Reference:
        """The world-frame reference at run times tau, tau + period, ..., tau + horizon period
        (tau = 0 when the run starts)."""
        ...


class Forecaster(Protocol):
    """The base forecast a predictive controller needs (an online forecaster also has
    ``observe(sample)``, which the runtime's warm-up feeds)."""

    def forecast(self, sample: BaseSample, now: float, horizon: int) -> BaseForecast:
        """Forecast base poses one period apart, for the ``horizon`` ticks after ``now`` (the
        tick's deadline, runtime clock), from ``sample``, the newest base sample."""
        ...


class StopInput(Protocol):
    """A stop input, polled by the runtime at the start of every tick."""

    def poll(self) -> str | None:
        """Why the arm must stop (a reason for the log and the summary), or None."""
        ...


class StopFlag:
    """A ``StopInput`` set from any thread: ``trigger`` asks for the stop, latched until
    ``clear``; the first reason is kept."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._reason: str | None = None

    def trigger(self, reason: str = "stop input") -> None:
        with self._lock:
            if self._reason is None:
                self._reason = str(reason)

    def clear(self) -> None:
        with self._lock:
            self._reason = None

    def poll(self) -> str | None:
        return self._reason
