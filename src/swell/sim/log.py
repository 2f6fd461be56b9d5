"""The log of one closed-loop run: every signal a plot or a metric needs, or (for a run too long
to keep) running statistics of them.

By default (``LogConfig()``) a ``RunLog`` preallocates every time series for the whole run. A
summary log (``LogConfig(summary=True)``) holds the time series of the last ``buffer`` ticks
only and folds them, whenever the buffer fills and when the run ends, into a ``RunSummary``:
what ``swell.sim.metrics`` reports, computed as the run goes, in memory that does not grow with
the run (an hour at 1 kHz is 3.6 M ticks: 200 MB per 7-joint signal).

This module holds the log itself (``RunLog``: its arrays, the per-tick ``record``, the views)
and what it keeps (``LogConfig``); a summary's statistics are in ``swell.sim.log_summary``,
built on the running statistics of ``swell.sim.log_stats`` (all re-exported here).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from swell.control.base import ArmState, Command, Diagnostics
from swell.errors import InvalidArgumentError
from swell.robots import Robot
from swell.robots.coordinates import JointCoordinates
from swell.sim.log_stats import LogHistogram, Moments
from swell.sim.log_summary import RunSummary, WindowSummary
from swell.spatial import rotation_angle

if TYPE_CHECKING:
    from swell.sim.plant import Plant

__all__ = ["LogConfig", "LogHistogram", "Moments", "RunLog", "RunSummary", "WindowSummary"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class LogConfig:
    """What the log of a run keeps (``LoopConfig.log``).

    Attributes:
        summary: False: every time series, preallocated for the run (the default). True:
            running statistics only (``RunSummary``, ``swell.sim.log_summary``).
        skip: seconds at the start left out of the summary's error and torque statistics: the
            ``skip`` of ``swell.sim.metrics.run_metrics``, which a summary has to know up front
            (the metrics of a summary log refuse another).
        window: seconds per window of the summary's per-window statistics.
        buffer: ticks of time series a summary log holds between folds.
    """

    summary: bool = False
    skip: float = 0.0
    window: float = 300.0
    buffer: int = 4096

    def __post_init__(self) -> None:
        if not (math.isfinite(self.skip) and self.skip >= 0):
            raise InvalidArgumentError(f"log skip must be >= 0 s, got {self.skip}", "skip")
        if not (math.isfinite(self.window) and self.window > 0):
            raise InvalidArgumentError(f"log window must be > 0 s, got {self.window}", "window")
        if isinstance(self.buffer, bool) or int(self.buffer) != self.buffer or self.buffer < 3:
            raise InvalidArgumentError(
                f"log buffer must be an integer >= 3 ticks, got {self.buffer!r}", "buffer"
            )


@dataclass
class RunLog:
    """Time series of a run (n control ticks), world-frame errors, and run-level facts.

    Arrays are preallocated for the planned length; ``n`` is how many ticks actually ran (fewer if
    the run diverged and stopped). A summary log (``LogConfig``) holds the last ticks only, from
    tick ``offset``, and keeps its statistics in ``summary``.

    ``q`` and ``q0`` are joint positions, one per joint (``nv`` columns, like ``dq`` and the
    limits ``lower``, ``upper``): the configuration itself for revolute and prismatic joints, a
    continuous joint's angle atan2(sin, cos) in (-pi, pi] where Pinocchio's configuration holds
    (cos, sin) (``Robot.joint_positions``). ``Robot.configuration`` turns a row back into the
    configuration q, e.g. for forward kinematics.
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
    variance_weighted: int = 0
    damped_steps: int = 0  # ticks the controller damped its J^+ near a singularity
    invalid_inputs: int = 0  # ticks with a bad input value, answered by the safe command
    safe_commands: int = 0  # ticks answered by the controller's safe command
    sensing: dict | None = None  # what the base sensing reports (swell.sim.sensing), if any
    position_limit_hits: int = 0
    q0: np.ndarray | None = None
    base_positions: np.ndarray | None = None
    base_rotations: np.ndarray | None = None
    reference_positions: np.ndarray | None = None
    statuses: dict[str, int] = field(default_factory=dict)
    # torque-level runs (Chapter 5) only; None for kinematic runs
    tau_command: np.ndarray | None = None  # (n, nv) what the controller asked for (N m)
    tau_applied: np.ndarray | None = None  # (n, nv) what the plant applied, within limits
    effort_limit: np.ndarray | None = None  # (nv,)
    torque_clipped: np.ndarray | None = None  # (n,) bool: controller or plant clipped
    gravity_change: np.ndarray | None = None  # (n, 3) PJTM's Delta g (Eq. 5.17), base frame
    plant_torque_clips: int = 0
    controller_torque_clips: int = 0
    lower: np.ndarray | None = None  # (nv,) joint position limits
    upper: np.ndarray | None = None
    # how the robot's configurations map to the logged joint positions; None: they are the same
    coordinates: JointCoordinates | None = field(default=None, repr=False)
    # a summary log (LogConfig(summary=True)): the statistics, and the tick of buffer row 0
    summary: RunSummary | None = None
    offset: int = 0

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
        config: LogConfig | None = None,
    ) -> RunLog:
        """An empty log for ``steps`` ticks; ``velocity_limit`` is the limit the controller
        runs with (a scenario cap, say), default the robot's. A summary ``config`` allocates
        its buffer only (``LogConfig``)."""
        nv = robot.nv
        limit = (robot.velocity_limit if velocity_limit is None else velocity_limit).copy()
        summary = None
        if config is not None and config.summary:
            steps = min(steps, config.buffer)
            summary = RunSummary(config, dt, limit, robot.lower.copy(), robot.upper.copy())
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
            velocity_limit=limit,
            position_error=np.zeros((steps, 3)),
            angle_error=np.zeros(steps),
            ee_position=np.zeros((steps, 3)),
            step_time=np.zeros(steps),
            saturated=np.zeros(steps, dtype=bool),
            fallback=np.zeros(steps, dtype=bool),
            summary=summary,
            coordinates=None if robot.coordinates.trivial else robot.coordinates,
        )

    def allocate_torque(self, effort_limit: np.ndarray) -> None:
        """Add the torque series of a torque-level run (Chapter 5) to an allocated log."""
        steps, nv = self.q.shape
        self.tau_command = np.zeros((steps, nv))
        self.tau_applied = np.zeros((steps, nv))
        self.effort_limit = np.asarray(effort_limit, dtype=float).copy()
        self.torque_clipped = np.zeros(steps, dtype=bool)
        self.gravity_change = np.zeros((steps, 3))
        if self.summary is not None:
            self.summary.effort_limit = self.effort_limit

    def record_torque(
        self,
        k: int,
        commanded: np.ndarray,
        applied: np.ndarray,
        clipped: bool,
        gravity_change: np.ndarray | None = None,
    ) -> None:
        """Log tick ``k``'s torques (after ``record`` of the same tick)."""
        k -= self.offset
        self.tau_command[k] = commanded
        self.tau_applied[k] = applied
        self.torque_clipped[k] = clipped
        if gravity_change is not None:
            self.gravity_change[k] = gravity_change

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
        """Log tick ``k`` (a summary log first folds a full buffer into its statistics)."""
        self.n = k + 1
        if self.summary is not None and k - self.offset == self.q.shape[0]:
            self.fold()
        k -= self.offset
        self.q[k] = arm.q if self.coordinates is None else self.coordinates.positions(arm.q)
        self.dq[k] = arm.dq
        self.dq_command[k] = command.joint_velocity
        self.step_time[k] = elapsed
        self.saturated[k] = command.saturated
        self.fallback[k] = command.fallback
        self.ee_position[k] = p_world_ee = T_world_ee.translation  # read once: a new array
        self.position_error[k] = p_ref - p_world_ee
        self.angle_error[k] = rotation_angle(R_ref, T_world_ee.rotation)
        key = command.status.partition(":")[0]
        self.statuses[key] = self.statuses.get(key, 0) + 1

    def fold(self) -> None:
        """Fold the buffered ticks of a summary log into its statistics and empty the
        buffer."""
        count = min(self.n - self.offset, self.q.shape[0])
        self.summary.fold(self.offset, self, count)
        self.offset += count

    def healthy(self, k: int, threshold: float) -> bool:
        """False (and the run marked diverged) if tick k's error is non-finite or too large."""
        e0, e1, e2 = self.position_error[k - self.offset].tolist()
        err = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
        finite = math.isfinite(err + sum(self.dq_command[k - self.offset].tolist()))  # NaN, inf
        if finite and err <= threshold:
            return True
        self.diverged = True
        what = "non-finite error or command" if not finite else f"error {err * 1000:.0f} mm"
        self.divergence = (
            f"{what} at t = {k * self.dt:.2f} s exceeds the divergence threshold "
            f"{threshold * 1000:.0f} mm; run stopped"
        )
        logger.warning("run %s diverged: %s", self.name, self.divergence)
        return False

    def stop(self, k: int, reason: str) -> None:
        """Mark the run diverged at tick ``k`` (not logged: the run stopped before it)."""
        self.diverged = True
        self.divergence = f"{reason} at t = {k * self.dt:.2f} s; run stopped"
        logger.warning("run %s stopped: %s", self.name, self.divergence)

    def finish(self, diagnostics: Diagnostics, plant: Plant) -> None:
        """Copy the run-level counts of the controller's diagnostics and the plant (and fold
        what a summary log still buffers)."""
        if self.summary is not None and self.n > self.offset:
            self.fold()
        self.qp_failures = int(diagnostics.qp_failures)
        self.qp_solves = int(diagnostics.qp_solves)
        self.forecast_rejections = int(diagnostics.forecast_rejections)
        self.variance_weighted = int(diagnostics.variance_weighted)
        self.damped_steps = int(diagnostics.damped_steps)
        self.invalid_inputs = int(diagnostics.invalid_inputs)
        self.safe_commands = int(diagnostics.safe_commands)
        self.controller_torque_clips = int(diagnostics.torque_clips)
        self.position_limit_hits = int(plant.limit_hits)
        self.plant_torque_clips = int(plant.torque_clips)

    # ---------------------------------------------------------------- views
    def _series(self) -> None:
        if self.summary is not None:
            raise InvalidArgumentError(
                f"run {self.name!r} kept a summary, not its time series (LogConfig.summary)",
                "log",
            )

    @property
    def position_error_norm(self) -> np.ndarray:
        self._series()
        return np.linalg.norm(self.position_error[: self.n], axis=1)

    def arrays(self) -> dict[str, np.ndarray]:
        """Every time series trimmed to the ``n`` ticks that ran (SI units: s, rad, rad/s, m, N m).

        Keys: ``t``, ``q``, ``dq``, ``dq_command``, ``velocity_limit`` (nv,), ``position_error``,
        ``angle_error``, ``ee_position``, ``step_time``, ``saturated``, ``fallback``; the torque
        series of ``torque_arrays`` for a torque-level run; ``base_position`` (n, 3),
        ``base_rotation`` (n, 3, 3) and ``reference_position`` (n, 3), world frame, when the
        base motion and the task were logged (what the 3-D view, ``swell.report.view``, draws).
        The one export of a log: ``save_npz`` writes it, and so does the report's
        ``timeseries.npz``. A summary log has none (``InvalidArgumentError``).
        """
        self._series()
        n = self.n
        out = {
            "t": self.t[:n],
            "q": self.q[:n],
            "dq": self.dq[:n],
            "dq_command": self.dq_command[:n],
            "velocity_limit": self.velocity_limit,
            "position_error": self.position_error[:n],
            "angle_error": self.angle_error[:n],
            "ee_position": self.ee_position[:n],
            "step_time": self.step_time[:n],
            "saturated": self.saturated[:n],
            "fallback": self.fallback[:n],
            **self.torque_arrays(),
        }
        if self.base_positions is not None:
            out["base_position"] = self.base_positions[:n]
        if self.base_rotations is not None:
            out["base_rotation"] = self.base_rotations[:n]
        if self.reference_positions is not None:
            out["reference_position"] = self.reference_positions[:n]
        return out

    def save_npz(self, path: str | Path) -> Path:
        """Write ``arrays()`` to a compressed .npz."""
        path = Path(path)
        np.savez_compressed(path, **self.arrays())
        return path

    def torque_arrays(self) -> dict[str, np.ndarray]:
        """The torque series (N m) of a torque-level run, trimmed to ``n``; empty otherwise."""
        if self.tau_applied is None:
            return {}
        self._series()
        n = self.n
        return {
            "tau_command": self.tau_command[:n],
            "tau_applied": self.tau_applied[:n],
            "effort_limit": self.effort_limit,
            "torque_clipped": self.torque_clipped[:n],
            "gravity_change": self.gravity_change[:n],
        }
