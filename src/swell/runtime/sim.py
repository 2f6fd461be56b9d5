"""A simulated arm and base for the runtime, built from a scenario: ``swell serve --sim``.

What is simulated is what ``swell.sim.loop.run_closed_loop`` simulates, built the same way (the
scenario's plant, kinematic or torque-level; its base motion and sensing, pose or IMU + fixes
through the estimator; its reference and forecaster; the same start), at the runtime's rate.

How simulated time follows wall time. Simulated time advances on the runtime's deadline grid:
the runtime's first deadline is t0 (``start``; the first read, if
``start`` was not called), and at every read the world is advanced to tick
k = floor((now - t0) / period), the plant stepped one period per grid tick with the last command
sent (a real arm keeps executing its last command). So as long as no tick overruns, tick k of
the runtime sees exactly the state tick k of the offline loop sees, whatever the jitter: the
run is the offline run, in real time. A tick that overruns makes the runtime skip grid points;
the simulated arm then runs through them on the held command, as a real arm would, and the run
departs from the offline one (``tests/test_runtime.py`` measures by how much). Stamps are grid
times: the arm's state at tick k is stamped t0 + k period, the base measurement t0 + (k - d)
period when the sensing is d periods late.

Base sensing. With pose sensing (``[sensor] kind = "pose"``) the base source is the scenario's
sensor sampled once per grid tick (``SimBase``). With ``kind = "imu_fixes"`` and the estimator
(a method's ``sensing = "estimated"``) it is the live estimator (``SimEstimatedBase``, an
``EstimatedBaseSource``): the simulator's IMU samples and pose fixes, at their own rates and
latencies, are pushed into the source as they arrive (the streams of the offline loop, faults
included), fused there by ``swell.estimate.ImuFusion``, and the estimate read at each tick, so
the runtime runs the estimator as a real installation would. Raw ``imu_fixes`` sensing (no
estimator) is the offline sensing sampled per tick, as pose sensing.

Before the run, off the clock, the warm-up (the scenario's ``warmup``) feeds the forecaster
the measured base, as the offline loop does. The simulation covers ``seconds`` of run time;
past its end the world stops advancing, its data goes stale, and the watchdog stops the arm.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from swell.control.acceleration import AccelerationReference
from swell.control.base import Command, Controller, StaticForecast
from swell.errors import InvalidArgumentError
from swell.estimate import ImuFusion
from swell.runtime.estimated_source import EstimatedBaseSource
from swell.runtime.forecasting import OnlineForecaster
from swell.runtime.interfaces import BaseSample, JointState
from swell.runtime.runtime import Runtime
from swell.runtime.safety import SafetyConfig, SafetyStage
from swell.runtime.scenario_method import runtime_scenario
from swell.sim.controllers import make_controller
from swell.sim.loop import _rows, initial_configuration, sample_reference, sample_ticks
from swell.sim.plant import PlantSetup
from swell.sim.scenario import MethodSpec, Scenario
from swell.sim.sensing import EstimatedSensing, build_sensing, fusion_config

_EPS = 1e-6  # of a period: a read at a deadline (to rounding) is on that tick
_EPS_S = 1e-9  # s, tolerance of time comparisons on the sensor streams


def _read_only_arrays(root, depth: int = 4) -> list[np.ndarray]:
    """The read-only numpy arrays reachable from ``root`` through the attributes (``__dict__``
    and slots), lists, tuples and dicts of swell's own objects, ``depth`` levels down."""
    found, seen, level = [], set(), [root]
    for _ in range(depth + 1):
        below = []
        for obj in level:
            if id(obj) in seen:
                continue
            seen.add(id(obj))
            if isinstance(obj, np.ndarray):
                if not obj.flags.writeable:
                    found.append(obj)
            elif isinstance(obj, list | tuple):
                below.extend(obj)
            elif isinstance(obj, dict):
                below.extend(obj.values())
            elif type(obj).__module__.startswith("swell."):
                below.extend(vars(obj).values() if hasattr(obj, "__dict__") else ())
                for name in getattr(type(obj), "__slots__", ()):
                    if hasattr(obj, name):
                        below.append(getattr(obj, name))
        level = below
    return found


