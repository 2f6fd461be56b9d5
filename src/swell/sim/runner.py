"""The closed loop: base motion -> sensor -> forecaster -> controller -> plant -> log.

Run time tau = 0 is when control starts. Before it, a warm-up lets the forecaster fill its
window from the measured base (the arm is not simulated then). At each control tick k:

1. the sensor gives the measured base pose and twist (late and noisy as configured);
2. the forecast source observes it and forecasts the base over the controller's horizon;
3. the controller gets the arm state, the measurement, the forecast and the world reference
   over t .. t+L, and returns joint velocities (timed);
4. the error of the end-effector against the reference at t, in the world frame with the *true*
   base pose, is logged; the plant integrates the command over one step.

A run stops early, and says so, if the end-effector error becomes non-finite or exceeds
``divergence_threshold`` (the loop went unstable).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from swell.control.base import ArmState, BaseMeasurement, Controller, Diagnostics, Reference
from swell.robots import Robot
from swell.robots.ik import solve_ik
from swell.sim.forecasting import ForecastSource, OnlineForecast, PerfectForecast
from swell.sim.log import RunLog
from swell.sim.plant import KinematicPlant
from swell.sim.reference import ReferenceTrajectory
from swell.sim.sensor import BaseSensor, SensorConfig

if TYPE_CHECKING:
    from swell.motion import BaseTrajectory

ForecastFactory = Callable[[], object]


@dataclass
class LoopTiming:
    """Timing shared by the kinematic and torque-level loops, checked on construction.

    Attributes:
        dt: control period (s).
        duration: controlled time (s).
        warmup: time (s) before control starts, for the forecaster to fill its window.
        divergence_threshold: end-effector error (m) beyond which the run is declared diverged.
    """

    dt: float = 0.01
    duration: float = 10.0
    warmup: float = 1.0
    divergence_threshold: float = 0.5

    def __post_init__(self) -> None:
        if not (self.dt > 0 and np.isfinite(self.dt)):
            raise ValueError(f"dt must be > 0 s, got {self.dt}")
        if not self.duration > 0:
            raise ValueError(f"duration must be > 0 s, got {self.duration}")
        if self.warmup < 0:
            raise ValueError(f"warmup must be >= 0 s, got {self.warmup}")

    @property
    def steps(self) -> int:
        return int(round(self.duration / self.dt))

    @property
    def warmup_steps(self) -> int:
        return int(round(self.warmup / self.dt))


@dataclass
class LoopConfig(LoopTiming):
    """Timing and plant options of one closed-loop run (kinematic plant).

    Attributes (besides those of :class:`LoopTiming`):
        plant_lag: first-order time constant (s) of the joint velocity response.
        plant_delay_steps: whole steps between command and joints.
        sensor: latency and noise of the base sensor.
    """

    plant_lag: float = 0.0
    plant_delay_steps: int = 0
    sensor: SensorConfig = field(default_factory=SensorConfig)


def sample_base(
    base: BaseTrajectory, times: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """True base positions, rotations R_world_base and world twists at ``times`` (absolute)."""
    if times[0] < base.t[0] - 1e-9 or times[-1] > base.t[-1] + 1e-9:
        raise ValueError(
            f"the base motion covers {base.t[0]:.3f}-{base.t[-1]:.3f} s but the run needs "
            f"{times[0]:.3f}-{times[-1]:.3f} s (warm-up + duration + horizon): give a longer "
            "base motion or a shorter run"
        )
    sampled = base.sample(np.clip(times, base.t[0], base.t[-1]))
    return sampled.position, sampled.rotation, sampled.twist_world


def run_closed_loop(
    robot: Robot,
    controller: Controller,
    base: BaseTrajectory,
    reference: ReferenceTrajectory,
    config: LoopConfig,
    forecaster: ForecastFactory | str | None = "perfect",
    q0: np.ndarray | None = None,
    name: str = "",
    progress: Callable[[int, int], None] | None = None,
) -> RunLog:
    """Run ``controller`` on ``robot`` over ``base`` (a ``BaseTrajectory``) tracking ``reference``.

    ``forecaster`` is ``"perfect"`` (true future poses), None (no forecast: feedback
    controllers), or a factory returning a pose forecaster fed the measured base each tick.
    ``q0`` defaults to the inverse kinematics of the reference's first pose.
    """
    dt = config.dt
    horizon = int(getattr(controller, "horizon", 0))
    n_steps = config.steps
    n_warm = config.warmup_steps
    latency = int(round(config.sensor.latency / dt))
    total = n_warm + n_steps + horizon + 1
    tau = (np.arange(total) - n_warm) * dt
    positions, rotations, twists = sample_base(base, base.t[0] + config.warmup + tau)
    sensor = BaseSensor(positions, rotations, twists, dt, config.sensor)

    ref_pos, ref_rot, ref_twist = reference.sample(tau[n_warm:])
    if q0 is None:
        T_world_base0 = pin.SE3(rotations[n_warm], positions[n_warm])
        T_base_target = T_world_base0.actInv(pin.SE3(ref_rot[0], ref_pos[0]))
        q0 = solve_ik(robot, T_base_target, what="reference pose at t = 0")
    plant = KinematicPlant(robot, dt, q0, config.plant_lag, config.plant_delay_steps)

    source: ForecastSource | None
    if forecaster is None or horizon == 0:
        source = None
    elif forecaster == "perfect":
        source = PerfectForecast(positions[n_warm:], rotations[n_warm:])
    elif callable(forecaster):
        source = OnlineForecast(forecaster(), latency)
    else:
        raise ValueError(f"forecaster must be 'perfect', None or a factory, got {forecaster!r}")

    if source is not None:
        for k in range(n_warm):
            source.observe(
                k - n_warm, sensor.measure(k)[0], sensor.quaternions[sensor.sample_index(k)]
            )
    true_poses = [pin.SE3(R, p) for R, p in zip(rotations, positions, strict=True)]

    controller.reset()
    # a test double without the Controller protocol's limits and telemetry: the robot's, none
    limit = getattr(controller, "velocity_limit", robot.velocity_limit)
    log = RunLog.allocate(name, robot, n_steps, dt, horizon, latency, limit)
    log.q0 = np.asarray(q0, dtype=float).copy()
    for k in range(n_steps):
        tick = n_warm + k
        T_meas, twist_meas = sensor.measure(tick)
        forecast = None
        if source is not None:
            source.observe(k, T_meas, sensor.quaternions[sensor.sample_index(tick)])
            forecast = source.forecast(k, horizon)
        ref = Reference(ref_pos[k : k + horizon + 1], ref_rot[k : k + horizon + 1], ref_twist[k])
        arm = ArmState(plant.q.copy(), plant.dq.copy())

        start = time.perf_counter()
        command = controller.step(arm, BaseMeasurement(T_meas, twist_meas), forecast, ref)
        elapsed = time.perf_counter() - start

        T_world_ee = true_poses[tick] * robot.fk(arm.q)
        log.record(k, arm, command, elapsed, T_world_ee, ref_pos[k], ref_rot[k])
        if not log.healthy(k, config.divergence_threshold):
            break
        plant.step(command.joint_velocity)
        if progress is not None:
            progress(k + 1, n_steps)
    log.position_limit_hits = plant.limit_hits
    diagnostics = getattr(controller, "diagnostics", None) or Diagnostics()
    log.finish(diagnostics.qp_failures, diagnostics.qp_solves, diagnostics.forecast_rejections)
    log.base_positions = positions[n_warm : n_warm + log.n]
    log.base_rotations = rotations[n_warm : n_warm + log.n]
    log.reference_positions = ref_pos[: log.n]
    return log
