"""The joint actuators of the torque plant: what happens between a torque command and the
joints (command transport delay, a first-order torque loop, torque ripple).

Per control tick k, with the commanded torque tau_c held over the tick (zero-order hold):

    tau_a(k) = tau_a(k-1) + (1 - exp(-dt / T)) (tau_c(k - d) - tau_a(k-1)) + sigma n_k,

d the delay in whole ticks, T the torque-loop time constant (T = 0: tau_a follows at once),
sigma the RMS torque noise per joint and n_k standard normal (seeded). The actuator starts as
if it had been holding the first command (the arm starts at rest, in a steady state): before the
first command has passed the delay, the first command is applied. With d = 0, T = 0 and
sigma = 0 it is the identity, bit for bit.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from swell.errors import InvalidArgumentError


@dataclass(frozen=True)
class ActuatorConfig:
    """Torque actuator options (scenario keys ``plant.torque_delay_steps``, ``plant.torque_lag``,
    ``plant.torque_noise``, ``plant.seed``).

    Attributes:
        delay_steps: whole control ticks between a torque command and the actuators.
        lag: time constant (s) of the first-order torque loop (0: ideal).
        noise: RMS torque noise per joint (N m), white.
        seed: seed of the noise.
    """

    delay_steps: int = 0
    lag: float = 0.0
    noise: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        if isinstance(self.delay_steps, bool) or int(self.delay_steps) != self.delay_steps:
            raise InvalidArgumentError(
                f"torque delay must be a whole number of ticks, got {self.delay_steps!r}",
                "delay_steps",
            )
        if self.delay_steps < 0:
            raise InvalidArgumentError(
                f"torque delay must be >= 0 ticks, got {self.delay_steps}", "delay_steps"
            )
        for name in ("lag", "noise"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise InvalidArgumentError(f"torque {name} must be >= 0, got {value}", name)

    @property
    def ideal(self) -> bool:
        return self.delay_steps == 0 and self.lag == 0 and self.noise == 0


class TorqueActuator:
    """Delay, first-order lag and noise on the commanded joint torques (module docstring)."""

    def __init__(self, nv: int, dt: float, config: ActuatorConfig) -> None:
        self.config = config
        self.alpha = 1.0 if config.lag == 0 else 1.0 - float(np.exp(-dt / config.lag))
        self._rng = np.random.default_rng(config.seed)
        self._queue: deque[np.ndarray] = deque()
        self._state: np.ndarray | None = None
        self.nv = nv

    def __call__(self, command: np.ndarray) -> np.ndarray:
        """The torque the actuators deliver this tick for ``command`` (N m)."""
        config = self.config
        if config.ideal:
            return command
        command = np.array(command, dtype=float)
        if self._state is None:  # steady state on the first command
            self._queue.extend([command.copy() for _ in range(config.delay_steps)])
            self._state = command.copy()
        if config.delay_steps:
            self._queue.append(command)
            command = self._queue.popleft()
        if self.alpha == 1.0:
            self._state = command
        else:
            self._state = self._state + self.alpha * (command - self._state)
        if config.noise:
            return self._state + config.noise * self._rng.standard_normal(self.nv)
        return self._state.copy()
