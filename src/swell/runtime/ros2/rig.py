"""A scenario's controller against a robot over ROS 2 (``swell serve SCENARIO --ros2``).

``build_ros2`` builds what ``swell.runtime.sim.build_sim`` builds for the simulator, less the
simulated world: the scenario's controller for one method, its reference sampled on the grid,
its online forecaster; and connects the arm (``Ros2Arm``) and the base (``Ros2BaseSource``)
over DDS.

Warm-up. Offline, the forecaster is fed the scenario's ``warmup`` of measured base poses
before control starts (n_w = warmup / dt samples). Live, ``Ros2Rig.warm_up`` feeds it the
samples of the first n_w pose messages that arrive, then waits for one more pose message and a
joint state before the run starts: the run's first tick then computes on fresh data, with the
forecaster fed what the offline loop feeds it (with an IMU, the estimator's samples, from its
start a few messages in). (Against swell's simulator node, which publishes the
warm-up and then waits for the first command, this puts the two processes in step:
``swell.runtime.ros2.simnode``.)

Compiling first. The forecaster's first fit and forecast and the controller's first step
compile or cache code (numba, the QP's setup) and hold the interpreter for up to seconds on a
loaded machine. During the warm-up the DDS listener could not run meanwhile and the reader's
history (keep-last, a few samples) would overflow: warm-up samples lost, gaps in the
forecaster's window; after it, the first tick would start on data that long old. So before it
subscribes, ``build_ros2`` runs a copy of the forecaster on the scenario's own base motion and
one controller step at the scenario's start, then resets the controller (``_compile``), as the
runtime's priming does off the clock.

A scenario whose forecast is ``perfect`` (the true future base motion) cannot run live.
"""

from __future__ import annotations

import copy
import logging
import math
import time
from dataclasses import dataclass

import numpy as np

from swell.control.base import Controller
from swell.errors import ScenarioError
from swell.runtime.forecasting import OnlineForecaster
from swell.runtime.ros2.adapters import Ros2Arm, Ros2BaseSource
from swell.runtime.ros2.config import Ros2Config
from swell.runtime.ros2.transport import DdsNode, NoDataError
from swell.runtime.runtime import Runtime
from swell.runtime.safety import SafetyConfig, SafetyStage
from swell.runtime.scenario_method import runtime_scenario
from swell.runtime.sim import SampledReference
from swell.sim.scenario import MethodSpec, Scenario

logger = logging.getLogger(__name__)


class CatchUpForecaster(OnlineForecaster):
    """An ``OnlineForecaster`` that is fed, before each sample, the samples the base source
    received since the last one it was fed (``Ros2BaseSource.since``).

    Why. The runtime feeds its forecaster the newest base sample once per tick. A sample that
    arrives late for its tick is then never fed (the next tick's newest is the one after), and
    the forecaster, which assumes one sample per period, sees its window shifted by a gap. Over
    a network that happens; fed every sample, the forecaster's data is what was measured."""

    def __init__(self, forecaster, period: float, base: Ros2BaseSource | None = None) -> None:
        super().__init__(forecaster, period)
        self.base = base
        self.caught_up = 0  # samples fed that were not a tick's newest

    def __deepcopy__(self, memo) -> CatchUpForecaster:
        """A copy of the forecaster that reads the same base source (not a copy of it)."""
        base, self.base = self.base, None
        try:
            twin = copy.copy(self)
            twin.__dict__ = copy.deepcopy(self.__dict__, memo)
        finally:
            self.base = base
        twin.base = base
        return twin

    def observe(self, sample) -> None:
        """Feed every sample received since the last one fed, then ``sample``, each as it is
        (not interpolated onto ``OnlineForecaster``'s grid: ROS 2 stamps come through a clock
        conversion and jitter about the grid, and on the grid the two-process loop of
        ``tests/test_runtime_ros2.py`` tracked 0.55-0.96 mm against the offline run's 0.0988 mm;
        fed per sample it is the offline run)."""
        if self.base is not None:
            for missed in self.base.since(self.last_stamp):
                if self.last_stamp < missed.stamp < sample.stamp:
                    self._feed_sample(missed)
                    self.caught_up += 1
        self._feed_sample(sample)

    def _feed_sample(self, sample) -> None:
        if sample.stamp > self.last_stamp:
            T = sample.measurement.T_world_base
            self.forecaster.update(T.translation, sample.attitude())
            self.last_stamp = sample.stamp
            self.fed += 1


