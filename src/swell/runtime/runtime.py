"""The runtime: one controller at a fixed rate against a clock, its output through the safety
stage.

A tick (deadline k, run time tau = k period):

1. *base*: read the newest base sample; the safety stage accepts or refuses it;
2. *arm*: read the newest joint state, accepted or refused likewise;
3. *safety*: a pending stop request (``request_stop``, the stop signal) and the stop inputs
   (``StopInput.poll``) are applied; the watchdog measures the data's ages (recorded) and stops
   on stale data;
4. *forecaster* (predictive controllers): the base forecast over the horizon from the newest
   base sample (``swell.runtime.forecasting``);
5. *controller*: ``step`` on the arm state, the base measurement, the forecast and the
   reference at tau; an exception (any: a controller that fails must stop the arm, not crash the
   loop with the arm moving) is recorded with its type and message by the safety stage, which
   stops the arm; the forecaster likewise;
6. *safety*: the command within the limits, or the controlled stop
   (``swell.runtime.safety``);
7. *send*: send it to the arm; the input-to-command latency is the send time less the arrival
   of the newest input the command was computed from;
8. *gc*: every ``gc_interval`` seconds of ticks, a collection of Python's young generations
   (below);
9. sleep until the next deadline (``swell.runtime.clock.DeadlineGrid``: absolute deadlines,
   overruns counted, the grid kept).

Steps 4-5 are skipped while stopped or before both base and arm data have arrived (the arm is
then sent the controlled stop's command: zero velocity, or gravity compensation).

Warm-up. With ``warmup`` > 0 the first ``warmup`` seconds of ticks feed the forecaster the base
samples (``observe``) and hold the arm (the controlled stop's command, status "warm-up", not a
latched stop): a forecaster needs a window of base motion before its forecasts mean anything.
Run time tau (the reference's) starts at 0 when the warm-up ends.

Starting. Off the clock, one forecast and controller step on the first data primes the code
paths (``_prime``). Before the first tick, a base source or arm interface with a
``start(t0)`` method is told the first deadline (the simulated parts keep their time on the
grid; a real interface may clear its buffers).

Garbage collection. Python's cyclic collector runs when allocations pass a threshold, at any
point of a tick, and a collection of the older generations walks every tracked object: a few
milliseconds with numpy, SciPy and Pinocchio loaded, a skipped tick at 500 Hz. With
``gc_control`` (the default) ``run`` collects everything once, moves the survivors (the
libraries, the model, the rig) to the permanent generation (``gc.freeze``), disables the
automatic collector, and collects the two young generations at a tick's end every
``gc_interval`` s (their cost is the ``gc`` part); the state of the collector is restored at
the end. Garbage in reference cycles that survives into the oldest generation during the run
is collected only after it; the loop's own objects are freed by reference counting.

Stop inputs. Besides ``request_stop`` (from code), the stop signal (default ``SIGUSR1``:
``kill -USR1 PID``) and each ``StopInput`` (polled every tick) bring the arm to the controlled
stop, latched: the run goes on holding the arm (``safety.reset()`` resumes). SIGINT and SIGTERM
end the run (below).

Ending. ``run(seconds)`` returns after the tick whose deadline is the last before ``seconds``,
or at the tick boundary after ``stop()`` (from another thread, or SIGINT or SIGTERM: ``run``
installs their handlers in the main thread for its duration; a second Ctrl-C raises
``KeyboardInterrupt`` as usual). Either way the arm is sent the controlled stop's command once
more (velocity interfaces keep the last command) and the ``RunSummary`` is returned. If a part
raises (an interface failing), the arm is sent the controlled stop's command if it can be, and
the error propagates.
"""

from __future__ import annotations

import copy
import gc
import logging
import math
import signal
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from swell.control.base import ArmState, Command, Controller
from swell.errors import InvalidArgumentError
from swell.runtime.clock import Clock, DeadlineGrid, MonotonicClock
from swell.runtime.interfaces import (
    ArmInterface,
    BaseSource,
    Forecaster,
    ReferenceSource,
    StopInput,
)
from swell.runtime.safety import SafetyStage
from swell.runtime.stats import RuntimeStats

