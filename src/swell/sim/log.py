"""The log of one closed-loop run: every signal a plot or a metric needs."""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from swell.control.base import ArmState, Command
from swell.robots import Robot
from swell.spatial import rotation_angle

logger = logging.getLogger(__name__)


@dataclass
class RunLog:
    """Time series of a run (n control ticks), world-frame errors, and run-level facts.

    Arrays are preallocated for the planned length; ``n`` is how many ticks actually ran (fewer if
    the run diverged and stopped).
    """

    name: str
    robot: str
    dt: float
    horizon: int
    latency_steps: int
    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    dq_command: np.ndarray
    velocity_limit: np.ndarray
    position_error: np.ndarray  # (n, 3) reference - actual, world frame (m)
    angle_error: np.ndarray  # (n,) rad
    ee_position: np.ndarray  # (n, 3) world frame
    step_time: np.ndarray  # (n,) s
    saturated: np.ndarray  # (n,) bool
    fallback: np.ndarray  # (n,) bool
    n: int = 0
    diverged: bool = False
    divergence: str = ""
    qp_failures: int = 0
    qp_solves: int = 0
    forecast_rejections: int = 0
    position_limit_hits: int = 0
    q0: np.ndarray | None = None
    base_positions: np.ndarray | None = None
    base_rotations: np.ndarray | None = None
    reference_positions: np.ndarray | None = None
    statuses: dict[str, int] = field(default_factory=dict)

    @classmethod
    def allocate(
        cls,
        name: str,
        robot: Robot,
        steps: int,
        dt: float,
        horizon: int,
        latency_steps: int,
        velocity_limit: np.ndarray | None = None,
    ) -> RunLog:
        """An empty log for ``steps`` ticks; ``velocity_limit`` is the limit the controller
        runs with (a scenario cap, say), default the robot's."""
        nv = robot.nv
        return cls(
            name=name,
            robot=robot.name,
            dt=dt,
            horizon=horizon,
            latency_steps=latency_steps,
            t=np.arange(steps) * dt,
            q=np.zeros((steps, nv)),
            dq=np.zeros((steps, nv)),
            dq_command=np.zeros((steps, nv)),
            velocity_limit=(
                robot.velocity_limit if velocity_limit is None else velocity_limit
            ).copy(),
            position_error=np.zeros((steps, 3)),
            angle_error=np.zeros(steps),
            ee_position=np.zeros((steps, 3)),
            step_time=np.zeros(steps),
            saturated=np.zeros(steps, dtype=bool),
            fallback=np.zeros(steps, dtype=bool),
        )

    def record(
        self,
        k: int,
        arm: ArmState,
        command: Command,
        elapsed: float,
        T_world_ee: pin.SE3,
        p_ref: np.ndarray,
        R_ref: np.ndarray,
    ) -> None:
        self.q[k] = arm.q
        self.dq[k] = arm.dq
        self.dq_command[k] = command.joint_velocity
        self.step_time[k] = elapsed
        self.saturated[k] = command.saturated
        self.fallback[k] = command.fallback
        self.ee_position[k] = T_world_ee.translation
        self.position_error[k] = p_ref - T_world_ee.translation
        self.angle_error[k] = rotation_angle(R_ref, T_world_ee.rotation)
        key = command.status.split(":")[0]
        self.statuses[key] = self.statuses.get(key, 0) + 1
        self.n = k + 1

    def healthy(self, k: int, threshold: float) -> bool:
        """False (and the run marked diverged) if tick k's error is non-finite or too large."""
        e = self.position_error[k]
        err = math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
        finite = math.isfinite(err) and math.isfinite(float(self.dq_command[k].sum()))
        if finite and err <= threshold:
            return True
        self.diverged = True
        what = "non-finite error or command" if not finite else f"error {err * 1000:.0f} mm"
        self.divergence = (
            f"{what} at t = {self.t[k]:.2f} s exceeds the divergence threshold "
            f"{threshold * 1000:.0f} mm; run stopped"
        )
        logger.warning("run %s diverged: %s", self.name, self.divergence)
        return False

    def finish(self, qp_failures: int, qp_solves: int, forecast_rejections: int = 0) -> None:
        self.qp_failures = int(qp_failures)
        self.qp_solves = int(qp_solves)
        self.forecast_rejections = int(forecast_rejections)

    # ---------------------------------------------------------------- views
    @property
    def position_error_norm(self) -> np.ndarray:
        return np.linalg.norm(self.position_error[: self.n], axis=1)

    def save_npz(self, path: str | Path) -> Path:
        """Write the time series (SI units: s, rad, rad/s, m) to a compressed .npz."""
        path = Path(path)
        n = self.n
        np.savez_compressed(
            path,
            t=self.t[:n],
            q=self.q[:n],
            dq=self.dq[:n],
            dq_command=self.dq_command[:n],
            velocity_limit=self.velocity_limit,
            position_error=self.position_error[:n],
            angle_error=self.angle_error[:n],
            ee_position=self.ee_position[:n],
            step_time=self.step_time[:n],
            saturated=self.saturated[:n],
            fallback=self.fallback[:n],
        )
        return path
