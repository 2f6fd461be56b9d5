"""The base as the controller sees it: the true base motion, late and noisy.

The base sensor samples at the control rate and gives a ``BaseMotionMeasurement``: the base
pose, its twist and its acceleration (world frame). Latency is a whole number of control steps (the
requested latency is rounded to the nearest step; ``latency_steps`` says what was used). Noise is
white and Gaussian, from a seeded generator: position (m RMS per axis), orientation (rad RMS per
axis, applied as a small rotation in the base frame), and the base twist (m/s and rad/s RMS per
axis), which a velocity sensor (an IMU with a DVL, say) would give.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation

from swell.control.acceleration import BaseMotionMeasurement
from swell.robots.validation import check_nonnegative_fields


@dataclass(frozen=True)
class SensorConfig:
    """Latency (s) and white-noise levels of the base pose and twist measurement."""

    latency: float = 0.0
    position_noise: float = 0.0
    angle_noise: float = 0.0
    linear_velocity_noise: float = 0.0
    angular_velocity_noise: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        check_nonnegative_fields(self, "sensor")

    @property
    def noisy(self) -> bool:
        return any(
            (
                self.position_noise,
                self.angle_noise,
                self.linear_velocity_noise,
                self.angular_velocity_noise,
            )
        )


class BaseSensor:
    """Measured base pose, twist and acceleration at each control tick, from the true samples.

    Args:
        positions, rotations, twists: true base motion at the control ticks (world frame),
            covering the ticks the run will ask for.
        dt: control period (s).
        config: latency and noise.
        accelerations: true base accelerations at the ticks (world frame), or None (the
            measurement then carries no acceleration).
    """

    def __init__(
        self,
        positions: np.ndarray,
        rotations: np.ndarray,
        twists: np.ndarray,
        dt: float,
        config: SensorConfig,
        accelerations: np.ndarray | None = None,
    ) -> None:
        self.config = config
        self.latency_steps = int(round(config.latency / dt))
        rng = np.random.default_rng(config.seed)
        n = len(positions)
        self.positions = positions + config.position_noise * rng.standard_normal((n, 3))
        tilt = config.angle_noise * rng.standard_normal((n, 3))
        self.rotations = np.array([rotations[k] @ pin.exp3(tilt[k]) for k in range(n)])
        noise = np.concatenate(
            (
                config.linear_velocity_noise * rng.standard_normal((n, 3)),
                config.angular_velocity_noise * rng.standard_normal((n, 3)),
            ),
            axis=1,
        )
        self.twists = twists + noise
        self.accelerations = accelerations
        # built once: the loop asks for one per tick
        self._poses = [pin.SE3(R, p) for R, p in zip(self.rotations, self.positions, strict=True)]
        self.quaternions = Rotation.from_matrix(self.rotations).as_quat()  # x, y, z, w

    def sample_index(self, tick: int) -> int:
        """Index of the true sample that the measurement at ``tick`` shows (latency applied,
        held at the first sample before the record starts)."""
        return max(tick - self.latency_steps, 0)

    def measure(self, tick: int) -> BaseMotionMeasurement:
        """The base as measured at ``tick``: the truth ``latency_steps`` earlier (held at the
        first sample before the record starts), plus noise. Its arrays are the sensor's own:
        treat them as read-only."""
        k = max(tick - self.latency_steps, 0)
        acc = None if self.accelerations is None else self.accelerations[k]
        return BaseMotionMeasurement(self._poses[k], self.twists[k], acc)
