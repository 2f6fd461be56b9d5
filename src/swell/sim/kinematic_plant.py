"""The kinematic plant: a velocity-resolved arm (Chapter 4).

Commanded joint velocities reach the joints after an optional delay and through an optional
first-order lag (a real arm's velocity loop), and are integrated over one control step
(``Robot.integrate``: ``pinocchio.integrate``, so a continuous joint's (cos, sin) stays on its
circle). Joint positions stop at their limits; every such event is counted, never hidden. It
implements the ``swell.sim.plant.Plant`` protocol.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from swell.control.base import Command
from swell.errors import InvalidArgumentError
from swell.robots import Robot
from swell.sim.plant import PlantSetup, TickReport, TickSamples

if TYPE_CHECKING:
    pass


@dataclass(frozen=True)
class KinematicPlantConfig:
    """Options of the kinematic plant (scenario keys ``plant.lag``, ``plant.delay_steps``).

    Attributes:
        lag: first-order time constant (s) of the joint velocity response (0: ideal).
        delay_steps: whole control steps between a command and the joints seeing it.
    """

    lag: float = 0.0
    delay_steps: int = 0
    torque_level = False

    def build(self, setup: PlantSetup) -> KinematicPlant:
        return KinematicPlant(setup.robot, setup.dt, setup.q0, self.lag, self.delay_steps)


class KinematicPlant:
    """Velocity-level arm: q(t + dt) = integrate(q(t), dt * qd_actual) (q + dt * qd_actual
    without continuous joints).

    Args:
        robot: the arm.
        dt: control period (s).
        q0: initial configuration (``robot.nq`` numbers).
        lag: time constant (s) of the first-order response of the joint velocity to the command
            (0: ideal tracking). Discretised exactly: qd += (1 - exp(-dt / lag)) (qd_cmd - qd).
        delay_steps: whole control steps between a command and the joints seeing it.
    """

    def __init__(
        self, robot: Robot, dt: float, q0: np.ndarray, lag: float = 0.0, delay_steps: int = 0
    ) -> None:
        if not dt > 0:
            raise InvalidArgumentError(f"plant dt must be > 0 s, got {dt}")
        if lag < 0 or not np.isfinite(lag):
            raise InvalidArgumentError(f"plant lag must be >= 0 s, got {lag}")
        if delay_steps < 0:
            raise InvalidArgumentError(f"plant delay must be >= 0 steps, got {delay_steps}")
        self.robot = robot
        self.dt = float(dt)
        self.alpha = 1.0 if lag == 0 else 1.0 - np.exp(-dt / lag)
        self.q = robot.check_q(q0, "q0").copy()
        self.dq = np.zeros(robot.nv)
        self._queue: deque[np.ndarray] = deque([np.zeros(robot.nv)] * delay_steps)
        self.limit_hits = 0
        self.torque_clips = 0

    torque_level = False

    def apply(self, command: Command, k: int) -> TickReport:
        """``step`` with the command's joint velocity (the ``Plant`` protocol)."""
        hits = self.limit_hits
        self.step(command.joint_velocity)
        return TickReport(None, False, self.limit_hits > hits)

    def base_truth(self, ticks: TickSamples, first: int) -> TickSamples:
        return ticks

    def prepare(self, first: int, count: int) -> None:
        """Nothing to prepare: the kinematic arm does not see the base."""

    def step(self, command: np.ndarray) -> None:
        """Apply a joint velocity command for one control period."""
        robot = self.robot
        command = robot.check_v(command, "joint velocity command")
        if self._queue:
            self._queue.append(command)
            command = self._queue.popleft()
        self.dq = (
            command.copy() if self.alpha == 1.0 else self.dq + self.alpha * (command - self.dq)
        )
        q_next = robot.integrate(self.q, self.dq, self.dt)
        positions = robot.joint_positions(q_next)
        if (positions >= robot.lower).all() and (positions <= robot.upper).all():
            self.q = q_next
            return
        self.limit_hits += 1
        self.q, outside = robot.clamp(q_next)
        self.dq[outside] = 0.0