class SimWorld:
    """The simulated arm and base on the runtime's grid (module docstring)."""

    def __init__(self, clock, dt, plant, sensing, first, steps, true_poses, robot, ref_pos):
        self.clock = clock
        self.dt = float(dt)
        self.plant = plant
        self.sensing = sensing
        self.first = int(first)
        self.steps = int(steps)
        self.true_poses = true_poses
        self.robot = robot
        self.ref_pos = ref_pos
        self.t0: float | None = None
        self.k = 0
        torque = np.zeros(robot.nv) if plant.torque_level else None
        self.command = Command(joint_velocity=np.zeros(robot.nv), joint_torque=torque)
        self.applied_torque: np.ndarray | None = None
        self.errors = np.full(self.steps + 1, np.nan)  # |position error| (m) at each grid tick
        self.ticks_held = 0  # grid ticks the arm ran through on a held command (skipped ones)
        self._sent_since_sync = False
        self._record()

    def prime(self) -> None:
        """Step a copy of the plant over tick 0 with the world's first command (discarded):
        the plant's compiled kernels are loaded, or compiled, now and not at the run's first
        tick, where they would stall the simulated world on the runtime's clock. The copy
        shares the plant's read-only arrays (its base motion: nothing writes them), so that its
        kernels see the argument types the plant's own do (numba compiles a version for each)."""
        shared = {id(a): a for a in _read_only_arrays(self.plant)}
        copy.deepcopy(self.plant, shared).apply(self.command, 0)

    def start(self, t0: float) -> None:
        """Put tick 0 at clock time ``t0`` (the runtime's first deadline)."""
        if self.k != 0:
            raise InvalidArgumentError("the simulated world has already run: build a new rig")
        self.t0 = float(t0)

    def sync(self) -> int:
        """Advance the world to the clock's grid tick (at most ``steps``); that tick."""
        now = self.clock.now()
        if self.t0 is None:
            self.t0 = now
        target = min(math.floor((now - self.t0) / self.dt + _EPS), self.steps)
        while self.k < target:
            if not self._sent_since_sync:
                self.ticks_held += 1
            self._sent_since_sync = False
            report = self.plant.apply(self.command, self.k)
            self.applied_torque = report.applied_torque
            self.k += 1
            self._record()
        return self.k

    def _record(self) -> None:
        """The true end-effector position error at the current tick (as the offline log)."""
        k = self.k
        T_world_ee = self.true_poses[self.first + k] * self.robot.fk(self.plant.q)
        self.errors[k] = np.linalg.norm(self.ref_pos[k] - T_world_ee.translation)

    def send(self, command: Command) -> None:
        self.command = command
        self._sent_since_sync = True

    def stamp(self, k: int) -> float:
        return self.t0 + k * self.dt

    def mean_error(self, skip: float = 0.0) -> float:
        """Mean end-effector position error (m) over the grid ticks reached, after ``skip`` s."""
        start = int(round(skip / self.dt))
        errors = self.errors[start : self.k + 1]
        return float(np.nanmean(errors)) if errors.size else math.nan


class SimArm:
    """The simulated arm as an ``ArmInterface``."""

    def __init__(self, world: SimWorld) -> None:
        self.world = world
        self.joint_names = tuple(world.robot.joint_names)
        self.torque_level = bool(world.plant.torque_level)

    def start(self, t0: float) -> None:
        self.world.start(t0)

    def read(self) -> JointState:
        world = self.world
        k = world.sync()
        plant = world.plant
        effort = None if world.applied_torque is None else world.applied_torque.copy()
        q = world.robot.joint_positions(plant.q)  # joint positions (nv), as on the wire
        q = q.copy() if q is plant.q else q
        return JointState(world.stamp(k), self.joint_names, q, plant.dq.copy(), effort)

    def send(self, command: Command) -> None:
        self.world.send(command)


class SimBase:
    """The scenario's base sensing as a ``BaseSource``: one measurement per grid tick."""

    def __init__(self, world: SimWorld) -> None:
        self.world = world
        self.latency_steps = int(world.sensing.latency_steps)
        self._last: tuple[int, BaseSample] | None = None

    def start(self, t0: float) -> None:
        """Tick 0 at ``t0``; a sample read before (stamped on the old time base) is dropped."""
        self.world.start(t0)
        self._last = None

    def read(self) -> BaseSample:
        world = self.world
        k = world.sync()
        if self._last is not None and self._last[0] == k:
            return self._last[1]  # the sensing is asked once per tick, in order
        tick = world.first + k
        measurement = world.sensing.measure(tick)
        sample = BaseSample(
            world.stamp(k - self.latency_steps),
            measurement,
            np.array(world.sensing.quaternion(tick), dtype=float),
        )
        self._last = (k, sample)
        return sample


