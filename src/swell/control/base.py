"""The controller interface shared by every swell controller.

A controller is called once per control tick with what a real control loop has:

- ``ArmState``: measured joint positions and velocities;
- ``BaseMeasurement``: the measured base pose in the world (``T_world_base``) and, if known, the
  base twist (world frame, [v; w]);
- the base forecast over the horizon: forecast poses T_world_base(t+i), i = 1..L, one control
  step apart (``BaseForecast``: the ``PoseForecast`` the forecasters return has this shape);
- ``Reference``: the end-effector reference in the *world* frame, T_world_desired(t+i) for
  i = 0..L plus the desired twist at t.

It returns a ``Command``. Velocity-level controllers fill ``joint_velocity``; torque-level ones
(Chapters 5-6) fill ``joint_torque``. The command always satisfies the arm's limits; when the
controller had to saturate or fall back it says so in the command (``saturated``, ``fallback``,
``status``). Nothing here knows about simulation.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
import pinocchio as pin


@dataclass
class ArmState:
    """Measured joint positions q (rad) and velocities dq (rad/s)."""

    q: np.ndarray
    dq: np.ndarray


@dataclass
class BaseMeasurement:
    """Measured base pose in the world, and its twist [v; w] in the world frame if available."""

    T_world_base: pin.SE3
    twist_world: np.ndarray | None = None


class BaseForecast(Protocol):
    """Forecast base poses for leads 1..L control steps: positions (L, 3), rotations (L, 3, 3)."""

    positions: np.ndarray
    rotations: np.ndarray


@dataclass
class StaticForecast:
    """A forecast that holds given poses (e.g. a perfect forecast from the true trajectory)."""

    positions: np.ndarray
    rotations: np.ndarray
    variance: np.ndarray | None = None


@dataclass
class Reference:
    """End-effector reference in the world frame over the horizon.

    Attributes:
        positions: (L + 1, 3) desired positions p_world_desired at t, t+1, ..., t+L.
        rotations: (L + 1, 3, 3) desired orientations R_world_desired at the same instants.
        twist_world: (6,) desired end-effector twist [v; w] at t, world frame.
    """

    positions: np.ndarray
    rotations: np.ndarray
    twist_world: np.ndarray = field(default_factory=lambda: np.zeros(6))

    @property
    def horizon(self) -> int:
        return self.positions.shape[0] - 1

    def transform_desired_to_base(
        self, T_world_base: pin.SE3, index: int = 0
    ) -> tuple[np.ndarray, np.ndarray]:
        """(p_base_desired, R_base_desired) at step ``index``, for one base pose (Eqs. 4.1-4.2)."""
        rot_t = T_world_base.rotation.T
        p = rot_t @ (self.positions[index] - T_world_base.translation)
        return p, rot_t @ self.rotations[index]


@dataclass
class Command:
    """What a controller returns for one tick.

    Attributes:
        joint_velocity: commanded joint velocities (rad/s), within the limits.
        joint_torque: commanded joint torques (N m) for torque-level controllers, else None.
        ee_twist_base: the end-effector twist the controller asked for (base frame), if any.
        saturated: True if the controller had to scale or clip to respect a limit.
        scale: the uniform scale factor applied (1 if none).
        fallback: True if the preferred solution failed and a fallback was used.
        status: short machine-readable status ("ok", "scaled", "qp_failed: ...", ...).
    """

    joint_velocity: np.ndarray
    joint_torque: np.ndarray | None = None
    ee_twist_base: np.ndarray | None = None
    saturated: bool = False
    scale: float = 1.0
    fallback: bool = False
    status: str = "ok"


@runtime_checkable
class Controller(Protocol):
    """Every swell controller: ``step`` once per tick; ``horizon`` forecast steps it needs."""

    horizon: int
    dt: float

    def step(
        self,
        arm: ArmState,
        base: BaseMeasurement,
        forecast: BaseForecast | None,
        reference: Reference,
    ) -> Command: ...

    def reset(self) -> None: ...
