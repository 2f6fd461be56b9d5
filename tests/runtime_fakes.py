"""Fake parts for the runtime's tests: a controller, an arm and a base on a ``FakeClock``."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from swell.control.acceleration import BaseMotionMeasurement
from swell.control.base import Command, Diagnostics, Reference
from swell.runtime import BaseSample, JointState, Runtime, SafetyConfig, SafetyStage

P = 0.01  # s, the period of the fake-part tests


class FakeController:
    """Returns ``velocity`` (or ``torque``) after spending ``cost`` s of fake clock; raises
    ``error`` on tick ``fail_at``."""

    horizon = 0

    def __init__(self, robot, clock, cost=0.0, velocity=None, torque=None, fail_at=None):
        self.dt = P
        self.clock = clock
        self.cost = cost
        self.costs: dict[int, float] = {}
        self.velocity_limit = robot.velocity_limit
        self.effort_limit = robot.effort_limit
        self.diagnostics = Diagnostics()
        self.v = np.zeros(robot.nv) if velocity is None else np.asarray(velocity, float)
        self.tau = torque
        self.fail_at = fail_at
        self.calls = 0
        self.starts: list[float] = []

    def reset(self) -> None:
        self.calls = 0
        self.starts = []

    def step(self, arm, base, forecast, reference) -> Command:
        self.starts.append(self.clock.now())
        k = self.calls
        self.calls += 1
        self.clock.advance(self.costs.get(k, self.cost))
        if self.fail_at is not None and k >= self.fail_at:
            raise ZeroDivisionError("boom")
        return Command(joint_velocity=self.v.copy(), joint_torque=self.tau)


class FakeArm:
    """Fresh joint states at each read (``freeze_after``: the stamp stops moving after that
    many reads; ``bad``: read index -> a function changing the message)."""

    def __init__(self, robot, clock, torque_level=False, q=None, freeze_after=None, bad=None):
        self.robot, self.clock = robot, clock
        self.joint_names = tuple(robot.joint_names)
        self.torque_level = torque_level
        self.q = robot.neutral() if q is None else np.asarray(q, float)
        self.freeze_after = freeze_after
        self.bad = bad or {}
        self.reads = 0
        self.sent: list[Command] = []
        self.stamp = None

    def read(self) -> JointState:
        i = self.reads
        self.reads += 1
        if self.freeze_after is None or i < self.freeze_after:
            self.stamp = self.clock.now()
        msg = JointState(self.stamp, self.joint_names, self.q.copy(), np.zeros(self.robot.nv))
        if i in self.bad:
            msg = self.bad[i](msg)
        return msg

    def send(self, command: Command) -> None:
        self.sent.append(command)


class FakeBase:
    def __init__(self, clock, freeze_after=None):
        self.clock = clock
        self.freeze_after = freeze_after
        self.reads = 0
        self.stamp = None

    def read(self) -> BaseSample:
        if self.freeze_after is None or self.reads < self.freeze_after:
            self.stamp = self.clock.now()
        self.reads += 1
        return BaseSample(self.stamp, BaseMotionMeasurement(pin.SE3.Identity(), np.zeros(6)))


class FixedReference:
    def reference(self, tau, horizon, period) -> Reference:
        return Reference(np.zeros((horizon + 1, 3)), np.tile(np.eye(3), (horizon + 1, 1, 1)))


def make_runtime(
    robot, clock, controller=None, arm=None, base=None, torque=False, runtime_args=None, **safety
):
    controller = controller or FakeController(robot, clock)
    arm = arm or FakeArm(robot, clock, torque_level=torque)
    base = base or FakeBase(clock)
    stage = SafetyStage(robot, P, torque, SafetyConfig(**safety) if safety else None)
    runtime = Runtime(
        controller, arm, base, FixedReference(), stage, clock=clock, **(runtime_args or {})
    )
    return runtime, controller, arm
