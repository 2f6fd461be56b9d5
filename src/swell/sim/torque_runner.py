"""The torque-level closed loop (Chapter 5): base motion -> controller -> torque plant -> log.

As in the thesis (Section 5.3.3: "it is assumed the current base state, i.e. position, velocity,
acceleration, is known") the controller gets the *true* base pose, twist and acceleration at each
tick (``BaseMotionMeasurement``), and the end-effector reference with its desired acceleration
(``AccelerationReference``; the acceleration is the central difference of the reference twist
over +-1 ms, exact to rounding for the minimum-jerk profiles of ``swell.sim.reference``).
Future base poses come from ``PerfectForecast`` (the true motion) or from an online pose
forecaster fed the true base pose each tick.

At each control tick k:

1. the forecast source observes the base pose and forecasts L steps;
2. the controller returns a joint torque (timed);
3. the world-frame end-effector error against the reference (true base pose) is logged;
4. ``TorquePlant`` applies the torque (clipped to the effort limits, reported) for one control
   period, integrating the rigid-body dynamics with RK4 substeps under the base motion sampled at
   every RK4 stage.

A run stops early, and says so, if the error becomes non-finite or exceeds
``divergence_threshold``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from swell.control.acceleration import AccelerationReference, BaseMotionMeasurement
from swell.control.base import ArmState, Controller
from swell.robots import Robot
from swell.robots.gravity import STANDARD_GRAVITY
from swell.robots.ik import solve_ik
from swell.robots.wrench import ExternalWrench
from swell.sim.forecasting import ForecastSource, OnlineForecast, PerfectForecast
from swell.sim.log import RunLog
from swell.sim.reference import ReferenceTrajectory
from swell.sim.runner import LoopTiming
from swell.sim.torque_plant import BaseSamples, TorquePlant

if TYPE_CHECKING:
    from swell.motion import BaseTrajectory

_REF_EPS = 1e-3  # s, half-width of the central difference of the reference twist


@dataclass
class TorqueLoopConfig(LoopTiming):
    """Timing and plant options of one torque-level run.

    Attributes (besides those of :class:`~swell.sim.runner.LoopTiming`; ``warmup`` defaults to
    0 here, only an online forecaster needs it):
        substeps: RK4 steps of the plant per control tick (10: 1 kHz at 100 Hz control).
        gravity_world: gravity in the world frame (m/s^2).
    """

    warmup: float = 0.0
    substeps: int = 10
    gravity_world: tuple[float, float, float] = tuple(STANDARD_GRAVITY)

    def __post_init__(self) -> None:
        super().__post_init__()
        if isinstance(self.substeps, bool) or int(self.substeps) != self.substeps:
            raise ValueError(f"substeps must be an integer >= 1, got {self.substeps!r}")
        if self.substeps < 1:
            raise ValueError(f"substeps must be an integer >= 1, got {self.substeps!r}")


def _check_covers(base: BaseTrajectory, t0: float, t1: float) -> None:
    if t0 < base.t[0] - 1e-9 or t1 > base.t[-1] + 1e-9:
        raise ValueError(
            f"the base motion covers {base.t[0]:.3f}-{base.t[-1]:.3f} s but the run needs "
            f"{t0:.3f}-{t1:.3f} s (warm-up + duration + horizon): give a longer base motion or "
            "a shorter run"
        )


def run_torque_loop(
    robot: Robot,
    controller: Controller,
    base: BaseTrajectory,
    reference: ReferenceTrajectory,
    config: TorqueLoopConfig,
    forecaster: Callable[[], object] | str | None = "perfect",
    q0: np.ndarray | None = None,
    name: str = "",
    progress: Callable[[int, int], None] | None = None,
    wrench: ExternalWrench | None = None,
) -> RunLog:
    """Run a torque-level ``controller`` (WLN, PJTM, EJTM) on ``robot`` over ``base``.

    ``forecaster`` is ``"perfect"``, None (no forecast) or a factory of a pose forecaster fed the
    true base pose each tick. ``q0`` defaults to the inverse kinematics of the reference's first
    pose; the arm starts at rest. ``wrench`` is an external wrench the plant applies (Chapter 6:
    a payload's weight, a nozzle force); the controller is told of it separately (its own
    ``wrench``). On an arm with massless virtual joints the plant moves them with the
    accelerations the controller commanded (``controller.diagnostics.joint_acceleration``).
    """
    dt = config.dt
    horizon = int(getattr(controller, "horizon", 0))
    n_steps, n_warm, sub = config.steps, config.warmup_steps, int(config.substeps)
    t_start = base.t[0] + config.warmup  # absolute time of tau = 0
    total = n_warm + n_steps + horizon + 1
    tick_times = base.t[0] + np.arange(total) * dt
    _check_covers(base, tick_times[0], tick_times[-1])
    ticks = base.sample(np.clip(tick_times, base.t[0], base.t[-1]))
    positions, rotations = ticks.position, ticks.rotation
    fine_times = t_start + np.arange(n_steps * 2 * sub + 1) * (dt / (2 * sub))
    fine = base.sample(np.clip(fine_times, base.t[0], base.t[-1]))
    fine_rot, fine_quat = fine.rotation, fine.quaternion
    fine_tw, fine_acc = fine.twist_world, fine.acceleration_world

    tau = np.arange(n_steps + horizon + 1) * dt
    ref_pos, ref_rot, ref_twist = reference.sample(tau)
    _, _, tw_plus = reference.sample(tau + _REF_EPS)
    _, _, tw_minus = reference.sample(np.maximum(tau - _REF_EPS, 0.0))
    ref_acc = (tw_plus - tw_minus) / (tau + _REF_EPS - np.maximum(tau - _REF_EPS, 0.0))[:, None]

    if q0 is None:
        T_world_base0 = pin.SE3(rotations[n_warm], positions[n_warm])
        T_base_target = T_world_base0.actInv(pin.SE3(ref_rot[0], ref_pos[0]))
        q0 = solve_ik(robot, T_base_target, what="reference pose at t = 0")
    gravity = np.asarray(config.gravity_world, dtype=float)
    plant = TorquePlant(robot, dt, q0, substeps=sub, gravity_world=gravity, wrench=wrench)
    virtual = robot.virtual

    source: ForecastSource | None
    if forecaster is None or horizon == 0:
        source = None
    elif forecaster == "perfect":
        source = PerfectForecast(positions[n_warm:], rotations[n_warm:])
    elif callable(forecaster):
        source = OnlineForecast(forecaster(), 0)
        quats = ticks.quaternion
        for k in range(n_warm):
            source.observe(k - n_warm, pin.SE3(rotations[k], positions[k]), quats[k])
    else:
        raise ValueError(f"forecaster must be 'perfect', None or a factory, got {forecaster!r}")

    controller.reset()
    log = RunLog.allocate(name, robot, n_steps, dt, horizon, 0)
    limit = controller.effort_limit
    log.allocate_torque(limit)
    log.q0 = np.asarray(q0, dtype=float).copy()
    log.lower, log.upper = robot.lower.copy(), robot.upper.copy()
    span = 2 * sub
    for k in range(n_steps):
        tick = n_warm + k
        f = span * k
        T_world_base = pin.SE3(rotations[tick], positions[tick])
        forecast = None
        if source is not None:
            source.observe(k, T_world_base, None)
            forecast = source.forecast(k, horizon)
        measurement = BaseMotionMeasurement(T_world_base, fine_tw[f].copy(), fine_acc[f].copy())
        ref = AccelerationReference(
            ref_pos[k : k + horizon + 1],
            ref_rot[k : k + horizon + 1],
            ref_twist[k],
            ref_acc[k],
        )
        arm = ArmState(plant.q.copy(), plant.dq.copy())

        start = time.perf_counter()
        command = controller.step(arm, measurement, forecast, ref)
        elapsed = time.perf_counter() - start
        if command.joint_torque is None:
            raise ValueError(
                f"{type(controller).__name__} returned no joint_torque: the torque loop needs a "
                "torque-level controller (WLN, PJTM, EJTM)"
            )

        T_world_ee = T_world_base * robot.fk(arm.q)
        log.record(k, arm, command, elapsed, T_world_ee, ref_pos[k], ref_rot[k])
        if not log.healthy(k, config.divergence_threshold):
            break
        samples = BaseSamples(
            fine_rot[f : f + span + 1],
            fine_tw[f : f + span + 1],
            fine_acc[f : f + span + 1],
            fine_quat[f : f + span + 1],
        )
        virtual_acc = None
        if virtual.any():
            commanded = controller.diagnostics.joint_acceleration
            if commanded is None:
                raise ValueError(
                    f"{robot.name!r} has virtual joints: the controller must report the joint "
                    "accelerations it commanded in diagnostics.joint_acceleration"
                )
            virtual_acc = np.asarray(commanded)[virtual]
        report = plant.step(command.joint_torque, samples, virtual_acc)
        demand = controller.diagnostics.torque_demand
        log.record_torque(
            k,
            command.joint_torque if demand is None else demand,
            report.applied_torque,
            command.saturated or report.clipped,
            controller.diagnostics.gravity_change,
        )
        if progress is not None:
            progress(k + 1, n_steps)
    log.position_limit_hits = plant.limit_hits
    log.plant_torque_clips = plant.torque_clips
    log.controller_torque_clips = controller.diagnostics.torque_clips
    log.finish(0, 0, controller.diagnostics.forecast_rejections)
    log.base_positions = positions[n_warm : n_warm + log.n]
    log.base_rotations = rotations[n_warm : n_warm + log.n]
    log.reference_positions = ref_pos[: log.n]
    return log
