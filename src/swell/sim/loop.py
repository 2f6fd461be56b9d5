"""The closed loop, one skeleton for both plants: base motion -> sensor -> forecaster ->
controller -> plant -> log.

Run time tau = 0 is when control starts. Before it, a warm-up lets an online forecaster fill its
window from the measured base (the arm is not simulated then). At each control tick k:

1. the sensor gives the measured base pose, twist and acceleration (late and noisy as
   configured, ``swell.sim.sensor``);
2. the forecast source observes the measured pose and forecasts the base over the controller's
   horizon (``swell.sim.forecasting``: the true future, or an online pose forecaster);
3. the controller gets the arm state, the measurement, the forecast and the world reference over
   t .. t+L with the desired acceleration at t (``AccelerationReference``: the central
   difference of the reference twist over +-1 ms, exact to rounding for the minimum-jerk
   profiles of ``swell.sim.reference``), and returns a ``Command`` (timed);
4. the error of the end-effector against the reference at t, in the world frame with the *true*
   base pose, is logged with the command;
5. the plant (``swell.sim.plant.Plant``: kinematic or torque-level, chosen by the
   configuration's ``plant``) applies the command for one control period; at torque level the
   torque it applied and whether it clipped are logged too.

What the controller did over the run (QP solves and failures, rejected forecasts, clipped
torques) is read from its ``diagnostics`` when the run ends.

Long runs. By default the loop samples everything a run needs up front: the base at every tick,
the reference, the sensor's noise, the torque plant's base samples, and the log preallocates
every time series. ``LoopConfig.chunk`` samples them a chunk of that many seconds at a time
instead (the base, reference and sensor samples of one chunk, and the ticks its forecasts and
latency reach into), and ``LoopConfig.log`` (``swell.sim.log.LogConfig(summary=True)``) keeps
running statistics in place of the time series: the run's memory then does not grow with its
length (``scripts/long_run.py``, an hour at 1 kHz; ``tests/test_long_run.py``). A run in one
chunk is the default run, to the bit; in chunks, only the sensor's noise differs (drawn per
chunk), and the base samples (``swell.motion.SeaMotion`` is evaluated on demand) are the same
numbers. Chunks need the pose sensor (``SensorConfig``): the IMU sensing simulates its streams
for the whole run.

A run stops early, and says so, if the end-effector error becomes non-finite or exceeds
``divergence_threshold``, or the controller fails numerically (``NUMERICAL_FAILURES``: a
singular matrix on a state the unstable loop drove it to): the run is then marked diverged with
the reason.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from swell.control.acceleration import AccelerationReference
from swell.control.base import ArmState, Controller
from swell.errors import InvalidArgumentError
from swell.robots import Robot
from swell.robots.ik import solve_ik
from swell.sim.forecasting import ForecastSource, OnlineForecast, PerfectForecast
from swell.sim.kinematic_plant import KinematicPlantConfig
from swell.sim.log import LogConfig, RunLog
from swell.sim.plant import PlantConfig, PlantSetup, TickSamples
from swell.sim.reference import ReferenceTrajectory
from swell.sim.sensing import SensingConfig, build_sensing
from swell.sim.sensor import SensorConfig

if TYPE_CHECKING:
    from swell.motion import BaseTrajectory

ForecastFactory = Callable[[], object]
_REF_EPS = 1e-3  # s, half-width of the central difference of the reference twist
# A controller's numerical failure (a singular matrix, a non-finite acceleration) on a state the
# loop drove it to ends the run as diverged, reported with its reason, not as a crash that loses
# every other method's run.
NUMERICAL_FAILURES = (FloatingPointError, np.linalg.LinAlgError)


@dataclass
class LoopConfig:
    """Timing, sensor and plant of one closed-loop run, checked on construction.

    Attributes:
        dt: control period (s).
        duration: controlled time (s).
        warmup: time (s) before control starts, for an online forecaster to fill its window.
        divergence_threshold: end-effector error (m) beyond which the run is declared diverged.
        sensor: how the base is sensed (``swell.sim.sensing``): ``SensorConfig`` (pose and
            twist with white noise at the control rate) or ``ImuFixSensorConfig`` (an IMU and
            pose fixes, fused by the base state estimator or used raw).
        plant: the plant and its options: ``KinematicPlantConfig`` (velocity-resolved arm,
            the default) or ``swell.sim.torque_plant.TorquePlantConfig`` (rigid-body dynamics).
        chunk: seconds of base, reference and sensor samples prepared at a time (None: the
            whole run up front, the default); for runs too long to sample at once (module
            docstring). Needs the pose sensor (``SensorConfig``).
        log: what the log keeps (``LogConfig``: every time series, the default, or running
            statistics only).
    """

    dt: float = 0.01
    duration: float = 10.0
    warmup: float = 1.0
    divergence_threshold: float = 0.5
    sensor: SensingConfig = field(default_factory=SensorConfig)
    plant: PlantConfig = field(default_factory=KinematicPlantConfig)
    chunk: float | None = None
    log: LogConfig = field(default_factory=LogConfig)

    def __post_init__(self) -> None:
        if self.chunk is not None:
            if not (np.isfinite(self.chunk) and self.chunk > 0):
                raise InvalidArgumentError(f"chunk must be > 0 s, got {self.chunk}", "chunk")
            if not isinstance(self.sensor, SensorConfig):
                raise InvalidArgumentError(
                    "a run in chunks needs the pose sensor (SensorConfig): the IMU sensing "
                    "simulates its streams for the whole run",
                    "chunk",
                )
        if not (self.dt > 0 and np.isfinite(self.dt)):
            raise InvalidArgumentError(f"dt must be > 0 s, got {self.dt}", "dt")
        if not self.duration > 0:
            raise InvalidArgumentError(f"duration must be > 0 s, got {self.duration}", "duration")
        if self.warmup < 0:
            raise InvalidArgumentError(f"warmup must be >= 0 s, got {self.warmup}", "warmup")

    @property
    def steps(self) -> int:
        return int(round(self.duration / self.dt))

    @property
    def warmup_steps(self) -> int:
        return int(round(self.warmup / self.dt))


def _check_covers(base: BaseTrajectory, first: float, last: float) -> None:
    if first < base.t[0] - 1e-9 or last > base.t[-1] + 1e-9:
        raise InvalidArgumentError(
            f"the base motion covers {base.t[0]:.3f}-{base.t[-1]:.3f} s but the run needs "
            f"{first:.3f}-{last:.3f} s (warm-up + duration + horizon): give a longer "
            "base motion or a shorter run",
            "base",
        )


def sample_ticks(base: BaseTrajectory, times: np.ndarray) -> TickSamples:
    """The true base motion at ``times`` (absolute), which the base motion must cover."""
    _check_covers(base, times[0], times[-1])
    s = base.sample(np.clip(times, base.t[0], base.t[-1]))
    return TickSamples(s.position, s.rotation, s.quaternion, s.twist_world, s.acceleration_world)


def _rows(ticks: TickSamples, start: int, stop: int) -> TickSamples:
    """Rows ``start`` .. ``stop - 1`` of every array of ``ticks`` (views)."""
    return TickSamples(
        ticks.position[start:stop],
        ticks.rotation[start:stop],
        ticks.quaternion[start:stop],
        ticks.twist_world[start:stop],
        ticks.acceleration_world[start:stop],
    )


def sample_reference(
    reference: ReferenceTrajectory, count: int, dt: float, first: int = 0
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Positions, rotations, twists and accelerations (world frame) of ``reference`` at the
    ``count`` ticks from tick ``first`` (tau = first dt); the acceleration is the central
    difference of the twist over +-1 ms (one-sided at tau = 0)."""
    tau = np.arange(first, first + count) * dt
    ref_pos, ref_rot, ref_twist = reference.sample(tau)
    _, _, tw_plus = reference.sample(tau + _REF_EPS)
    _, _, tw_minus = reference.sample(np.maximum(tau - _REF_EPS, 0.0))
    ref_acc = (tw_plus - tw_minus) / (tau + _REF_EPS - np.maximum(tau - _REF_EPS, 0.0))[:, None]
    return ref_pos, ref_rot, ref_twist, ref_acc


