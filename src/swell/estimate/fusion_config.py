"""The configuration and the reports of :class:`~swell.estimate.imu_fusion.ImuFusion`: its noise
model, priors, buffer and gate (``ImuFusionConfig``, with the constructor matched to an IMU's
datasheet figures), what it did with its inputs (``FusionCounters``, ``FixStatus``) and its bias
estimate (``ImuBiases``). The filter itself is in :mod:`swell.estimate.imu_fusion`.

**Bias model.** White noise plus a random walk per bias. A Gauss-Markov bias with instability
``sigma_b`` and correlation time ``tau`` (``db = -b / tau dt + w``) has stationary variance
``sigma_b^2`` and driving density ``sigma_b sqrt(2 / tau)``; over intervals short against
``tau`` (the filter sees the bias through fixes every 10-200 ms) it is a random walk of that
density, and over longer ones the random walk over-states the drift (conservative). That is the
equivalence :meth:`ImuFusionConfig.from_imu_noise` uses when given an instability.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from swell.errors import InvalidArgumentError
from swell.gravity import GRAVITY_ACCELERATION, STANDARD_GRAVITY

__all__ = ["FixStatus", "FusionCounters", "ImuBiases", "ImuFusionConfig"]


@dataclass(frozen=True)
class ImuFusionConfig:
    """Noise model, priors, fix defaults, buffer and gate of :class:`ImuFusion` (SI units).

    Attributes:
        gyro_noise_density: white gyro noise (rad/s/sqrt(Hz)).
        accel_noise_density: white accelerometer noise (m/s^2/sqrt(Hz)).
        gyro_bias_random_walk: gyro bias random walk (rad/s/sqrt(s)).
        accel_bias_random_walk: accelerometer bias random walk (m/s^2/sqrt(s)).
        initial_velocity_std: velocity prior at initialisation (m/s; velocity starts at zero).
        initial_gyro_bias_std: gyro bias prior (rad/s; the bias starts at zero).
        initial_accel_bias_std: accelerometer bias prior (m/s^2).
        fix_position_std: fix position noise when a fix brings no covariance (m).
        fix_attitude_std: fix attitude noise when a fix brings no covariance (rad).
        buffer_duration: how far back a late fix can be applied (s).
        gate_probability: chi-square gate on a fix's normalised innovation (a fix beyond this
            quantile of chi2(3 or 6) is an outlier); None disables the gate.
        angular_acceleration_window: span of the gyro fit for angular acceleration (s).
        imu_gap: an interval between IMU samples longer than this (s) is an outage (the IMU
            lost, or frozen and dropped by a guard): the readings either side do not measure the
            motion across it, so its propagation adds the unmeasured motion below (and a
            prediction that far past the newest sample does too). Counted in ``imu_gaps``. A
            fix stamped more than this after the newest IMU sample is applied at once instead of
            waiting for the IMU (``fixes_during_outage``): at a node carrying the newest
            readings held, which the next IMU sample then propagates from.
        gap_acceleration_std: the platform's acceleration over an outage, as far as the filter
            knows (m/s^2; wave-excited platforms reach 1-3 m/s^2).
        gap_rate_std: its angular rate over an outage (rad/s).
        gravity: gravity in the world frame (m/s^2).
    """

    gyro_noise_density: float = math.radians(0.01)
    accel_noise_density: float = 150e-6 * GRAVITY_ACCELERATION
    gyro_bias_random_walk: float = 1e-4
    accel_bias_random_walk: float = 1e-3
    initial_velocity_std: float = 1.0
    initial_gyro_bias_std: float = math.radians(0.5)
    initial_accel_bias_std: float = 0.1
    fix_position_std: float = 0.01
    fix_attitude_std: float = math.radians(0.5)
    buffer_duration: float = 1.0
    gate_probability: float | None = 0.9999
    angular_acceleration_window: float = 0.05
    imu_gap: float = 0.05
    gap_acceleration_std: float = 2.0
    gap_rate_std: float = 0.5
    gravity: tuple[float, float, float] = tuple(STANDARD_GRAVITY)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        non_negative = (
            "gyro_noise_density",
            "accel_noise_density",
            "gyro_bias_random_walk",
            "accel_bias_random_walk",
            "initial_velocity_std",
            "initial_gyro_bias_std",
            "initial_accel_bias_std",
            "gap_acceleration_std",
            "gap_rate_std",
        )
        for name in non_negative:
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise InvalidArgumentError(
                    f"ImuFusionConfig.{name} must be finite and >= 0, got {value}", name=name
                )
        for name in (
            "fix_position_std",
            "fix_attitude_std",
            "buffer_duration",
            "angular_acceleration_window",
            "imu_gap",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise InvalidArgumentError(
                    f"ImuFusionConfig.{name} must be finite and > 0, got {value}", name=name
                )
        p = self.gate_probability
        if p is not None and not (0.0 < p < 1.0):
            raise InvalidArgumentError(
                f"ImuFusionConfig.gate_probability must be in (0, 1) or None, got {p}",
                name="gate_probability",
            )
        g = np.asarray(self.gravity, dtype=float)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise InvalidArgumentError(
                f"ImuFusionConfig.gravity must be 3 finite numbers, got {self.gravity}",
                name="gravity",
            )
        object.__setattr__(self, "gravity", tuple(float(v) for v in g))

    @classmethod
    def from_imu_noise(
        cls,
        noise: object,
        *,
        gyro_bias_random_walk: float | None = None,
        accel_bias_random_walk: float | None = None,
        gyro_bias_instability: float | None = None,
        accel_bias_instability: float | None = None,
        bias_correlation_time: float = 100.0,
        **overrides: object,
    ) -> ImuFusionConfig:
        """A config matched to a sensor: the white-noise densities of ``noise`` (an
        :class:`~swell.motion.imu.ImuNoise`), and the bias drift as a random walk, given
        directly or from a Gauss-Markov instability ``sigma_b`` and ``bias_correlation_time``
        ``tau`` as ``sigma_b sqrt(2 / tau)`` (module docstring). ``overrides`` set any other
        field. A density of zero in ``noise`` (a perfect simulated sensor) is kept: the filter
        then trusts that channel fully.
        """
        if not (math.isfinite(bias_correlation_time) and bias_correlation_time > 0):
            raise InvalidArgumentError(
                f"bias_correlation_time must be positive seconds, got {bias_correlation_time}",
                name="bias_correlation_time",
            )
        fields: dict[str, object] = {
            "gyro_noise_density": float(noise.gyro_noise_density),
            "accel_noise_density": float(noise.accel_noise_density),
        }
        scale = math.sqrt(2.0 / bias_correlation_time)
        for prefix, walk, instability in (
            ("gyro", gyro_bias_random_walk, gyro_bias_instability),
            ("accel", accel_bias_random_walk, accel_bias_instability),
        ):
            if walk is not None and instability is not None:
                raise InvalidArgumentError(
                    f"give {prefix}_bias_random_walk or {prefix}_bias_instability, not both",
                    name=f"{prefix}_bias_random_walk",
                )
            if walk is not None:
                fields[f"{prefix}_bias_random_walk"] = float(walk)
            elif instability is not None:
                fields[f"{prefix}_bias_random_walk"] = float(instability) * scale
        fields.update(overrides)
        return cls(**fields)  # type: ignore[arg-type]


@dataclass(frozen=True)
class FusionCounters:
    """What happened to the inputs so far (a snapshot; read ``ImuFusion.counters``).

    ``fixes_applied`` and ``fixes_outliers`` are the current decisions on every fix received:
    a replay after a late fix re-gates the later fixes, and the counts follow. ``fixes_late``
    counts fixes stamped before the newest IMU sample when they arrived (applied by replay),
    ``fixes_out_of_order`` those stamped before an earlier-received fix.
    """

    imu_samples: int = 0
    imu_invalid: int = 0
    fixes_received: int = 0
    fixes_applied: int = 0
    fixes_late: int = 0
    fixes_out_of_order: int = 0
    fixes_too_old: int = 0
    fixes_outliers: int = 0
    fixes_invalid: int = 0
    fixes_before_ready: int = 0
    fixes_waiting: int = 0
    replayed_samples: int = 0
    imu_gaps: int = 0
    fixes_during_outage: int = 0


class FixStatus(enum.Enum):
    """What :meth:`ImuFusion.add_fix` did with a fix when it arrived."""

    APPLIED = "applied"
    OUTLIER = "outlier"  # failed the gate (or its innovation covariance was not positive)
    WAITING = "waiting"  # stamped after the newest IMU sample: applied when it is passed
    INITIALIZED = "initialized"  # the filter started from this fix
    TOO_OLD = "too_old"
    INVALID = "invalid"
    BEFORE_READY = "before_ready"  # position-only, before the filter has an attitude


@dataclass(frozen=True)
class ImuBiases:
    """Estimated IMU biases (base frame) and their standard deviations."""

    accel: np.ndarray
    gyro: np.ndarray
    accel_std: np.ndarray
    gyro_std: np.ndarray
