"""Universal Robots arms through ``ur_rtde`` (the optional extra ``swell[ur]``): ``UrArm``, an
``ArmInterface`` over RTDE, and ``build_ur``, a runtime for a scenario's controller on a UR.

Not tested against a robot here (none is at hand): ``tests/test_runtime_ur.py`` checks
everything around the two RTDE interfaces with fakes of them (the calls, their order and
arguments, the units, the stop, the clock conversion, a closed loop on a fake UR). Try it on
URSim or a real arm at low speed with the emergency stop in reach before relying on it.

What it does:

- *state* (``read``): ``RTDEReceiveInterface.getActualQ`` / ``getActualQd`` (rad, rad/s, in the
  order base, shoulder, elbow, wrist 1-3: the UR models' joint order), stamped by
  ``getTimestamp`` (the controller's time since it started, s; a new value every RTDE cycle,
  2 ms on e-Series, 8 ms on CB3). The receive interface fills its buffer from a thread of its
  own, so the stamp is read before and after the arrays and the read repeated once if they
  differ (the arrays then belong to one cycle). A stamp that has not moved since the last read
  returns the same ``JointState``: the runtime's watchdog sees it age.
- *the clock*: the robot's stamp is put on the runtime's clock by an offset, runtime time minus
  robot time, estimated as the lower envelope of (arrival - stamp) over the reads (the arrival
  with the least transport delay), allowed to rise by ``drift`` s per s so it follows a robot
  clock slower than the host's (and the envelope follows a faster one by itself). The
  conversion's error is the smallest delay seen plus the drift over the time since: below a
  millisecond on a direct Ethernet link.
- *commands* (``send``): ``RTDEControlInterface.speedJ(qd, acceleration, time)`` with the
  controller's joint velocity (rad/s) already limited by the runtime's safety stage,
  ``acceleration`` (rad/s^2, of the leading joint: how fast the arm may change to the commanded
  speed; too low and it lags the controller) and ``time`` = the control period (as ur_rtde's
  own 500 Hz example). The controlled stop (a ``fallback`` command from the safety stage) is
  ``speedStop(deceleration)``, sent once when the stop begins (speedJ resumes after
  ``safety.reset()``). ``speedJ`` answering False (the control script not running, the robot
  not in remote control) raises ``UrError``: the runtime then sends the stop and ends.
- *the watchdog*: ``setWatchdog(min_frequency)`` at ``start``, ``kickWatchdog`` with every
  command. If the host stops sending (a crash, a hung process) for longer than
  1 / ``min_frequency``, the control script stops the arm: without it, the script keeps the
  last speed.
- *the robot's own stops* (``poll``, a ``StopInput``): a protective or emergency stop, or the
  control script no longer running, bring the runtime to its controlled stop too, with the
  reason.

Why speedJ, not servoJ: the controllers command joint velocities; servoJ takes a position
target through a look-ahead filter (0.03-0.2 s) and a gain, a lag of the order of the base
motion's forecast horizon that would undo the forecasting. Torque control (``directTorque``,
recent e-Series firmware) is not used: the torque-level methods stay in simulation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from swell.control.base import Command, Controller
from swell.errors import InvalidArgumentError, ScenarioError, SwellError
from swell.runtime.clock import Clock, MonotonicClock
from swell.runtime.forecasting import OnlineForecaster
from swell.runtime.interfaces import BaseSource, JointState
from swell.runtime.runtime import Runtime
from swell.runtime.safety import SafetyConfig, SafetyStage

INSTALL_HINT = "pip install 'swell[ur]' (ur-rtde >= 1.5)"


class UrError(SwellError, RuntimeError):
    """The UR (or its RTDE connection) refused or failed."""


class UrArm:
    """A UR arm as an ``ArmInterface`` and a ``StopInput`` (module docstring).

    Args:
        control: an ``rtde_control.RTDEControlInterface`` (or anything with its methods).
        receive: an ``rtde_receive.RTDEReceiveInterface``.
        joint_names: the arm's joints, in RTDE order (the robot model's).
        period: the control period (s): speedJ's ``time``.
        clock: the runtime's clock (stamps are converted onto it).
        acceleration: rad/s^2, speedJ's acceleration.
        deceleration: rad/s^2, speedStop's deceleration (the controlled stop).
        watchdog_hz: the RTDE watchdog's minimum frequency (None: no watchdog).
        drift: s/s, how fast the clock offset may rise (module docstring).
    """

    torque_level = False

    def __init__(
        self,
        control,
        receive,
        joint_names: tuple[str, ...],
        period: float,
        clock: Clock | None = None,
        acceleration: float = 4.0,
        deceleration: float = 4.0,
        watchdog_hz: float | None = 10.0,
        drift: float = 1e-4,
    ) -> None:
        for name, value in (("period", period), ("acceleration", acceleration),
                            ("deceleration", deceleration)):  # fmt: skip
            if not (value > 0 and math.isfinite(value)):
                raise InvalidArgumentError(f"{name} must be > 0, got {value}", name)
        if watchdog_hz is not None and not watchdog_hz > 0:
            raise InvalidArgumentError(f"watchdog_hz must be > 0, got {watchdog_hz}", "watchdog_hz")
        self.control, self.receive = control, receive
        self.joint_names = tuple(joint_names)
        self.period = float(period)
        self.clock = clock or MonotonicClock()
        self.acceleration, self.deceleration = float(acceleration), float(deceleration)
        self.watchdog_hz = watchdog_hz
        self.drift = float(drift)
        self.offset: float | None = None  # runtime clock minus robot clock (s)
        self._offset_at = 0.0
        self._last: JointState | None = None
        self._robot_stamp: float | None = None
        self._stopping = False
        self.sent = {"speedJ": 0, "speedStop": 0}

    @classmethod
    def connect(cls, host: str, joint_names, period: float, frequency: float = -1.0, **options):
        """Open both RTDE interfaces to ``host`` (``frequency``: RTDE's, -1 = the robot's
        maximum) and return the arm. Raises ``UrError`` if ``ur_rtde`` is missing or the
        connection fails."""
        try:
            import rtde_control
            import rtde_receive
        except ImportError as exc:
            raise UrError(f"the UR interface needs ur_rtde: {INSTALL_HINT} ({exc})") from exc
        try:
            receive = rtde_receive.RTDEReceiveInterface(host, frequency)
            control = rtde_control.RTDEControlInterface(host, frequency)
        except RuntimeError as exc:
            raise UrError(f"could not connect to the UR at {host!r}: {exc}") from exc
        return cls(control, receive, joint_names, period, **options)

    def start(self, t0: float) -> None:
        """Before the first tick: arm the RTDE watchdog."""
        if self.watchdog_hz is not None and not self.control.setWatchdog(self.watchdog_hz):
            raise UrError(f"the UR refused setWatchdog({self.watchdog_hz})")

    # ------------------------------------------------------------------ state
    def read(self) -> JointState | None:
        receive = self.receive
        for _ in range(2):
            before = float(receive.getTimestamp())
            q = np.array(receive.getActualQ(), dtype=float)
            dq = np.array(receive.getActualQd(), dtype=float)
            after = float(receive.getTimestamp())
            if after == before:
                break  # else a cycle ended while reading: once more (twice: the arrays are of
                # a cycle between the two stamps, stamped with the later, 1 cycle fresh at most)
        if self._last is not None and after == self._robot_stamp:
            return self._last
        arrival = self.clock.now()
        msg = JointState(self.to_runtime(after, arrival), self.joint_names, q, dq, None, arrival)
        self._robot_stamp, self._last = after, msg
        return msg

    def to_runtime(self, robot_stamp: float, arrival: float) -> float:
        """``robot_stamp`` (robot clock) on the runtime's clock, updating the offset with a
        message that arrived at ``arrival`` (module docstring)."""
        seen = arrival - robot_stamp
        if self.offset is None:
            self.offset = seen
        else:
            risen = self.offset + self.drift * max(arrival - self._offset_at, 0.0)
            self.offset = min(risen, seen)
        self._offset_at = arrival
        return robot_stamp + self.offset

    # ------------------------------------------------------------------ commands
    def send(self, command: Command) -> None:
        control = self.control
        if command.fallback:
            if not self._stopping:
                control.speedStop(self.deceleration)
                self.sent["speedStop"] += 1
                self._stopping = True
        else:
            qd = [float(v) for v in command.joint_velocity]
            if not control.speedJ(qd, self.acceleration, self.period):
                raise UrError(
                    "the UR refused speedJ (is the control script running and the robot in "
                    "remote control?)"
                )
            self.sent["speedJ"] += 1
            self._stopping = False
        if self.watchdog_hz is not None:
            control.kickWatchdog()

    def poll(self) -> str | None:
        """The robot's own stop, as a ``StopInput`` (None: none)."""
        if self.receive.isEmergencyStopped():
            return "the UR is emergency-stopped"
        if self.receive.isProtectiveStopped():
            return "the UR is protective-stopped"
        if not self.control.isProgramRunning():
            return "the UR control script is not running"
        return None

    def close(self) -> None:
        """Stop the arm, end the control script, close both connections."""
        try:
            self.control.speedStop(self.deceleration)
            self.control.stopScript()
        finally:
            self.control.disconnect()
            self.receive.disconnect()


