"""BaseTrajectory: time-indexed pose, twist and acceleration of a manipulator's base.

Frames and conventions (DESIGN.md): world {I} is inertial with z up, base {B} is the frame the
arm is mounted on. ``position`` is ``p_world_base`` (m), ``quaternion`` is ``R_world_base`` in
(x, y, z, w) order (Pinocchio's), twists are (linear; angular), linear part first.

- ``twist_world``: [dp/dt; omega], both expressed in world.
- ``acceleration_world``: d/dt of ``twist_world``: [d^2p/dt^2 (classical acceleration of the
  base origin); d omega/dt], expressed in world.
- ``twist_body`` / ``acceleration_body``: the same vectors expressed in the base frame
  (``R^T v``); this is *not* Pinocchio's spatial acceleration. For a Pinocchio free-flyer use
  :attr:`BaseTrajectory.freeflyer_q`, :attr:`~BaseTrajectory.freeflyer_v`,
  :attr:`~BaseTrajectory.freeflyer_a`, which follow Pinocchio's LOCAL convention.

The thesis builds the base transform from position and Euler angles (Eq. 3.1) and the gravity
vector in the base frame from it (Eqs. 3.2-3.3, :attr:`BaseTrajectory.gravity_base`).

File format (``save``/``load``, :mod:`swell.motion.npz`): an uncompressed NumPy ``.npz`` with
arrays ``t`` (N,) s, ``position`` (N,3) m, ``quaternion`` (N,4) xyzw, ``twist_world`` (N,6)
[m/s, rad/s], ``acceleration_world`` (N,6) [m/s^2, rad/s^2], a string ``format`` =
``"swell.BaseTrajectory"``, an int ``version`` = 1, and JSON strings ``units_json`` and
``metadata_json``. No pickles.
"""

from __future__ import annotations

import dataclasses
from functools import cached_property
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pinocchio as pin
from scipy.interpolate import CubicSpline, make_smoothing_spline
from scipy.spatial.transform import Rotation, Slerp

from swell.errors import InvalidArgumentError, MotionDataError
from swell.gravity import GRAVITY_ACCELERATION
from swell.motion.kinematics import angular_acceleration_from_rpy, angular_velocity_from_rpy
from swell.motion.npz import read_npz, write_npz
from swell.motion.validation import location, require_finite, require_increasing
from swell.spatial import quaternion_continuity, quaternion_to_rpy, rpy_to_quaternion

__all__ = ["DOF_NAMES", "GRAVITY", "UNITS", "BaseTrajectory"]

DOF_NAMES: tuple[str, ...] = ("x", "y", "z", "roll", "pitch", "yaw")
GRAVITY: float = GRAVITY_ACCELERATION  # m/s^2 (swell.gravity); world z is up, g = (0, 0, -GRAVITY)
UNITS: dict[str, str] = {
    "t": "s",
    "position": "m",
    "quaternion": "unitless (x, y, z, w), R_world_base",
    "twist_world": "[m/s, m/s, m/s, rad/s, rad/s, rad/s] world frame",
    "acceleration_world": "[m/s^2 x3, rad/s^2 x3] world frame",
}
FILE_FORMAT = "swell.BaseTrajectory"
FILE_VERSION = 1
_ARRAYS = ("t", "position", "quaternion", "twist_world", "acceleration_world")


def _as_array(name: str, value: Any, shape_tail: tuple[int, ...], n: int | None) -> np.ndarray:
    arr = np.array(value, dtype=np.float64, copy=True)
    if arr.ndim != 1 + len(shape_tail) or arr.shape[1:] != shape_tail:
        raise InvalidArgumentError(
            f"{name} must have shape (N, {', '.join(map(str, shape_tail))}), got {arr.shape}",
            name=name,
        )
    if n is not None and arr.shape[0] != n:
        raise InvalidArgumentError(f"{name} has {arr.shape[0]} samples but t has {n}", name=name)
    return arr


def _hermite(s: np.ndarray, h: np.ndarray, y0, d0, y1, d1) -> np.ndarray:
    """Cubic Hermite interpolation between (y0, d0) and (y1, d1) at s in [0, 1]."""
    s2, s3 = s * s, s * s * s
    h00 = 2 * s3 - 3 * s2 + 1
    h10 = s3 - 2 * s2 + s
    h01 = -2 * s3 + 3 * s2
    h11 = s3 - s2
    hh = h[:, None]
    return h00[:, None] * y0 + h10[:, None] * hh * d0 + h01[:, None] * y1 + h11[:, None] * hh * d1


