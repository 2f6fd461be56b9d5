"""The runtime's safety stage beyond ``test_runtime.py``: bad base messages and duplicate stamps
refused with a log line, a controlled stop and a count by reason; the stop inputs (a
``StopInput``, the stop signal, SIGTERM); the torque-level hold on a tilted, moving base; the
garbage collector's control during a run."""

from __future__ import annotations

import gc
import os
import signal
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from runtime_fakes import FakeArm, FakeBase, FakeController, P, make_runtime
from swell.control.acceleration import BaseMotionMeasurement
from swell.robots import load
from swell.robots.dynamics import gravity_torque
from swell.runtime import BaseSample, FakeClock, JointState, SafetyConfig, SafetyStage
from swell.runtime.interfaces import StopFlag

G = np.array([0.0, 0.0, -9.80665])


@pytest.fixture(scope="module")
def robot():
    return load("sawyer")


def _sample(stamp, p=(0.0, 0.0, 0.0), R=None, twist=None, acc=None):
    R = np.eye(3) if R is None else R
    twist = np.zeros(6) if twist is None else twist
    return BaseSample(stamp, BaseMotionMeasurement(pin.SE3(R, np.array(p, float)), twist, acc))


# ---------------------------------------------------------------- bad base messages
def _nan_pose(s):
    m = s.measurement
    T = pin.SE3(m.T_world_base.rotation, np.array([0.0, np.nan, 0.0]))
    return replace(s, measurement=replace(m, T_world_base=T))


def _inf_twist(s):
    return replace(s, measurement=replace(s.measurement, twist_world=np.full(6, np.inf)))


def _nan_stamp(s):
    return replace(s, stamp=float("nan"))


def _backwards(s):
    return replace(s, stamp=s.stamp - 0.5)


def _duplicate(s):  # the last accepted one's stamp, other data
    return _sample(1.0, p=(0.1, 0.0, 0.0))


@pytest.mark.parametrize(
    ("bad", "reason", "words"),
    [
        (_nan_pose, "nonfinite", "non-finite pose"),
        (_inf_twist, "nonfinite", "non-finite twist_world"),
        (_nan_stamp, "nonfinite", "non-finite stamp"),
        (_backwards, "out_of_order", "stamp goes backwards"),
        (_duplicate, "duplicate_stamp", "its stamp is the last accepted one's"),
    ],
)
def test_bad_base_messages_are_refused_and_stop_the_arm(robot, bad, reason, words, caplog):
    stage = SafetyStage(robot, P, False)
    good = _sample(1.0)
    assert stage.accept_base(good) is good
    with caplog.at_level("WARNING", logger="swell.runtime.safety"):
        assert stage.accept_base(bad(_sample(1.01))) is good  # the last good one stays
    assert stage.counts["bad_base_message"] == 1
    assert stage.refused["base"][reason] == 1
    assert sum(stage.refused["base"].values()) == 1 and sum(stage.refused["arm"].values()) == 0
    assert words in caplog.text and "stamped" in caplog.text
    assert stage.stopped.startswith("bad_base_message") and words in stage.stopped
    out = stage.output(None)
    assert out.fallback and np.all(out.joint_velocity == 0)


def test_the_same_message_read_again_is_not_refused(robot):
    stage = SafetyStage(robot, P, False)
    names = tuple(robot.joint_names)
    arm = JointState(1.0, names, robot.neutral(), np.zeros(robot.nv))
    base = _sample(1.0, p=(0.2, 0.0, 0.0))
    stage.accept_arm(arm), stage.accept_base(base)
    # equal data, the same stamp, other objects: a source read twice
    again = JointState(1.0, names, robot.neutral().copy(), np.zeros(robot.nv))
    assert stage.accept_arm(again) is arm
    assert stage.accept_base(_sample(1.0, p=(0.2, 0.0, 0.0))) is base
    assert stage.counts["bad_arm_message"] == stage.counts["bad_base_message"] == 0
    # the same stamp with other positions: refused
    moved = JointState(1.0, names, robot.neutral() + 0.01, np.zeros(robot.nv))
    assert stage.accept_arm(moved) is arm
    assert stage.refused["arm"]["duplicate_stamp"] == 1 and stage.stopped is not None


def _short_names(msg):
    return replace(msg, names=msg.names[:-1], q=msg.q[:-1], dq=msg.dq[:-1])


def _short_q(msg):
    return replace(msg, q=msg.q[:-1])


@pytest.mark.parametrize(("bad", "reason"), [(_short_names, "count"), (_short_q, "shape")])
def test_a_bad_arm_message_in_a_run_is_a_controlled_stop_counted_by_reason(robot, bad, reason):
    clock = FakeClock()
    v = np.full(robot.nv, 0.1)
    runtime, controller, arm = make_runtime(
        robot, clock, FakeController(robot, clock, velocity=v), FakeArm(robot, clock, bad={5: bad})
    )
    summary = runtime.run(12 * P)
    data = summary.as_dict()
    assert data["stopped_by"].startswith("bad_arm_message")
    assert data["refused"]["arm"][reason] == 1 and data["safety"]["bad_arm_message"] == 1
    moving = [c for c in arm.sent if not c.fallback]
    assert len(moving) == 4  # reads 1-4 good (read 0 primes); read 5 refused: stopped from there
    assert all(np.all(c.joint_velocity == 0) for c in arm.sent[4:])
    assert controller.calls == 4


# ---------------------------------------------------------------- stop inputs
class _PollAt:
    """A ``StopInput`` that asks for the stop from its ``at``-th poll on."""

    def __init__(self, at):
        self.at, self.polls = at, 0

    def poll(self):
        self.polls += 1
        return "stop topic: true" if self.polls > self.at else None


