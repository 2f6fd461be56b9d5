"""IMU samples in the base frame, and their synthesis from a base trajectory.

Sensor model (strapdown IMU rigidly fixed at the base origin, axes along the base frame):

- gyro: ``omega_B = R^T omega_world`` (rad/s),
- accelerometer: specific force ``f_B = R^T (p_ddot - g_world)`` (m/s^2) with
  ``g_world = (0, 0, -9.80665)``, so a level platform at rest reads ``(0, 0, +9.80665)``.

The thesis's vehicles logged IMU data at 50 Hz, linear motion in m/s^2 and angular motion in
rad/s (Section 3.1.1); :func:`synthesize_imu` produces that, with optional white noise and bias.
The way back, IMU samples to attitude and band-limited position (Section 5.4.1), is
:mod:`swell.motion.imu_trajectory`.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from swell.errors import InvalidArgumentError, MotionDataError
from swell.motion.npz import read_npz, write_npz
from swell.motion.trajectory import GRAVITY, BaseTrajectory
from swell.motion.validation import require_finite, require_increasing
from swell.spatial import quaternion_continuity

__all__ = ["IMU_UNITS", "ImuNoise", "ImuSeries", "synthesize_imu"]

IMU_UNITS: dict[str, str] = {
    "t": "s",
    "angular_velocity": "rad/s, base frame",
    "specific_force": "m/s^2, base frame, gravity included (reads +9.80665 on z when level)",
    "orientation": "unitless (x, y, z, w), R_world_base",
}
FILE_FORMAT = "swell.ImuSeries"
FILE_VERSION = 1
IMU_CHANNELS: tuple[str, ...] = ("wx", "wy", "wz", "fx", "fy", "fz")


@dataclasses.dataclass(frozen=True, eq=False)
class ImuSeries:
    """IMU samples in the base (sensor) frame.

    ``angular_velocity`` (N, 3) rad/s, ``specific_force`` (N, 3) m/s^2 (gravity included),
    optional ``orientation`` (N, 4) quaternions (x, y, z, w) if the sensor reports one.
    File format (``save``/``load``): ``.npz`` with those arrays, ``format`` =
    ``"swell.ImuSeries"``, ``version``, ``units_json`` and ``metadata_json``.
    """

    t: np.ndarray
    angular_velocity: np.ndarray
    specific_force: np.ndarray
    orientation: np.ndarray | None = None
    metadata: dict = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        t = np.array(self.t, dtype=np.float64, copy=True)
        if t.ndim != 1 or t.size < 2:
            raise MotionDataError(
                f"an ImuSeries needs a 1-D time array of >= 2 samples, got {t.shape}",
                source="ImuSeries",
            )
        arrays = {"t": t}
        for name in ("angular_velocity", "specific_force", "orientation"):
            value = getattr(self, name)
            if value is None:
                continue
            width = 4 if name == "orientation" else 3
            arr = np.array(value, dtype=np.float64, copy=True)
            if arr.shape != (t.size, width):
                raise InvalidArgumentError(
                    f"{name} must have shape ({t.size}, {width}), got {arr.shape}", name=name
                )
            require_finite(arr, [f"{name}[{j}]" for j in range(width)], t=t, source="ImuSeries")
            arrays[name] = arr
        require_finite(t, ["t"], source="ImuSeries")
        require_increasing(t, source="ImuSeries")
        if "orientation" in arrays:
            q = arrays["orientation"]
            arrays["orientation"] = quaternion_continuity(q / np.linalg.norm(q, axis=1)[:, None])
        meta = dict(self.metadata)
        meta.setdefault("units", dict(IMU_UNITS))
        meta.setdefault("policies", [])
        for name, arr in arrays.items():
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "metadata", meta)

    def __len__(self) -> int:
        return int(self.t.size)

    @property
    def rate(self) -> float:
        """Nominal sampling rate (Hz), 1 / median interval."""
        return float(1.0 / np.median(np.diff(self.t)))

    @property
    def duration(self) -> float:
        """Time span in seconds."""
        return float(self.t[-1] - self.t[0])

    def channels(self) -> dict[str, np.ndarray]:
        """1-D series: ``wx, wy, wz`` (rad/s) and ``fx, fy, fz`` (m/s^2), base frame."""
        data = np.column_stack([self.angular_velocity, self.specific_force])
        return {k: data[:, j].copy() for j, k in enumerate(IMU_CHANNELS)}

    def slice(self, t0: float, t1: float) -> ImuSeries:
        """Samples with ``t0 <= t <= t1``."""
        m = (self.t >= t0) & (self.t <= t1)
        if m.sum() < 2:
            raise InvalidArgumentError(
                f"slice [{t0}, {t1}] s keeps fewer than 2 IMU samples", name="t0"
            )
        return ImuSeries(
            self.t[m],
            self.angular_velocity[m],
            self.specific_force[m],
            None if self.orientation is None else self.orientation[m],
            dict(self.metadata),
        )

    def to_trajectory(self, **options: Any) -> BaseTrajectory:
        """Attitude and band-limited position; see
        :func:`~swell.motion.imu_trajectory.imu_to_trajectory`."""
        from swell.motion.imu_trajectory import imu_to_trajectory

        return imu_to_trajectory(self, **options)

    def save(self, path: str | Path) -> Path:
        """Write to ``.npz`` (see class docstring)."""
        arrays = {"t": self.t, "angular_velocity": self.angular_velocity}
        arrays["specific_force"] = self.specific_force
        if self.orientation is not None:
            arrays["orientation"] = self.orientation
        return write_npz(path, FILE_FORMAT, FILE_VERSION, IMU_UNITS, self.metadata, arrays)

    @classmethod
    def load(cls, path: str | Path) -> ImuSeries:
        """Read a file written by :meth:`save`; validates format, version and units."""
        arrays, metadata = read_npz(path, FILE_FORMAT, FILE_VERSION, IMU_UNITS)
        return cls(**arrays, metadata=metadata)

    def __repr__(self) -> str:
        return (
            f"ImuSeries(n={len(self)}, t=[{self.t[0]:.3f}, {self.t[-1]:.3f}] s, "
            f"rate~{self.rate:.3g} Hz)"
        )


# ---------------------------------------------------------------------------- synthesis
@dataclasses.dataclass(frozen=True)
class ImuNoise:
    """White noise and constant bias of a simulated IMU.

    Densities are per root hertz (the per-sample standard deviation is ``density * sqrt(rate)``).
    Biases are constant vectors in the sensor frame. :meth:`consumer_mems` gives the figures of a
    typical uncalibrated consumer MEMS part.
    """

    gyro_noise_density: float = 0.0  # rad/s/sqrt(Hz)
    accel_noise_density: float = 0.0  # m/s^2/sqrt(Hz)
    gyro_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)  # rad/s
    accel_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m/s^2

    @classmethod
    def consumer_mems(cls) -> ImuNoise:
        """0.01 deg/s/rtHz and 150 ug/rtHz noise, 0.3 deg/s gyro and 0.05 m/s^2 accel bias."""
        return cls(
            gyro_noise_density=np.radians(0.01),
            accel_noise_density=150e-6 * GRAVITY,
            gyro_bias=tuple(np.radians([0.3, -0.2, 0.25])),
            accel_bias=(0.05, -0.04, 0.03),
        )


def synthesize_imu(
    trajectory: BaseTrajectory,
    rate: float | None = 50.0,
    noise: ImuNoise | None = None,
    seed: int = 0,
) -> ImuSeries:
    """IMU samples (body-frame angular rate and specific force) of a base trajectory.

    ``rate`` Hz (None: the trajectory's own samples; the thesis used 50 Hz, Section 3.1.1).
    The trajectory is sampled with :meth:`BaseTrajectory.sample`; ``noise`` adds white noise and
    bias (seeded by ``seed``). The true orientation is not included (a real IMU reports none
    unless it runs its own filter); compare against the trajectory instead.
    """
    traj = trajectory if rate is None else trajectory.resample(rate)
    rt = np.transpose(traj.rotation, (0, 2, 1))
    omega_b = np.einsum("nij,nj->ni", rt, traj.twist_world[:, 3:])
    accel = traj.acceleration_world[:, :3] + np.array([0.0, 0.0, GRAVITY])
    f_b = np.einsum("nij,nj->ni", rt, accel)
    meta: dict[str, Any] = {
        "source": "swell.motion.imu.synthesize_imu",
        "trajectory_source": trajectory.metadata.get("source"),
        "rate": traj.rate,
        "noise": None,
    }
    if noise is not None:
        rng = np.random.default_rng(seed)
        fs = traj.rate
        omega_b = (
            omega_b
            + np.asarray(noise.gyro_bias)
            + rng.normal(0.0, noise.gyro_noise_density * np.sqrt(fs), omega_b.shape)
        )
        f_b = (
            f_b
            + np.asarray(noise.accel_bias)
            + rng.normal(0.0, noise.accel_noise_density * np.sqrt(fs), f_b.shape)
        )
        meta["noise"] = dataclasses.asdict(noise) | {"seed": int(seed)}
    return ImuSeries(t=traj.t, angular_velocity=omega_b, specific_force=f_b, metadata=meta)