@dataclasses.dataclass(frozen=True, eq=False)
class BaseTrajectory:
    """Base motion sampled at times ``t``: pose, twist and acceleration, mutually consistent.

    Arrays are float64 and read-only. Construct directly when all quantities are known (the
    sea-state generator does, with analytic derivatives), or with :meth:`from_poses` when only
    poses are measured (derivatives are then estimated and flagged in ``metadata``).

    ``metadata`` keys used across swell: ``source`` (str), ``units`` (dict), ``measured_dofs``
    (list of DOF names that carry information; the others are zero by construction),
    ``derivatives`` (how twist/acceleration were obtained), ``policies`` (list of reports of
    every policy applied to the data: gaps, drops, resampling, unit conversions).
    """

    t: np.ndarray
    position: np.ndarray
    quaternion: np.ndarray
    twist_world: np.ndarray
    acceleration_world: np.ndarray
    metadata: dict = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        t = np.array(self.t, dtype=np.float64, copy=True)
        if t.ndim != 1:
            raise InvalidArgumentError(f"t must be 1-D, got shape {t.shape}", name="t")
        if t.size < 2:
            raise MotionDataError(
                f"a BaseTrajectory needs at least 2 samples, got {t.size}", source="BaseTrajectory"
            )
        n = t.size
        position = _as_array("position", self.position, (3,), n)
        quaternion = _as_array("quaternion", self.quaternion, (4,), n)
        twist = _as_array("twist_world", self.twist_world, (6,), n)
        accel = _as_array("acceleration_world", self.acceleration_world, (6,), n)
        require_finite(t, ["t"], source="BaseTrajectory")
        require_increasing(t, source="BaseTrajectory")
        for name, arr in (
            ("position", position),
            ("quaternion", quaternion),
            ("twist_world", twist),
            ("acceleration_world", accel),
        ):
            cols = [f"{name}[{j}]" for j in range(arr.shape[1])]
            require_finite(arr, cols, t=t, source="BaseTrajectory")
        norms = np.linalg.norm(quaternion, axis=1)
        bad = np.flatnonzero(np.abs(norms - 1.0) > 1e-6)
        if bad.size:
            i = bad[0]
            raise MotionDataError(
                f"quaternion at sample {i} (t = {t[i]:.6g} s) has norm {norms[i]:.6g}, expected "
                "a unit quaternion (x, y, z, w)",
                **location(i, t, None, "BaseTrajectory"),
            )
        if np.any(np.abs(norms - 1.0) > 1e-12):  # else already unit: keep the bits as given
            quaternion = quaternion / norms[:, None]
        quaternion = quaternion_continuity(quaternion)
        meta = dict(self.metadata)
        meta.setdefault("units", dict(UNITS))
        meta.setdefault("measured_dofs", list(DOF_NAMES))
        meta.setdefault("policies", [])
        for name, arr in (
            ("t", t),
            ("position", position),
            ("quaternion", quaternion),
            ("twist_world", twist),
            ("acceleration_world", accel),
        ):
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "metadata", meta)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_poses(
        cls,
        t: np.ndarray,
        position: np.ndarray,
        orientation: np.ndarray,
        *,
        orientation_format: Literal["quaternion", "rpy"] = "quaternion",
        derivatives: Literal["cubic", "smoothing"] = "cubic",
        cutoff_hz: float | None = None,
        metadata: dict | None = None,
    ) -> BaseTrajectory:
        """Build a trajectory from poses only, estimating twist and acceleration.

        Method: position and *unwrapped* roll-pitch-yaw are each fitted with a cubic spline in
        time (non-uniform timestamps are fine); velocities and accelerations are the spline's
        first and second derivatives, and the angular ones are mapped exactly through the ZYX
        Euler-rate map (``omega = E(rpy) rpy_dot``, ``alpha = E rpy_ddot + dE/dt rpy_dot``).

        - ``derivatives="cubic"``: interpolating not-a-knot cubic spline; poses are kept exactly.
        - ``derivatives="smoothing"``: penalised cubic smoothing spline (``scipy
          make_smoothing_spline``) with half-power cut-off ``cutoff_hz`` (required): its penalty
          ``lam = 1 / (dt (2 pi cutoff_hz)^4)`` with dt the median interval, since for dense
          samples the smoother's response is ``1 / (1 + lam dt omega^4)``. Poses are replaced by
          the smoothed ones and the RMS change per DOF is written to metadata.

        Orientation is ``(N, 4)`` quaternions (x, y, z, w) or ``(N, 3)`` roll, pitch, yaw in
        radians (``orientation_format="rpy"``). ``metadata["derivatives"]`` records that the
        derivatives were estimated and how.
        """
        t = np.array(t, dtype=float, copy=True)
        if t.ndim != 1 or t.size < 4:
            raise MotionDataError(
                f"from_poses needs at least 4 samples, got {t.size}", source="from_poses"
            )
        position = _as_array("position", position, (3,), t.size)
        require_finite(t, ["t"], source="from_poses")
        require_increasing(t, source="from_poses")
        if orientation_format == "quaternion":
            quat = _as_array("orientation", orientation, (4,), t.size)
            require_finite(quat, ["qx", "qy", "qz", "qw"], t=t, source="from_poses")
            quat = quat / np.linalg.norm(quat, axis=1, keepdims=True)
            rpy = quaternion_to_rpy(quat, unwrap=True)
        elif orientation_format == "rpy":
            rpy = _as_array("orientation", orientation, (3,), t.size)
            require_finite(rpy, ["roll", "pitch", "yaw"], t=t, source="from_poses")
            rpy[:, 0] = np.unwrap(rpy[:, 0])
            rpy[:, 2] = np.unwrap(rpy[:, 2])
            quat = rpy_to_quaternion(rpy)
        else:
            raise InvalidArgumentError(
                f"orientation_format must be 'quaternion' or 'rpy', got {orientation_format!r}",
                name="orientation_format",
            )
        gimbal = np.flatnonzero(np.abs(rpy[:, 1]) > np.radians(85.0))
        if gimbal.size:
            i = gimbal[0]
            raise MotionDataError(
                f"pitch of {np.degrees(rpy[i, 1]):.1f} deg at t = {t[i]:.6g} s is within 5 deg "
                "of gimbal lock; roll-pitch-yaw derivatives are ill-conditioned there",
                **location(i, t, None, "from_poses"),
            )
        y = np.column_stack([position, rpy])
        meta = dict(metadata or {})
        if derivatives == "cubic":
            spline = CubicSpline(t, y, axis=0, bc_type="not-a-knot")
            y_fit = y
            d1, d2 = spline(t, 1), spline(t, 2)
            method = "interpolating cubic spline (not-a-knot) through the poses"
        elif derivatives == "smoothing":
            if cutoff_hz is None or not cutoff_hz > 0:
                raise InvalidArgumentError(
                    "derivatives='smoothing' needs cutoff_hz > 0 (Hz)", name="cutoff_hz"
                )
            lam = 1.0 / (float(np.median(np.diff(t))) * (2 * np.pi * cutoff_hz) ** 4)
            y_fit = np.empty_like(y)
            d1 = np.empty_like(y)
            d2 = np.empty_like(y)
            for j in range(6):
                spl = make_smoothing_spline(t, y[:, j], lam=lam)
                y_fit[:, j] = spl(t)
                d1[:, j] = spl(t, 1)
                d2[:, j] = spl(t, 2)
            rms = np.sqrt(np.mean((y_fit - y) ** 2, axis=0))
            meta.setdefault("policies", []).append(
                {
                    "policy": "smoothing spline applied to poses",
                    "cutoff_hz": float(cutoff_hz),
                    "lam": lam,
                    "rms_change": {k: float(v) for k, v in zip(DOF_NAMES, rms, strict=True)},
                }
            )
            quat = rpy_to_quaternion(y_fit[:, 3:])
            method = "penalised smoothing spline (scipy make_smoothing_spline)"
        else:
            raise InvalidArgumentError(
                f"derivatives must be 'cubic' or 'smoothing', got {derivatives!r}",
                name="derivatives",
            )
        rpy_fit = y_fit[:, 3:]
        omega = angular_velocity_from_rpy(rpy_fit, d1[:, 3:])
        alpha = angular_acceleration_from_rpy(rpy_fit, d1[:, 3:], d2[:, 3:])
        meta["derivatives"] = {
            "estimated": True,
            "method": method + "; angular rates via the exact ZYX Euler-rate map",
        }
        return cls(
            t=t,
            position=y_fit[:, :3],
            quaternion=quat,
            twist_world=np.column_stack([d1[:, :3], omega]),
            acceleration_world=np.column_stack([d2[:, :3], alpha]),
            metadata=meta,
        )

    # ------------------------------------------------------------------ basic properties
    def __len__(self) -> int:
        return int(self.t.size)

    @property
    def duration(self) -> float:
        """Time span ``t[-1] - t[0]`` in seconds."""
        return float(self.t[-1] - self.t[0])

    @property
    def rate(self) -> float:
        """Nominal sampling rate in Hz: 1 / median sampling interval."""
        return float(1.0 / np.median(np.diff(self.t)))

    @cached_property
    def _rotation(self) -> Rotation:
        return Rotation.from_quat(self.quaternion)

    @cached_property
    def rotation(self) -> np.ndarray:
        """``R_world_base`` matrices, (N, 3, 3)."""
        r = self._rotation.as_matrix()
        r.flags.writeable = False
        return r

    @cached_property
    def euler(self) -> np.ndarray:
        """Roll, pitch, yaw (N, 3) in radians, ZYX / URDF rpy convention, roll and yaw unwrapped."""
        e = quaternion_to_rpy(self.quaternion, unwrap=True)
        e.flags.writeable = False
        return e

    def _to_body(self, six: np.ndarray) -> np.ndarray:
        rt = np.transpose(self.rotation, (0, 2, 1))
        lin = np.einsum("nij,nj->ni", rt, six[:, :3])
        ang = np.einsum("nij,nj->ni", rt, six[:, 3:])
        return np.column_stack([lin, ang])

    @property
    def twist_body(self) -> np.ndarray:
        """``twist_world`` expressed in the base frame: [R^T dp/dt; R^T omega], (N, 6)."""
        return self._to_body(self.twist_world)

    @property
    def acceleration_body(self) -> np.ndarray:
        """``acceleration_world`` expressed in the base frame: [R^T p_ddot; R^T alpha], (N, 6).

        This is the classical acceleration of the base origin rotated into {B}; Pinocchio's
        spatial (LOCAL) acceleration is :attr:`freeflyer_a`.
        """
        return self._to_body(self.acceleration_world)

    @property
    def gravity_base(self) -> np.ndarray:
        """Gravity vector expressed in the base frame, g_B = R^T g (Eqs. 3.2-3.3), (N, 3) m/s^2."""
        g = np.array([0.0, 0.0, -GRAVITY])
        return np.einsum("nji,j->ni", self.rotation, g)

    @property
    def freeflyer_q(self) -> np.ndarray:
        """Pinocchio free-flyer configuration [x, y, z, qx, qy, qz, qw], (N, 7)."""
        return np.column_stack([self.position, self.quaternion])

    @property
    def freeflyer_v(self) -> np.ndarray:
        """Pinocchio free-flyer velocity (LOCAL frame): [R^T dp/dt; R^T omega], (N, 6)."""
        return self.twist_body

    @property
    def freeflyer_a(self) -> np.ndarray:
        """Pinocchio free-flyer acceleration, d/dt of :attr:`freeflyer_v`, (N, 6).

        Linear part ``R^T p_ddot - omega_B x v_B`` (spatial, not classical), angular part
        ``R^T alpha``.
        """
        vb = self.twist_body
        ab = self.acceleration_body
        lin = ab[:, :3] - np.cross(vb[:, 3:], vb[:, :3])
        return np.column_stack([lin, ab[:, 3:]])

    def dof_series(self) -> dict[str, np.ndarray]:
        """One 1-D series per DOF: ``x, y, z`` (m) and ``roll, pitch, yaw`` (rad, unwrapped).

        DOFs not in ``metadata["measured_dofs"]`` are still returned (zeros for readers that do
        not measure them); check that list before treating a series as data.
        """
        out = {k: self.position[:, j].copy() for j, k in enumerate(DOF_NAMES[:3])}
        out.update({k: self.euler[:, j].copy() for j, k in enumerate(DOF_NAMES[3:])})
        return out

    # ------------------------------------------------------------------ interpolation
    def _check_times(self, times: np.ndarray) -> np.ndarray:
        times = np.atleast_1d(np.asarray(times, dtype=float))
        require_finite(times, ["time"], source="sample")
        tol = 1e-9 * max(1.0, abs(self.t[-1]))
        out = np.flatnonzero((times < self.t[0] - tol) | (times > self.t[-1] + tol))
        if out.size:
            i = out[0]
            raise InvalidArgumentError(
                f"time {times[i]:.6g} s (index {i}) is outside the trajectory "
                f"[{self.t[0]:.6g}, {self.t[-1]:.6g}] s; BaseTrajectory does not extrapolate",
                name="times",
            )
        return np.clip(times, self.t[0], self.t[-1])

    @cached_property
    def _slerp(self) -> Slerp:
        return Slerp(self.t, self._rotation)

    def pose(self, time: float) -> pin.SE3:
        """``T_world_base`` at any time inside the trajectory (SLERP orientation)."""
        pos, quat, _, _ = self._interpolate(np.array([float(time)]))
        return pin.SE3(Rotation.from_quat(quat[0]).as_matrix(), pos[0])

    def _interpolate(self, times: np.ndarray) -> tuple[np.ndarray, ...]:
        times = self._check_times(times)
        k = np.clip(np.searchsorted(self.t, times, side="right") - 1, 0, len(self) - 2)
        h = self.t[k + 1] - self.t[k]
        s = (times - self.t[k]) / h
        v, a = self.twist_world, self.acceleration_world
        pos = _hermite(s, h, self.position[k], v[k, :3], self.position[k + 1], v[k + 1, :3])
        tw = _hermite(s, h, v[k], a[k], v[k + 1], a[k + 1])
        acc = a[k] + s[:, None] * (a[k + 1] - a[k])
        quat = self._slerp(times).as_quat()
        return pos, quat, tw, acc

    def sample(self, times: np.ndarray) -> BaseTrajectory:
        """The trajectory at ``times`` (strictly increasing, inside ``[t[0], t[-1]]``).

        Position: cubic Hermite between samples using the velocities (C1, exact for cubic
        motion); orientation: SLERP; linear and angular velocity: cubic Hermite using the
        accelerations; accelerations: linear. At the original sample times the original values
        are returned exactly. For a trajectory built by :meth:`from_poses` with the cubic spline,
        position is then the spline itself.
        """
        times = np.atleast_1d(np.asarray(times, dtype=float))
        pos, quat, tw, acc = self._interpolate(times)
        meta = dict(self.metadata)
        meta["policies"] = [*meta.get("policies", [])]
        return BaseTrajectory(times, pos, quat, tw, acc, meta)

    def resample(self, rate: float) -> BaseTrajectory:
        """Uniformly resample at ``rate`` Hz from ``t[0]`` (see :meth:`sample` for the method).

        No low-pass filter is applied: when downsampling, motion above the new Nyquist frequency
        would alias (a note is added to ``metadata["policies"]``). Upsampling adds no content
        above the original Nyquist frequency beyond the smooth cubic interpolant.
        """
        if not np.isfinite(rate) or rate <= 0:
            raise InvalidArgumentError(
                f"rate must be a positive number of Hz, got {rate}", name="rate"
            )
        n = int(np.floor(self.duration * rate + 1e-9)) + 1
        if n < 2:
            raise InvalidArgumentError(
                f"rate {rate} Hz gives fewer than 2 samples over {self.duration} s", name="rate"
            )
        times = self.t[0] + np.arange(n) / rate
        out = self.sample(times)
        report = {
            "policy": "resampled",
            "rate": float(rate),
            "from_rate": self.rate,
            "method": "cubic Hermite position/velocity, SLERP orientation",
        }
        if rate < 0.99 * self.rate:
            report["note"] = "downsampled without low-pass filtering"
        out.metadata["policies"].append(report)
        return out

    def slice(self, t0: float, t1: float) -> BaseTrajectory:
        """Samples with ``t0 <= t <= t1`` (no interpolation)."""
        mask = (self.t >= t0) & (self.t <= t1)
        if mask.sum() < 2:
            raise InvalidArgumentError(
                f"slice [{t0}, {t1}] s keeps {int(mask.sum())} sample(s) of a trajectory over "
                f"[{self.t[0]:.6g}, {self.t[-1]:.6g}] s; need at least 2",
                name="t0",
            )
        return BaseTrajectory(
            self.t[mask],
            self.position[mask],
            self.quaternion[mask],
            self.twist_world[mask],
            self.acceleration_world[mask],
            dict(self.metadata),
        )

    # ------------------------------------------------------------------ files
    def save(self, path: str | Path) -> Path:
        """Write the trajectory to ``path`` (``.npz``; format in the module docstring)."""
        arrays = {name: getattr(self, name) for name in _ARRAYS}
        return write_npz(path, FILE_FORMAT, FILE_VERSION, UNITS, self.metadata, arrays)

    @classmethod
    def load(cls, path: str | Path) -> BaseTrajectory:
        """Read a file written by :meth:`save`; validates format, version and units."""
        arrays, metadata = read_npz(path, FILE_FORMAT, FILE_VERSION, UNITS)
        return cls(**{name: arrays[name] for name in _ARRAYS}, metadata=metadata)

    def __repr__(self) -> str:
        src = self.metadata.get("source", "?")
        return (
            f"BaseTrajectory(n={len(self)}, t=[{self.t[0]:.3f}, {self.t[-1]:.3f}] s, "
            f"rate~{self.rate:.3g} Hz, source={src!r})"
        )