def test_a_stop_input_polled_each_tick_stops_the_arm(robot):
    clock = FakeClock()
    stop = _PollAt(3)
    v = np.full(robot.nv, 0.1)
    runtime, controller, arm = make_runtime(
        robot, clock, FakeController(robot, clock, velocity=v),
        runtime_args={"stop_inputs": [stop]},
    )  # fmt: skip
    summary = runtime.run(10 * P)
    assert stop.polls == 10  # once a tick
    assert summary.safety["stopped"] == "stop_request: stop topic: true"
    assert summary.ended == "completed" and controller.calls == 3
    assert all(c.fallback for c in arm.sent[3:])


def test_stop_flag_is_latched_until_cleared():
    flag = StopFlag()
    assert flag.poll() is None
    flag.trigger("first"), flag.trigger("second")
    assert flag.poll() == "first"
    flag.clear()
    assert flag.poll() is None


class _Trigger(FakeBase):
    def __init__(self, clock, at, action):
        super().__init__(clock)
        self.at, self.action = at, action

    def read(self):
        if self.reads == self.at:
            self.action()
        return super().read()


def test_the_stop_signal_stops_the_arm_and_the_run_goes_on(robot):
    clock = FakeClock()
    base = _Trigger(clock, 4, lambda: os.kill(os.getpid(), signal.SIGUSR1))
    runtime, controller, arm = make_runtime(robot, clock, base=base)
    before = signal.getsignal(signal.SIGUSR1)
    summary = runtime.run(10 * P)
    assert signal.getsignal(signal.SIGUSR1) is before
    assert summary.ended == "completed" and summary.stats["ticks"] == 10
    assert summary.safety["stopped"] == "stop_request: signal SIGUSR1"
    assert controller.calls == 3  # ticks 1-3; the signal came during tick 4's base read


def test_sigterm_ends_the_run_cleanly(robot):
    clock = FakeClock()
    base = _Trigger(clock, 3, lambda: os.kill(os.getpid(), signal.SIGTERM))
    runtime, _, arm = make_runtime(robot, clock, base=base)
    summary = runtime.run(100 * P)
    assert summary.ended == "stopped: SIGTERM" and summary.stats["ticks"] == 3
    assert arm.sent[-1].status == "stop: run ended"


# ---------------------------------------------------------------- the torque-level hold
def _rot(roll, pitch):
    return pin.rpy.rpyToMatrix(roll, pitch, 0.0)


class _RollingBase(FakeBase):
    """A base whose roll grows 0.05 rad per read, at rest (zero twist and acceleration)."""

    def read(self):
        self.reads += 1
        R = _rot(0.05 * self.reads, 0.1)
        m = BaseMotionMeasurement(pin.SE3(R, np.zeros(3)), np.zeros(6), np.zeros(6))
        return BaseSample(self.clock.now(), m)


def test_the_torque_hold_follows_the_base_attitude(robot):
    clock = FakeClock()
    q = robot.neutral()
    controller = FakeController(robot, clock, torque=np.zeros(robot.nv), fail_at=0)
    base = _RollingBase(clock)
    arm = FakeArm(robot, clock, torque_level=True, q=q)
    runtime, _, arm = make_runtime(robot, clock, controller, arm, base, torque=True)
    runtime.run(6 * P)
    holds = [c.joint_torque for c in arm.sent[:6]]
    for k, hold in enumerate(holds):
        R = _rot(0.05 * (k + 2), 0.1)  # read 1 primes; tick k reads k + 2
        expected = gravity_torque(robot, q, R.T @ G)
        np.testing.assert_allclose(hold, np.clip(expected, -robot.effort_limit,
                                                 robot.effort_limit), atol=1e-9)  # fmt: skip
    assert np.abs(holds[5] - holds[0]).max() > 0.1  # it moved with the base


def test_the_torque_hold_includes_the_base_acceleration(robot):
    """A base accelerating upwards at a (no rotation) is gravity of g - a for the arm."""
    stage = SafetyStage(robot, P, True, SafetyConfig())
    q = robot.neutral()
    stage.accept_arm(JointState(0.0, tuple(robot.joint_names), q, np.zeros(robot.nv)))
    acc = np.array([0.0, 0.0, 2.0, 0.0, 0.0, 0.0])
    stage.accept_base(_sample(0.0, acc=acc))
    expected = gravity_torque(robot, q, G - acc[:3])
    hold = stage.hold("test").joint_torque
    np.testing.assert_allclose(hold, np.clip(expected, -robot.effort_limit, robot.effort_limit),
                               atol=1e-8)  # fmt: skip


# ---------------------------------------------------------------- the collector
def test_a_run_controls_the_collector_and_restores_it(robot):
    clock = FakeClock()
    runtime, _, _ = make_runtime(robot, clock, runtime_args={"gc_interval": 5 * P})
    seen = []
    runtime.controller.step = _wrap(runtime.controller.step, lambda: seen.append(gc.isenabled()))
    assert gc.isenabled()
    summary = runtime.run(20 * P)
    assert gc.isenabled() and gc.get_freeze_count() == 0  # restored
    assert seen[0] and not any(seen[1:])  # enabled while priming, disabled during the run
    assert summary.stats["part_us"]["gc"] is not None
    plain, _, _ = make_runtime(robot, FakeClock(), runtime_args={"gc_control": False})
    assert plain.run(20 * P).stats["part_us"]["gc"]["p50"] is None


def _wrap(step, before):
    def wrapped(*args):
        before()
        return step(*args)

    return wrapped