@dataclass
class UrRig:
    """A scenario's controller on a UR: ``runtime`` wires it; ``close`` the arm after."""

    scenario: object
    method: object
    robot: object
    controller: Controller
    arm: UrArm
    base: BaseSource
    reference: object
    forecaster: OnlineForecaster | None
    clock: Clock

    def runtime(self, safety: SafetyConfig | None = None, **options) -> Runtime:
        """The runtime (``options``: ``Runtime``'s), its stop inputs the arm's own stops and any
        given (``stop_inputs``: a stop topic's ``StopFlag``), the scenario's warm-up filling the
        forecaster with the arm held."""
        stage = SafetyStage(self.robot, self.scenario.dt, False, safety)
        options.setdefault("warmup", self.scenario.warmup if self.forecaster else 0.0)
        stop_inputs = (self.arm, *options.pop("stop_inputs", ()))
        return Runtime(
            self.controller, self.arm, self.base, self.reference, stage, self.forecaster,
            self.clock, stop_inputs=stop_inputs, **options,
        )  # fmt: skip

    def close(self) -> None:
        self.arm.close()


def build_ur(
    scenario,
    host: str,
    base: BaseSource,
    method: str | None = None,
    rate: float | None = None,
    clock: Clock | None = None,
    rtde: tuple | None = None,
    **arm_options,
) -> UrRig:
    """``scenario``'s ``method`` (``swell.runtime.scenario_method.choose_method``) on the UR at
    ``host``, at ``rate`` Hz (default: the scenario's), the base motion from ``base`` (a pose
    stream or the estimator; a UR knows nothing of its base). The reference is the scenario's,
    in the world frame, from the run's start. ``rtde``: (control, receive) interfaces to use instead
    of connecting (tests, URSim wrappers); ``arm_options`` go to ``UrArm``.

    Raises ``ScenarioError`` if the scenario's robot is not a 6-joint UR model, the method
    works at torque level, or the forecast is the simulator's perfect one."""
    from swell.runtime.scenario_method import runtime_scenario
    from swell.runtime.sim import SampledReference
    from swell.sim.controllers import make_controller
    from swell.sim.loop import sample_reference
    from swell.sim.study import ScenarioRunner

    scenario, spec = runtime_scenario(scenario, method, rate)
    runner = ScenarioRunner(scenario)
    robot = runner.robot
    if not (robot.name.startswith("ur") and robot.nv == 6):
        raise ScenarioError(
            f"scenario {scenario.name!r} runs robot {robot.name!r}: a UR needs a UR model "
            '(robot = "ur3")',
            "robot",
        )
    if spec.torque_level:
        raise ScenarioError(
            f"method {spec.name!r} commands torques: the UR interface sends joint velocities "
            "(speedJ) only",
            "methods",
        )
    controller = make_controller(robot, scenario, spec)
    horizon, dt = int(controller.horizon), scenario.dt
    forecaster = None
    if horizon > 0:
        if scenario.forecast_model == "perfect":
            raise ScenarioError(
                f"scenario {scenario.name!r} forecasts the base perfectly (the simulator's "
                "future): a real run needs a forecast model ([forecast] model)",
                "forecast.model",
            )
        forecaster = OnlineForecaster(runner.forecaster(), dt)
    clock = clock or MonotonicClock()
    n_ref = int(round(scenario.duration / dt)) + horizon + 2
    reference = SampledReference(*sample_reference(runner.reference, n_ref, dt), dt)
    names = tuple(robot.joint_names)
    if rtde is None:
        arm = UrArm.connect(host, names, dt, clock=clock, **arm_options)
    else:
        arm = UrArm(rtde[0], rtde[1], names, dt, clock=clock, **arm_options)
    return UrRig(scenario, spec, robot, controller, arm, base, reference, forecaster, clock)