@dataclass
class Ros2Rig:
    """Everything a ROS 2 run needs; ``warm_up``, then ``runtime``."""

    scenario: Scenario
    method: MethodSpec
    controller: Controller
    arm: Ros2Arm
    base: Ros2BaseSource
    reference: SampledReference
    forecaster: CatchUpForecaster | None
    clock: object
    robot: object
    warmup_steps: int

    def warm_up(self, timeout: float = 30.0) -> int:
        """Feed the forecaster the base samples of the first ``warmup_steps`` pose messages, in
        order, then wait for one more pose message and a joint state (module docstring); the
        samples fed (fewer than the messages if some were refused, or, with an IMU, while the
        estimator starts). ``NoDataError`` if no pose message comes for ``timeout`` s."""
        n, fed, last, heard = self.warmup_steps, 0, -math.inf, 0
        poses = self.base.poses
        deadline = time.monotonic() + timeout
        while True:
            newest = self.base.read()
            fresh = (
                []
                if newest is None
                else self.base.since(last) or ([newest] if newest.stamp > last else [])
            )
            for sample in fresh:
                if fed < n and self.forecaster is not None:
                    self.forecaster.observe(sample)
                if fed < n:
                    last, fed = sample.stamp, fed + 1
            if poses.received > heard:
                heard, deadline = poses.received, time.monotonic() + timeout
            if heard > n and self.arm.read() is not None:
                return fed
            if time.monotonic() > deadline:
                raise NoDataError(
                    f"warm-up: no pose message within {timeout:g} s after {heard} of the "
                    f"{n + 1} the warm-up needs (base topic {poses.topic}, joint topic "
                    f"{self.arm.states.topic}; is the robot publishing, on this DDS domain?)"
                )
            time.sleep(2e-4)

    def runtime(self, safety: SafetyConfig | None = None) -> Runtime:
        """The runtime on this rig, with ``safety`` (default: ``SafetyConfig``'s bounds, raised
        to 5 periods where that is longer)."""
        dt = self.scenario.dt
        if safety is None:
            safety = SafetyConfig(max(SafetyConfig.stale_base, 5 * dt),
                                  max(SafetyConfig.stale_arm, 5 * dt))  # fmt: skip
        stage = SafetyStage(self.robot, dt, self.arm.torque_level, safety)
        return Runtime(
            self.controller, self.arm, self.base, self.reference, stage, self.forecaster,
            self.clock,
        )  # fmt: skip


def build_ros2(
    scenario: Scenario,
    node: DdsNode,
    config: Ros2Config,
    clock,
    method: str | None = None,
    rate: float | None = None,
    seconds: float | None = None,
    timeout: float = 30.0,
) -> Ros2Rig:
    """The rig of ``scenario``'s ``method`` (``choose_method``) at ``rate`` Hz (default: the
    scenario's) for ``seconds`` of run time (the reference's span; default: its duration),
    its arm and base on ``node`` as ``config`` says; waits up to ``timeout`` s for the robot's
    topics to appear (``Ros2Arm.connect``)."""
    from swell.sim.controllers import make_controller
    from swell.sim.loop import sample_reference
    from swell.sim.study import ScenarioRunner

    scenario, spec = runtime_scenario(scenario, method, rate, seconds)
    runner = ScenarioRunner(scenario)
    robot = runner.robot
    controller = make_controller(robot, scenario, spec)
    loop = runner.loop_config(spec, scenario.duration)
    dt, horizon = loop.dt, int(controller.horizon)
    forecaster = None
    if horizon > 0:
        if scenario.forecast_model == "perfect":
            raise ScenarioError(
                f"{scenario.name!r} forecasts the base perfectly (the true future motion), "
                "which a live run does not know: choose an online forecast model",
                "forecast.model",
            )
        forecaster = CatchUpForecaster(runner.forecaster(), dt)
    ref = sample_reference(runner.reference, loop.steps + 1 + horizon + 1, dt)
    reference = SampledReference(*ref, dt)
    _compile(controller, forecaster, reference, runner, int(loop.warmup_steps), dt)
    base = Ros2BaseSource.connect(node, config)
    if forecaster is not None:
        forecaster.base = base
    arm = Ros2Arm.connect(node, config, robot.joint_names, spec.torque_level, timeout,
                          base.readers)  # fmt: skip
    return Ros2Rig(
        scenario, spec, controller, arm, base, reference, forecaster, clock,
        robot, int(loop.warmup_steps),
    )  # fmt: skip


def _compile(controller, forecaster, reference, runner, samples: int, dt: float) -> None:
    """Run a copy of ``forecaster`` on ``samples`` + 1 poses of the scenario's base motion and
    forecast once, and step ``controller`` once at the scenario's start (then reset it), so
    their code is compiled before any DDS sample arrives (module docstring)."""
    from swell.control.acceleration import BaseMotionMeasurement
    from swell.control.base import ArmState
    from swell.runtime.interfaces import BaseSample
    from swell.sim.loop import initial_configuration

    base, robot, horizon = runner.base, runner.robot, int(controller.horizon)
    try:
        sample, forecast = None, None
        spare = copy.deepcopy(forecaster)
        for i in range(max(samples, 1) + 1):
            pose = base.pose(base.t[0] + i * dt)
            sample = BaseSample(i * dt, BaseMotionMeasurement(pose, np.zeros(6), np.zeros(6)))
            if spare is not None:
                spare.observe(sample)
        if spare is not None:
            forecast = spare.forecast(sample, sample.stamp, horizon)
        T_world_base = sample.measurement.T_world_base
        ref = reference.reference(0.0, horizon, dt)
        q = initial_configuration(robot, T_world_base, ref.positions[0], ref.rotations[0])
        zero = np.zeros(robot.nv)
        controller.step(ArmState(q, zero), sample.measurement, forecast, ref)
    except Exception as exc:  # noqa: BLE001 - only a warm-up of the code: the run's own
        # calls raise again if something is wrong, and the safety stage stops the arm
        logger.debug("compiling the controller and forecaster raised %s: %s",
                     type(exc).__name__, exc)  # fmt: skip
    controller.reset()
