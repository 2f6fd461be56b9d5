"""Plants: what the simulated arm does with a command while its base moves as prescribed.

``KinematicPlant`` is a velocity-resolved arm (Chapter 4): commanded joint velocities reach the
joints after an optional delay and through an optional first-order lag (a real arm's velocity
loop), and are integrated over one control step. Joint positions stop at their limits; every such
event is counted, never hidden.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from swell.robots import Robot


class KinematicPlant:
    """Velocity-level arm: q(t + dt) = q(t) + dt * qd_actual.

    Args:
        robot: the arm.
        dt: control period (s).
        q0: initial joint positions.
        lag: time constant (s) of the first-order response of the joint velocity to the command
            (0: ideal tracking). Discretised exactly: qd += (1 - exp(-dt / lag)) (qd_cmd - qd).
        delay_steps: whole control steps between a command and the joints seeing it.
    """

    def __init__(
        self, robot: Robot, dt: float, q0: np.ndarray, lag: float = 0.0, delay_steps: int = 0
    ) -> None:
        if not dt > 0:
            raise ValueError(f"plant dt must be > 0 s, got {dt}")
        if lag < 0 or not np.isfinite(lag):
            raise ValueError(f"plant lag must be >= 0 s, got {lag}")
        if delay_steps < 0:
            raise ValueError(f"plant delay must be >= 0 steps, got {delay_steps}")
        self.robot = robot
        self.dt = float(dt)
        self.alpha = 1.0 if lag == 0 else 1.0 - np.exp(-dt / lag)
        self.q = robot.check_q(q0, "q0").copy()
        self.dq = np.zeros(robot.nv)
        self._queue: deque[np.ndarray] = deque([np.zeros(robot.nv)] * delay_steps)
        self.limit_hits = 0

    def step(self, command: np.ndarray) -> None:
        """Apply a joint velocity command for one control period."""
        command = self.robot.check_q(command, "joint velocity command")
        if self._queue:
            self._queue.append(command)
            command = self._queue.popleft()
        self.dq = (
            command.copy() if self.alpha == 1.0 else self.dq + self.alpha * (command - self.dq)
        )
        q_next = self.q + self.dt * self.dq
        if (q_next >= self.robot.lower).all() and (q_next <= self.robot.upper).all():
            self.q = q_next
            return
        clipped = np.clip(q_next, self.robot.lower, self.robot.upper)
        self.limit_hits += 1
        self.dq[clipped != q_next] = 0.0
        self.q = clipped