logger = logging.getLogger(__name__)


@dataclass
class RunSummary:
    """What a run did.

    Attributes:
        ended: why it ended: ``"completed"`` or ``"stopped: <reason>"``.
        seconds: clock time from the first deadline to the end (s).
        stats: ``RuntimeStats.as_dict()`` (the stats JSON's timing part).
        safety: ``SafetyStage.report()``: event counts, first messages, the latched stop.
        controller: the controller's diagnostics counters.
    """

    ended: str
    seconds: float
    stats: dict
    safety: dict
    controller: dict

    def as_dict(self) -> dict:
        """The stats JSON: the timing figures at the top level, then ``safety``, ``ended``,
        ``seconds`` and ``controller``."""
        return {
            **self.stats,
            "safety": self.safety["counts"],
            "refused": self.safety["refused"],
            "safety_first": self.safety["first"],
            "stopped_by": self.safety["stopped"],
            "ended": self.ended,
            "seconds": self.seconds,
            "controller": self.controller,
        }


_COUNTERS = ("qp_solves", "qp_failures", "forecast_rejections", "torque_clips",
             "invalid_inputs", "safe_commands")  # fmt: skip


class Runtime:
    """Runs ``controller`` at 1 / ``controller.dt`` Hz (module docstring).

    Args:
        controller: the controller (its ``dt`` is the period).
        arm: the arm interface.
        base: the base source.
        reference: the end-effector task.
        safety: the output stage (its period must be the controller's).
        forecaster: the base forecaster (required when ``controller.horizon`` > 0).
        clock: the clock (default: the wall clock).
        stop_inputs: polled every tick; any that answers brings the arm to the controlled stop.
        stop_signal: the signal that does the same (None: none).
        gc_control: the collector frozen, disabled and run every ``gc_interval`` s
            (module docstring).
        gc_interval: s between the young generations' collections under ``gc_control``.
        warmup: s of ticks that only feed the forecaster, the arm held (module docstring).
    """

    def __init__(
        self,
        controller: Controller,
        arm: ArmInterface,
        base: BaseSource,
        reference: ReferenceSource,
        safety: SafetyStage,
        forecaster: Forecaster | None = None,
        clock: Clock | None = None,
        stop_inputs: Sequence[StopInput] = (),
        stop_signal: int | None = signal.SIGUSR1,
        gc_control: bool = True,
        gc_interval: float = 1.0,
        warmup: float = 0.0,
    ) -> None:
        self.period = float(controller.dt)
        if not (gc_interval > 0 and math.isfinite(gc_interval)):
            raise InvalidArgumentError(
                f"gc_interval must be > 0 s, got {gc_interval}", "gc_interval"
            )
        if not math.isclose(safety.period, self.period, rel_tol=1e-9):
            raise InvalidArgumentError(
                f"the safety stage's period {safety.period} s differs from the controller's "
                f"{self.period} s",
                "safety",
            )
        if safety.torque_level != arm.torque_level:
            raise InvalidArgumentError(
                f"the arm takes {'torques' if arm.torque_level else 'velocities'} but the safety "
                f"stage limits {'torques' if safety.torque_level else 'velocities'}",
                "safety",
            )
        self.horizon = int(controller.horizon)
        if self.horizon > 0 and forecaster is None:
            raise InvalidArgumentError(
                f"the controller forecasts {self.horizon} steps ahead: give a forecaster",
                "forecaster",
            )
        self.controller = controller
        self.arm = arm
        self.base = base
        self.reference = reference
        self.safety = safety
        self.forecaster = forecaster
        # JointState.q holds joint positions (nv: a continuous joint's angle), as on the wire;
        # the controller takes Pinocchio's configuration (nq: its cos and sin)
        robot = safety.robot
        self._configuration = robot.configuration if robot.nq != robot.nv else np.asarray
        self.clock = clock or MonotonicClock()
        if not (warmup >= 0 and math.isfinite(warmup)):
            raise InvalidArgumentError(f"warmup must be >= 0 s, got {warmup}", "warmup")
        self.warmup_ticks = int(math.ceil(warmup / self.period - 1e-9))
        self.stop_inputs = tuple(stop_inputs)
        self.stop_signal = stop_signal
        self.gc_control = bool(gc_control)
        self._gc_every = max(1, int(round(gc_interval / self.period)))
        self.stats = RuntimeStats(self.period)
        self._end: str | None = None
        self._stop_input: str | None = None
        self._arrivals = {"base": (None, 0.0), "arm": (None, 0.0)}  # (stamp, arrival)

    def stop(self, reason: str = "stop() called") -> None:
        """End the run at the next tick boundary (safe from another thread or a signal)."""
        if self._end is None:
            self._end = reason

    def request_stop(self, reason: str = "stop requested") -> None:
        """A stop input: the controlled stop from the next tick on, latched (the run goes on
        holding the arm; ``safety.reset()`` resumes)."""
        self._stop_input = reason

    def run(self, seconds: float) -> RunSummary:
        """Run for ``seconds`` of clock time (module docstring)."""
        if not (seconds > 0 and math.isfinite(seconds)):
            raise InvalidArgumentError(f"seconds must be > 0, got {seconds}", "seconds")
        self._end = None
        self._prime()
        self.controller.reset()
        restore_signals = self._install_signals()
        restore_gc = self._take_gc() if self.gc_control else None
        clock = self.clock
        grid = DeadlineGrid(self.period, clock.now())
        end = grid.t0 + seconds
        for part in (self.base, self.arm):
            start = getattr(part, "start", None)  # optional: parts that keep time on the grid
            if start is not None:
                start(grid.t0)
        last = -1  # the index of the last tick run
        try:
            while self._end is None and grid.deadline() < end - 1e-9:
                deadline = grid.deadline()
                clock.sleep_until(deadline)
                start = clock.now()
                last = grid.k
                self._tick(grid.k, start, start - deadline)
                finished = clock.now()
                self.stats.work.add(finished - start)
                if grid.advance(finished):
                    # the tick's own work took a period, or it started too late to finish
                    self.stats.overrun_causes["long_tick" if finished - start > self.period
                                              else "late_start"] += 1  # fmt: skip
            self._send(self.safety.hold("run ended"))
        except BaseException:
            self._final_hold_after_error()
            raise
        finally:
            restore_signals()
            if restore_gc is not None:
                restore_gc()
        # grid points a last overrun passed over beyond the run's end (or after a stop) were
        # never due: not skipped
        due = math.ceil((end - grid.t0) / self.period - 1e-9) if self._end is None else last + 1
        beyond = max(0, grid.k - max(due, last + 1))
        self.stats.overruns, self.stats.skipped = grid.overruns, grid.skipped - beyond
        diagnostics = self.controller.diagnostics
        return RunSummary(
            "completed" if self._end is None else f"stopped: {self._end}",
            clock.now() - grid.t0,
            self.stats.as_dict(),
            self.safety.report(),
            {name: int(getattr(diagnostics, name)) for name in _COUNTERS},
        )

    def _install_signals(self) -> Callable[[], None]:
        """SIGINT and SIGTERM end the run, the stop signal stops the arm (main thread only);
        returns what restores the previous handlers."""
        if threading.current_thread() is not threading.main_thread():
            return lambda: None
        previous = {}

        def ending(signum, frame) -> None:
            self.stop(signal.Signals(signum).name)
            signal.signal(signum, previous[signum])  # a second one acts at once

        def stopping(signum, frame) -> None:
            self.request_stop(f"signal {signal.Signals(signum).name}")

        handlers = {signal.SIGINT: ending, signal.SIGTERM: ending}
        if self.stop_signal is not None:
            handlers[self.stop_signal] = stopping
        for signum, handler in handlers.items():
            previous[signum] = signal.getsignal(signum)
            signal.signal(signum, handler)

        def restore() -> None:
            for signum, handler in previous.items():
                signal.signal(signum, handler)

        return restore

    @staticmethod
    def _take_gc() -> Callable[[], None]:
        """Collect, freeze and disable the collector (module docstring); returns what restores
        it."""
        enabled = gc.isenabled()
        gc.collect()
        gc.freeze()
        gc.disable()

        def restore() -> None:
            gc.unfreeze()
            if enabled:
                gc.enable()

        return restore

    def _prime(self) -> None:
        """One forecast and controller step on the first data, off the clock, its command not
        sent: the first call of a compiled or cached code path costs up to hundreds of
        milliseconds, which on the clock would overrun the first ticks. One copy of the
        forecaster is fed two windows of samples near the first one (``_exercise_forecaster``:
        its warm-up, moving-window and rebuild paths, each compiled on its own); another makes
        the forecast, so the forecaster itself is fed nothing. A controller with a ``prime``
        method (PEEC: its general path) is primed by it too, after the step (which a recording
        keeps, as the priming step); the controller is reset afterwards."""
        base, arm = self.base.read(), self.arm.read()
        if base is None or arm is None:
            return
        try:
            forecast = None
            if self.horizon > 0:
                # one copy runs every code path on made-up samples (its forecast may be wild),
                # another makes the forecast from the forecaster's state as it is
                exercised = copy.deepcopy(self.forecaster)
                _exercise_forecaster(getattr(exercised, "forecaster", None), base)
                spare = copy.deepcopy(self.forecaster)
                forecast = spare.forecast(base, self.clock.now(), self.horizon)
            reference = self.reference.reference(0.0, self.horizon, self.period)
            state = ArmState(self._configuration(arm.q), arm.dq)
            self.controller.step(state, base.measurement, forecast, reference)
            prime = getattr(self.controller, "prime", None)  # its other code paths (PEEC's)
            if prime is not None:
                prime(state, base.measurement, forecast, reference)
        except Exception as exc:  # noqa: BLE001 - logged with type and message; the first tick
            # makes the same calls, and the safety stage then records a failure and stops the arm
            logger.warning("priming the controller raised %s: %s", type(exc).__name__, exc)

    def _final_hold_after_error(self) -> None:
        try:
            self._send(self.safety.hold("run aborted"))
        except Exception as exc:  # noqa: BLE001 - logged with type and message: the original
            # error is the one to propagate; this one only says the arm may not have stopped
            logger.error(
                "could not send the controlled stop after an error (%s: %s): the arm may still "
                "be moving",
                type(exc).__name__,
                exc,
            )

    def _send(self, command: Command) -> None:
        self.arm.send(command)

    def _arrival(self, key: str, stamp: float, given: float | None, read_at: float) -> float:
        """When the accepted message with ``stamp`` arrived (its own arrival, else when it was
        first read)."""
        last_stamp, last_arrival = self._arrivals[key]
        if stamp == last_stamp:
            return last_arrival
        arrival = read_at if given is None else given
        self._arrivals[key] = (stamp, arrival)
        return arrival

    def _tick(self, k: int, start: float, jitter: float) -> None:
        clock, safety, parts = self.clock, self.safety, self.stats.parts
        tau = (k - self.warmup_ticks) * self.period
        t = clock.now()
        base = safety.accept_base(self.base.read())
        t_base = clock.now()
        arm = safety.accept_arm(self.arm.read())
        t_arm = clock.now()
        if self._stop_input is not None:
            safety.request_stop(self._stop_input)
            self._stop_input = None
        for stop_input in self.stop_inputs:
            reason = stop_input.poll()
            if reason is not None:
                safety.request_stop(reason)
        base_age, arm_age = safety.watchdog(start)
        self.stats.ages(base_age, arm_age)
        t_watch = clock.now()
        command, forecast_cost, controller_cost = None, 0.0, 0.0
        warming = k < self.warmup_ticks
        if warming and base is not None:
            observe = getattr(self.forecaster, "observe", None)  # optional: an online one's
            if observe is not None:
                observe(base)
            forecast_cost = clock.now() - t_watch
        elif safety.stopped is None and base is not None and arm is not None:
            # the forecast is for the ticks after this tick's deadline (the grid), not its
            # actual start: a late wake-up must not shift the forecast's leads
            deadline = start - jitter
            command, forecast_cost, controller_cost = self._compute(tau, deadline, base, arm)
        t_ctrl = clock.now()
        out = (
            safety.hold("warm-up") if warming and safety.stopped is None else safety.output(command)
        )
        t_safe = clock.now()
        self._send(out)
        sent = clock.now()
        latency = None
        arrivals = []
        if base is not None:
            arrivals.append(self._arrival("base", base.stamp, base.arrival, t_base))
        if arm is not None:
            arrivals.append(self._arrival("arm", arm.stamp, arm.arrival, t_arm))
        if arrivals:
            latency = sent - max(arrivals)
        self.stats.tick(jitter, latency)
        parts["base"].add(t_base - t)
        parts["arm"].add(t_arm - t_base)
        parts["forecaster"].add(forecast_cost)
        parts["controller"].add(controller_cost)
        parts["safety"].add((t_watch - t_arm) + (t_safe - t_ctrl))
        parts["send"].add(sent - t_safe)
        if self.gc_control and self.stats.ticks % self._gc_every == 0:
            gc.collect(1)
            parts["gc"].add(clock.now() - sent)

    def _compute(self, tau, deadline, base, arm) -> tuple[Command | None, float, float]:
        """The forecast and the controller's command (None if either raised: the safety stage
        has recorded it and stopped the arm), and their costs (s)."""
        clock = self.clock
        t0 = clock.now()
        forecast = None
        if self.horizon > 0:
            try:
                forecast = self.forecaster.forecast(base, deadline, self.horizon)
            except Exception as exc:  # noqa: BLE001 - recorded (type, message) by the safety
                # stage, which stops the arm: a failing forecaster must not crash the loop
                self.safety.controller_failed(exc, "forecaster")
                return None, clock.now() - t0, 0.0
        t1 = clock.now()
        try:
            reference = self.reference.reference(tau, self.horizon, self.period)
            command = self.controller.step(
                ArmState(self._configuration(arm.q), arm.dq), base.measurement, forecast, reference
            )
        except Exception as exc:  # noqa: BLE001 - recorded (type, message) by the safety stage,
            # which stops the arm: whatever the controller does, the arm comes to a stop
            self.safety.controller_failed(exc)
            command = None
        return command, t1 - t0, clock.now() - t1


def _exercise_forecaster(forecaster, base) -> None:
    """Feed a (spare) pose forecaster ``2 history + 2`` samples wobbling by 0.1 mm and 1e-4 rad
    about ``base``'s pose, so that each of its code paths (the warm-up, the moving-window
    update, the periodic rebuild) runs once off the clock; no-op for a forecaster without
    ``update`` (a perfect or static one)."""
    update = getattr(forecaster, "update", None)
    if update is None:
        return
    p = np.array(base.measurement.T_world_base.translation, dtype=float)
    x, y, z, w = (float(v) for v in base.attitude())
    for k in range(2 * int(getattr(forecaster, "history", 0) or 0) + 2):
        e = 1e-4 * math.sin(0.7 * k)
        q = np.array([x + e, y - e, z + 0.5 * e, w])
        q /= np.linalg.norm(q)
        # every other one read-only, as the runtime's own quaternions (pin.Quaternion.coeffs(),
        # ``BaseSample.attitude``) are: a compiled kernel has a version for each
        q.flags.writeable = bool(k % 2)
        update(p + e, q)