class SimEstimatedBase:
    """The simulator's IMU and fix streams pushed into a live ``EstimatedBaseSource`` as they
    arrive on the grid (module docstring): at grid tick k (absolute time t_k), every IMU sample
    arrived by t_k and stamped by t_k - d dt, and every fix arrived by t_k; the estimate is read
    at t_k - d dt, d = ``latency_steps``, as the offline loop's sensing reads it.

    The estimator runs on the simulation's time base (the sensors' clock); ``clock_offset``
    maps it onto the runtime's grid (tick k at t0 + k dt).
    """

    def __init__(self, world: SimWorld, sensing: EstimatedSensing, times: np.ndarray) -> None:
        config = sensing.config
        self.world = world
        self.times = np.asarray(times, dtype=float)
        self.latency_steps = int(sensing.latency_steps)
        self.imu, self.fixes = sensing.imu, sensing.fixes
        self.imu_latency = config.latency + config.imu.latency
        self.source = EstimatedBaseSource(
            ImuFusion(fusion_config(config)), sensing.imu_guard, sensing.fix_guard
        )
        self._next_imu = self._next_fix = 0

    def start(self, t0: float) -> None:
        self.world.start(t0)

    def deliver(self, tick: int) -> float:
        """Push what has arrived by tick ``tick`` (absolute index); the sensor time the
        measurement describes."""
        now = self.times[tick]
        t_est = self.times[max(tick - self.latency_steps, 0)]
        imu, fixes, source = self.imu, self.fixes, self.source
        i, j = self._next_imu, self._next_fix
        while (
            i < len(imu.stamp)
            and imu.arrival[i] <= now + _EPS_S
            and (imu.arrival[i] - self.imu_latency <= t_est + _EPS_S)
        ):
            while j < len(fixes.stamp) and fixes.arrival[j] <= imu.arrival[i] + _EPS_S:
                source.add_fix(fixes.stamp[j], fixes.position[j], fixes.quaternion[j],
                               fixes.arrival[j])  # fmt: skip
                j += 1
            source.add_imu(imu.stamp[i], imu.angular_velocity[i], imu.specific_force[i],
                           imu.arrival[i])  # fmt: skip
            i += 1
        while j < len(fixes.stamp) and fixes.arrival[j] <= now + _EPS_S:
            source.add_fix(fixes.stamp[j], fixes.position[j], fixes.quaternion[j],
                           fixes.arrival[j])  # fmt: skip
            j += 1
        self._next_imu, self._next_fix = i, j
        return t_est

    def measure(self, tick: int) -> BaseSample | None:
        """The estimate at absolute tick ``tick`` (on the simulation's time base)."""
        return self.source.read_at(self.deliver(tick))

    def read(self) -> BaseSample | None:
        world = self.world
        k = world.sync()
        # tick first + k of the simulation is at t0 + k dt on the runtime's clock
        self.source.clock_offset = world.t0 - self.times[world.first]
        return self.measure(world.first + k)


class SampledReference:
    """The scenario's reference sampled on the grid (a ``ReferenceSource``)."""

    def __init__(self, positions, rotations, twists, accelerations, dt: float) -> None:
        self.positions, self.rotations = positions, rotations
        self.twists, self.accelerations = twists, accelerations
        self.dt = float(dt)

    def reference(self, tau: float, horizon: int, period: float) -> AccelerationReference:
        last = len(self.positions) - horizon - 1
        k = min(max(int(round(tau / self.dt)), 0), last)
        w = slice(k, k + horizon + 1)
        return AccelerationReference(
            self.positions[w], self.rotations[w], self.twists[k], self.accelerations[k]
        )


class PerfectSimForecast:
    """The true future base poses at the grid ticks after the current one (a ``Forecaster``)."""

    def __init__(self, world: SimWorld, positions: np.ndarray, rotations: np.ndarray) -> None:
        self.world = world
        self.positions, self.rotations = positions, rotations

    def __deepcopy__(self, memo) -> PerfectSimForecast:
        return self  # stateless: the runtime's priming copy may be itself

    def forecast(self, sample: BaseSample, now: float, horizon: int) -> StaticForecast:
        k = self.world.k
        w = slice(k + 1, k + 1 + horizon)
        return StaticForecast(self.positions[w], self.rotations[w])