def initial_configuration(
    robot: Robot, T_world_base: pin.SE3, position: np.ndarray, rotation: np.ndarray
) -> np.ndarray:
    """Joint positions that put the end-effector on the reference pose at t = 0 (by IK)."""
    T_base_target = T_world_base.actInv(pin.SE3(rotation, position))
    return solve_ik(robot, T_base_target, what="reference pose at t = 0")


def forecast_source(
    forecaster: ForecastFactory | str | None,
    horizon: int,
    ticks: TickSamples,
    first: int,
    latency_steps: int,
) -> ForecastSource | None:
    """Where the controller's forecast comes from: None (no forecast, or horizon 0), the true
    future base poses (``"perfect"``) or an online forecaster built by the factory."""
    if forecaster is None or horizon == 0:
        return None
    if isinstance(forecaster, str) and forecaster == "perfect":
        return PerfectForecast(ticks.position[first:], ticks.rotation[first:])
    if callable(forecaster):
        return OnlineForecast(forecaster(), latency_steps)
    raise InvalidArgumentError(
        f"forecaster must be 'perfect', None or a factory, got {forecaster!r}", "forecaster"
    )


class _EndEffectorPose:
    """T_base_ee(q) for the log, on its own ``pinocchio.Data`` (the controller's stays as its
    step left it): one forward-kinematics pass and the end-effector's placement, the numbers
    ``Robot.fk`` gives without its argument checks (q comes from the plant)."""

    def __init__(self, robot: Robot) -> None:
        self.model, self.data, self.fid = robot.model, robot.model.createData(), robot.ee_frame_id

    def __call__(self, q: np.ndarray) -> pin.SE3:
        pin.forwardKinematics(self.model, self.data, q)
        return pin.updateFramePlacement(self.model, self.data, self.fid)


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

    ``config.plant`` chooses the plant: a velocity-level controller on the kinematic plant, a
    torque-level one (WLN, PJTM, EJTM) on ``TorquePlantConfig``'s rigid-body arm, whose external
    wrench the controller is told of separately (its own ``wrench``). ``forecaster`` is
    ``"perfect"`` (true future poses), None (no forecast: feedback controllers), or a factory
    returning a pose forecaster fed the measured base each tick. ``q0`` defaults to the inverse
    kinematics of the reference's first pose; the arm starts at rest.
    """
    dt = config.dt
    horizon = int(controller.horizon)
    n_steps, n_warm = config.steps, config.warmup_steps
    total = n_warm + n_steps + horizon + 1
    t_start = base.t[0] + config.warmup  # absolute time of tau = 0
    _check_covers(base, t_start - n_warm * dt, t_start + (total - 1 - n_warm) * dt)

    def tick_times(lo: int, hi: int) -> np.ndarray:  # absolute times of ticks lo .. hi - 1
        return t_start + (np.arange(lo, hi) - n_warm) * dt

    size = n_steps if config.chunk is None else max(int(round(config.chunk / dt)), 1)
    chunks = [(k0, min(k0 + size, n_steps)) for k0 in range(0, n_steps, size)]
    k0, k1 = chunks[0]
    # the first chunk: the warm-up, its ticks, and the ticks its forecasts reach into
    hi = n_warm + k1 + horizon + 1
    ticks = sample_ticks(base, tick_times(0, hi))
    ref_pos, ref_rot, ref_twist, ref_acc = sample_reference(reference, k1 + horizon + 1, dt)
    if q0 is None:
        T_world_base0 = pin.SE3(ticks.rotation[n_warm], ticks.position[n_warm])
        q0 = initial_configuration(robot, T_world_base0, ref_pos[0], ref_rot[0])
    plant = config.plant.build(PlantSetup(robot, dt, q0, base, t_start, k1))
    truth = plant.base_truth(ticks, n_warm)
    # the sensor gets each tick once: up to the chunk's end (all of it in the last chunk)
    sensor = build_sensing(
        config.sensor,
        _rows(truth, 0, hi if len(chunks) == 1 else n_warm + k1),
        base,
        tick_times(0, hi),
        dt,
        n_warm,
    )
    source = forecast_source(forecaster, horizon, ticks, n_warm, sensor.latency_steps)
    perfect = isinstance(source, PerfectForecast)  # indexed from the chunk's first tick
    for k in range(n_warm):
        measured = sensor.measure(k).T_world_base  # an estimator runs through the warm-up too
        if source is not None:
            source.observe(k - n_warm, measured, sensor.quaternion(k))

    controller.reset()
    log = RunLog.allocate(
        name,
        robot,
        n_steps,
        dt,
        horizon,
        sensor.latency_steps,
        controller.velocity_limit,
        config.log,
    )
    if plant.torque_level:
        log.allocate_torque(controller.effort_limit)
    log.q0 = np.array(robot.joint_positions(np.asarray(q0, dtype=float)))  # joint positions
    log.lower, log.upper = robot.lower.copy(), robot.upper.copy()
    diagnostics = controller.diagnostics
    true_fk = _EndEffectorPose(robot)
    kept: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []  # base and reference, logged
    lo = 0  # the tick of row 0 of ``ticks``
    stopped = False
    for index, (k0, k1) in enumerate(chunks):
        if index:  # a later chunk: its samples replace the last chunk's
            lo, hi = n_warm + k0, n_warm + k1 + horizon + 1
            ticks = sample_ticks(base, tick_times(lo, hi))
            ref_pos, ref_rot, ref_twist, ref_acc = sample_reference(
                reference, k1 - k0 + horizon + 1, dt, k0
            )
            plant.prepare(k0, k1 - k0)
            truth = plant.base_truth(ticks, 0)
            new = _rows(truth, sensor.end - lo, hi - lo if index == len(chunks) - 1 else k1 - k0)
            sensor.extend(new.position, new.rotation, new.twist_world, new.acceleration_world, lo)
            if perfect:
                source = PerfectForecast(ticks.position, ticks.rotation)
        first = n_warm + k0 - lo  # row of tick k0
        true_poses = [
            pin.SE3(R, p)
            for R, p in zip(
                ticks.rotation[first : first + k1 - k0],
                ticks.position[first : first + k1 - k0],
                strict=True,
            )
        ]
        for k in range(k0, k1):
            tick = n_warm + k
            i = k - k0  # row of tick k in the chunk's reference
            measurement = sensor.measure(tick)
            forecast = None
            if source is not None:
                source.observe(k, measurement.T_world_base, sensor.quaternion(tick))
                forecast = source.forecast(i if perfect else k, horizon)
            window = slice(i, i + horizon + 1)
            ref = AccelerationReference(ref_pos[window], ref_rot[window], ref_twist[i], ref_acc[i])
            arm = ArmState(plant.q.copy(), plant.dq.copy())

            start = time.perf_counter()
            try:
                command = controller.step(arm, measurement, forecast, ref)
            except NUMERICAL_FAILURES as exc:  # the loop went unstable inside the controller
                log.stop(k, f"the controller failed numerically ({type(exc).__name__}: {exc})")
                stopped = True
                break
            elapsed = time.perf_counter() - start

            T_world_ee = true_poses[i] * true_fk(arm.q)
            log.record(k, arm, command, elapsed, T_world_ee, ref_pos[i], ref_rot[i])
            if not log.healthy(k, config.divergence_threshold):
                stopped = True
                break
            report = plant.apply(command, k)
            if plant.torque_level:
                demand = diagnostics.torque_demand
                log.record_torque(
                    k,
                    command.joint_torque if demand is None else demand,
                    report.applied_torque,
                    command.saturated or report.clipped,
                    diagnostics.gravity_change,
                )
            if progress is not None:
                progress(k + 1, n_steps)
        if log.summary is None:
            m = log.n - k0
            kept.append(
                (ticks.position[first : first + m], ticks.rotation[first : first + m], ref_pos[:m])
            )
        if stopped:
            break
    log.finish(diagnostics, plant)
    log.sensing = sensor.report()
    if len(kept) == 1:  # one chunk: views of its samples, as they always were
        log.base_positions, log.base_rotations, log.reference_positions = kept[0]
    elif kept:
        parts = zip(*kept, strict=True)
        log.base_positions, log.base_rotations, log.reference_positions = map(np.concatenate, parts)
    return log
