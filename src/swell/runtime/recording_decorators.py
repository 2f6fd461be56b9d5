"""The recording decorators: a base source, arm interface, reference source and controller
that pass every call through to the part they wrap and hand a copy of what passed to their
``Recorder`` (``swell.runtime.recording``, whose docstring says what each records), and a clock
that writes the recording while the loop sleeps.

On the loop's thread, each only copies (``swell.runtime.bag_format.snapshot``) and queues; the
time it takes is added to the tick's recording cost (``Recorder.tick_cost``).
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np

from swell.control.base import ArmState, Command
from swell.runtime import bag_format as fmt
from swell.runtime.interfaces import BaseSample, JointState

if TYPE_CHECKING:
    from swell.runtime.recording import Recorder


class _Decorator:
    """Passes unknown attributes through to the decorated part."""

    def __init__(self, inner, recorder: Recorder) -> None:
        self.inner = inner
        self.recorder = recorder

    def __getattr__(self, name: str):
        if name in ("inner", "recorder"):  # not set yet (a copy being built)
            raise AttributeError(name)
        return getattr(self.inner, name)


class RecordingBase(_Decorator):
    """A ``BaseSource`` that records each new sample (module docstring)."""

    def __init__(self, inner, recorder: Recorder) -> None:
        super().__init__(inner, recorder)
        self._last: BaseSample | None = None

    def start(self, t0: float) -> None:
        """The run begins (the runtime's first deadline): steps from now on are not priming."""
        self.recorder.started = True
        start = getattr(self.inner, "start", None)
        if start is not None:
            start(t0)

    def read(self) -> BaseSample | None:
        recorder = self.recorder
        sample = self.inner.read()
        t = time.perf_counter()
        if sample is not None and sample is not self._last and recorder.streaming:
            last = self._last
            T = sample.measurement.T_world_base
            if last is None or sample.stamp != last.stamp or not _same_pose(T, last):
                recorder.push("pose", (sample.stamp, T.homogeneous))  # a copy
            self._last = sample
        recorder.tick_cost(time.perf_counter() - t)
        return sample


def _floats(x) -> np.ndarray:
    """A float64 copy of ``x`` (the common case, a float64 array, by its fastest path)."""
    if type(x) is np.ndarray and x.dtype == np.float64:
        return x.copy()
    return np.array(x, dtype=float)


def _same_pose(T, last: BaseSample) -> bool:
    L = last.measurement.T_world_base
    return np.array_equal(T.translation, L.translation) and np.array_equal(T.rotation, L.rotation)


class RecordingArm(_Decorator):
    """An ``ArmInterface`` that records each new joint state and every command sent."""

    def __init__(self, inner, recorder: Recorder) -> None:
        super().__init__(inner, recorder)
        self.joint_names = inner.joint_names
        self.torque_level = inner.torque_level
        self._last: JointState | None = None

    def start(self, t0: float) -> None:
        self.recorder.started = True
        start = getattr(self.inner, "start", None)
        if start is not None:
            start(t0)

    def read(self) -> JointState | None:
        msg = self.inner.read()
        recorder = self.recorder
        t = time.perf_counter()
        if msg is not None and msg is not self._last and recorder.streaming:
            last = self._last
            if (
                last is None
                or msg.stamp != last.stamp
                or not np.array_equal(msg.q, last.q)
                or not np.array_equal(msg.dq, last.dq)
            ):
                effort = None if msg.effort is None else _floats(msg.effort)
                recorder.push(
                    "joints",
                    (
                        msg.stamp,
                        tuple(msg.names),
                        _floats(msg.q),
                        _floats(msg.dq),
                        effort,
                    ),
                )
            self._last = msg
        recorder.tick_cost(time.perf_counter() - t)
        return msg

    def send(self, command: Command) -> None:
        self.inner.send(command)  # first: the arm gets it without waiting for the recording
        recorder = self.recorder
        t = time.perf_counter()
        step, recorder.pending_step = recorder.pending_step, -1
        if recorder.recording:
            values = command.joint_torque if recorder.torque_level else command.joint_velocity
            status = (str(command.status), bool(command.fallback), bool(command.saturated), step)
            recorder.push("sent", (_floats(values), status))
        recorder.tick_cost(time.perf_counter() - t)
        recorder.tick_ended()


class RecordingReference(_Decorator):
    """A ``ReferenceSource`` that notes the run time tau it was asked for."""

    def reference(self, tau: float, horizon: int, period: float):
        self.recorder.tau = float(tau)
        return self.inner.reference(tau, horizon, period)


class RecordingController(_Decorator):
    """A ``Controller`` whose steps (inputs and output) and resets are recorded."""

    def reset(self) -> None:
        self.inner.reset()
        recorder = self.recorder
        recorder.resets += 1
        recorder.pending_step = -1

    def step(self, arm: ArmState, base, forecast, reference) -> Command:
        t0 = time.perf_counter()
        try:
            command = self.inner.step(arm, base, forecast, reference)
        except Exception as exc:
            self._record(
                t0, arm, base, forecast, reference, ("raised", f"{type(exc).__name__}: {exc}")
            )
            raise
        self._record(t0, arm, base, forecast, reference, ("command", command))
        return command

    def _record(self, t0, arm, base, forecast, reference, result) -> None:
        recorder = self.recorder
        t1 = time.perf_counter()
        recorder.stats.controller.add(t1 - t0)
        step = recorder.steps
        recorder.steps += 1
        recorder.pending_step = step
        if recorder.recording:
            snap = fmt.snapshot
            head = [
                ("step", step),
                ("resets", recorder.resets),
                ("priming", not recorder.started),
                ("tau", recorder.tau),
            ]
            inputs = head + [
                ("arm", snap(arm)),
                ("base", snap(base)),
                ("forecast", snap(forecast)),
                ("reference", snap(reference)),
            ]
            recorder.push("step", (inputs, [("step", step), (result[0], snap(result[1]))]))
        recorder.tick_cost(time.perf_counter() - t1)


class RecordingClock(_Decorator):
    """The runtime's clock; ``sleep_until`` first lets the recorder write in the idle time
    before the deadline (``Recorder.write_until``)."""

    def now(self) -> float:
        return self.inner.now()

    def sleep_until(self, t: float) -> None:
        self.recorder.write_until(t)
        self.inner.sleep_until(t)