@dataclass
class SimRig:
    """Everything a simulated run needs; ``runtime`` wires it."""

    scenario: Scenario
    method: MethodSpec
    controller: Controller
    world: SimWorld
    arm: SimArm
    base: SimBase | SimEstimatedBase
    reference: SampledReference
    forecaster: object | None
    clock: object

    def runtime(self, safety: SafetyConfig | None = None) -> Runtime:
        """The runtime on this rig, with ``safety`` (default bounds: ``SafetyConfig``, raised
        to 5 periods plus the sensing's latency where that is longer)."""
        dt = self.scenario.dt
        if safety is None:
            base_bound = max(SafetyConfig.stale_base, (5 + self.base.latency_steps) * dt)
            safety = SafetyConfig(base_bound, max(SafetyConfig.stale_arm, 5 * dt))
        stage = SafetyStage(self.world.robot, dt, self.arm.torque_level, safety)
        return Runtime(
            self.controller, self.arm, self.base, self.reference, stage, self.forecaster,
            self.clock,
        )  # fmt: skip


def build_sim(
    scenario: Scenario,
    clock,
    method: str | None = None,
    rate: float | None = None,
    seconds: float | None = None,
) -> SimRig:
    """The simulated rig of ``scenario``'s ``method`` (``choose_method``) at ``rate`` Hz
    (default: the scenario's) for ``seconds`` of run time (default: its duration), on
    ``clock`` (the runtime's)."""
    from swell.sim.study import ScenarioRunner

    scenario, spec = runtime_scenario(scenario, method, rate, seconds)
    runner = ScenarioRunner(scenario)
    robot = runner.robot
    controller = make_controller(robot, scenario, spec)
    config = runner.loop_config(spec, scenario.duration)
    dt, horizon = config.dt, int(controller.horizon)
    n_warm, n_steps = config.warmup_steps, config.steps + 1
    total = n_warm + n_steps + horizon + 1
    t_start = runner.base.t[0] + config.warmup
    times = t_start + (np.arange(total) - n_warm) * dt
    ticks = sample_ticks(runner.base, times)
    ref = sample_reference(runner.reference, n_steps + horizon + 1, dt)
    q0 = runner.initial_configuration(config)
    if q0 is None:
        T_world_base0 = pin.SE3(ticks.rotation[n_warm], ticks.position[n_warm])
        q0 = initial_configuration(robot, T_world_base0, ref[0][0], ref[1][0])
    plant = config.plant.build(PlantSetup(robot, dt, q0, runner.base, t_start, n_steps))
    truth = plant.base_truth(ticks, n_warm)
    # the sensing over the offline loop's span (its streams' lengths decide their noise draws)
    span = n_warm + config.steps + horizon + 1
    sensing = build_sensing(config.sensor, _rows(truth, 0, span), runner.base, times[:span], dt,
                            n_warm)  # fmt: skip
    true_poses = [pin.SE3(R, p) for R, p in zip(ticks.rotation, ticks.position, strict=True)]
    world = SimWorld(clock, dt, plant, sensing, n_warm, n_steps - 1, true_poses, robot, ref[0])
    world.prime()
    forecaster = None
    if horizon > 0 and scenario.forecast_model == "perfect":
        forecaster = PerfectSimForecast(world, ticks.position[n_warm:], ticks.rotation[n_warm:])
    elif horizon > 0:
        forecaster = OnlineForecaster(runner.forecaster(), dt)
    live = isinstance(sensing, EstimatedSensing)
    base = SimEstimatedBase(world, sensing, times) if live else SimBase(world)
    for k in range(n_warm):  # the warm-up, off the clock (an estimator runs through it too)
        if live:
            sample = base.measure(k)
            if sample is None:  # the estimator has not started: the first fix held
                position, quaternion = sensing.fixes.position[0], sensing.fixes.quaternion[0]
            else:
                position = sample.measurement.T_world_base.translation
                quaternion = sample.attitude()
        else:
            position = sensing.measure(k).T_world_base.translation
            quaternion = sensing.quaternion(k)
        if isinstance(forecaster, OnlineForecaster):
            forecaster.forecaster.update(position, quaternion)
    return SimRig(
        scenario, spec, controller, world, SimArm(world), base, SampledReference(*ref, dt),
        forecaster, clock,
    )  # fmt: skip
