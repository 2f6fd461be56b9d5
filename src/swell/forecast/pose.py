"""6-DOF base-pose forecasting built from scalar forecasters (thesis Eq. 3.1).

The base pose ``T_world_base`` is split into six scalar series, each forecast by its own scalar
forecaster, and the forecasts are put back together as poses (Eq. 3.1):

* position ``x, y, z`` of the base in the world frame (metres);
* orientation, in one of two parametrisations:

  ``"euler"`` (as in the thesis simulations)
      roll, pitch, yaw with ``R_world_base = Rz(yaw) Ry(pitch) Rx(roll)`` (Z-Y-X, intrinsic),
      radians, each angle unwrapped over time so yaw may pass +/-pi without a jump. Singular at
      pitch = +/-pi/2; use ``"rotvec"`` for vehicles that can pitch that far.
  ``"rotvec"``
      the rotation vector ``phi = log(R_ref^T R_world_base)`` of the attitude relative to a
      reference attitude ``R_ref`` (radians, base frame of ``R_ref``). ``R_ref`` is the attitude
      at the first sample and is moved to the current attitude whenever ``|phi|`` exceeds
      ``reanchor_angle``; the kept history is then re-expressed relative to the new reference
      and the orientation forecasters are re-primed with it, so the forecast is always a small
      rotation vector relative to (nearly) the current attitude, free of Euler singularities.

Quaternions are ``(x, y, z, w)`` (Pinocchio's storage order) throughout.

The per-DOF variances of the forecast are returned as ``PoseForecast.variance`` with columns
``[x, y, z, o1, o2, o3]`` (``o`` = roll/pitch/yaw or the three rotation-vector components).

When the scalar model is an ARMA spec (``"arma:5,0"``) the six series run in one
:class:`~swell.forecast.arma.MultiARMA`, vectorized across DOFs: that is the path a predictive
controller calls every tick.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from swell.forecast import _ar_kernels
from swell.forecast.arma import MultiARMA
from swell.forecast.base import ScalarForecaster, check_steps

__all__ = [
    "PoseForecast",
    "PoseForecaster",
    "euler_to_rotation",
    "quat_to_euler",
    "quat_to_rotation",
    "rotvec_to_rotation",
]

POSITION_DOFS = ("x", "y", "z")
ORIENTATIONS = {"euler": ("roll", "pitch", "yaw"), "rotvec": ("rx", "ry", "rz")}
_MULTI_ARMA_MAX_STATE = 96  # 6 * (p + q) above which six scalar ARMAs are cheaper than one batch


def quat_to_euler(q: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (Z-Y-X) from unit quaternions ``(..., 4)`` in ``(x, y, z, w)`` order."""
    q = np.asarray(q, dtype=float)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=-1)


def quat_to_rotation(q: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` from quaternions ``(..., 4)`` in ``(x, y, z, w)``."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - z * w)
    R[..., 0, 2] = 2 * (x * z + y * w)
    R[..., 1, 0] = 2 * (x * y + z * w)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - x * w)
    R[..., 2, 0] = 2 * (x * z - y * w)
    R[..., 2, 1] = 2 * (y * z + x * w)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def euler_to_rotation(rpy: np.ndarray) -> np.ndarray:
    """``R = Rz(yaw) Ry(pitch) Rx(roll)`` for angles ``(..., 3)``; returns ``(..., 3, 3)``."""
    rpy = np.asarray(rpy, dtype=float)
    c = np.cos(rpy)
    s = np.sin(rpy)
    cr, cp, cy = c[..., 0], c[..., 1], c[..., 2]
    sr, sp, sy = s[..., 0], s[..., 1], s[..., 2]
    # R = Rz(yaw) @ [Ry(pitch) Rx(roll)], the inner product written out (fewer array ops)
    inner = np.empty(rpy.shape[:-1] + (3, 3))
    inner[..., 0, 0] = cp
    inner[..., 0, 1] = sp * sr
    inner[..., 0, 2] = sp * cr
    inner[..., 1, 0] = 0.0
    inner[..., 1, 1] = cr
    inner[..., 1, 2] = -sr
    inner[..., 2, 0] = -sp
    inner[..., 2, 1] = cp * sr
    inner[..., 2, 2] = cp * cr
    R = np.empty_like(inner)
    R[..., 0, :] = cy[..., None] * inner[..., 0, :] - sy[..., None] * inner[..., 1, :]
    R[..., 1, :] = sy[..., None] * inner[..., 0, :] + cy[..., None] * inner[..., 1, :]
    R[..., 2, :] = inner[..., 2, :]
    return R


def rotvec_to_rotation(phi: np.ndarray) -> np.ndarray:
    """Rodrigues' formula: ``exp([phi]x)`` for rotation vectors ``(..., 3)``."""
    phi = np.asarray(phi, dtype=float)
    th2 = np.einsum("...i,...i->...", phi, phi)
    th = np.sqrt(th2)
    small = th2 < 1e-12
    ths = np.where(small, 1.0, th)
    a = np.where(small, 1.0 - th2 / 6.0, np.sin(ths) / ths)
    b = np.where(small, 0.5 - th2 / 24.0, (1.0 - np.cos(ths)) / (ths * ths))
    x, y, z = phi[..., 0], phi[..., 1], phi[..., 2]
    R = np.empty(phi.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - b * (y * y + z * z)
    R[..., 1, 1] = 1 - b * (x * x + z * z)
    R[..., 2, 2] = 1 - b * (x * x + y * y)
    R[..., 0, 1] = b * x * y - a * z
    R[..., 1, 0] = b * x * y + a * z
    R[..., 0, 2] = b * x * z + a * y
    R[..., 2, 0] = b * x * z - a * y
    R[..., 1, 2] = b * y * z - a * x
    R[..., 2, 1] = b * y * z + a * x
    return R


def _quat_mul(a: tuple, b: tuple) -> tuple[float, float, float, float]:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def _quat_log(q: tuple) -> tuple[float, float, float]:
    """Rotation vector of a unit quaternion (x, y, z, w), angle in [0, pi]."""
    x, y, z, w = q
    if w < 0:
        x, y, z, w = -x, -y, -z, -w
    nv = math.sqrt(x * x + y * y + z * z)
    if nv < 1e-12:
        return (2 * x, 2 * y, 2 * z)
    k = 2 * math.atan2(nv, w) / nv
    return (k * x, k * y, k * z)


@dataclass
class PoseForecast:
    """Forecast base poses for leads 1..steps.

    Attributes
    ----------
    positions:
        ``(steps, 3)`` forecast position of the base in the world frame (m).
    rotations:
        ``(steps, 3, 3)`` forecast ``R_world_base``.
    variance:
        ``(steps, 6)`` per-DOF forecast variance, columns ``dofs``.
    dofs:
        Names of the six DOFs, e.g. ``("x", "y", "z", "roll", "pitch", "yaw")``.
    """

    positions: np.ndarray
    rotations: np.ndarray
    variance: np.ndarray
    dofs: tuple[str, ...] = field(default=POSITION_DOFS + ORIENTATIONS["euler"])

    def poses(self) -> list:
        """The forecasts as ``pin.SE3`` objects (``T_world_base`` at each lead)."""
        import pinocchio as pin

        return [pin.SE3(R, p) for R, p in zip(self.rotations, self.positions, strict=True)]

    @property
    def steps(self) -> int:
        return int(self.positions.shape[0])


class PoseForecaster:
    """Forecast ``T_world_base`` for L ticks from position and quaternion samples (Eq. 3.1).

    Parameters
    ----------
    make_scalar:
        A model spec string for :func:`swell.forecast.make_forecaster` (``"arma:5,0"``,
        ``"fourier:10"``, ``"gp:matern"``, ``"last"``...) or a zero-argument callable returning a
        new scalar forecaster; called once per DOF.
    orientation:
        ``"euler"`` or ``"rotvec"`` (see the module docstring).
    window, dt, **options:
        Passed to :func:`~swell.forecast.make_forecaster` when ``make_scalar`` is a string.
    reanchor_angle:
        ``"rotvec"`` only: move the reference attitude when the rotation from it exceeds this
        many radians.
    history:
        ``"rotvec"`` only: samples kept for re-expressing the history; by default the scalar
        forecasters' ``window`` (or 500).

    ``update(position, quaternion_xyzw)`` once per tick; ``forecast(steps)`` returns a
    :class:`PoseForecast`. Before the scalar models are ready the forecast is the last pose with
    growing random-walk variances (see :mod:`swell.forecast.base`).
    """

    def __init__(
        self,
        make_scalar: Callable[[], ScalarForecaster] | str,
        orientation: str = "euler",
        *,
        window: int | None = None,
        dt: float | None = None,
        reanchor_angle: float = 0.5,
        history: int | None = None,
        **options,
    ) -> None:
        if orientation not in ORIENTATIONS:
            raise ValueError(
                f"orientation must be one of {tuple(ORIENTATIONS)}, got {orientation!r}"
            )
        if not (0 < reanchor_angle < math.pi):
            raise ValueError(f"reanchor_angle must be in (0, pi), got {reanchor_angle!r}")
        self.orientation = orientation
        self.dofs = POSITION_DOFS + ORIENTATIONS[orientation]
        self.reanchor_angle = float(reanchor_angle)
        self._multi: MultiARMA | None = None
        self._scalars: list[ScalarForecaster] = []
        if isinstance(make_scalar, str):
            from swell.forecast.specs import make_forecaster, parse_spec

            spec = parse_spec(make_scalar)
            if (
                spec.family == "arma"
                and not spec.calibrated
                and 6 * (spec.args[0] + spec.args[1]) <= _MULTI_ARMA_MAX_STATE
            ):
                kw = dict(options)
                kw.pop("dt", None)
                p, q = spec.args
                self._multi = MultiARMA(
                    p, q, window=window if window is not None else 100, channels=6, **kw
                )
            else:
                self._scalars = [
                    make_forecaster(make_scalar, window=window, dt=dt, **options) for _ in range(6)
                ]
            self.spec = make_scalar
        elif callable(make_scalar):
            self._scalars = [make_scalar() for _ in range(6)]
            self.spec = getattr(make_scalar, "__name__", repr(make_scalar))
        else:
            raise TypeError("make_scalar must be a model spec string or a callable")
        if history is None:
            w = self._multi.window if self._multi is not None else None
            if w is None:
                w = max((getattr(s, "window", 0) or 0) for s in self._scalars) or 500
            history = int(w)
        self.history = int(history)
        self._z = np.empty(6)
        self.reset()

    # ---------------------------------------------------------------- state
    def reset(self) -> None:
        """Forget every sample."""
        if self._multi is not None:
            self._multi.reset()
        for s in self._scalars:
            s.reset()
        self._n = 0
        self._prev_angles = (0.0, 0.0, 0.0)
        self._qref: tuple[float, float, float, float] | None = None
        self._hist_p = np.zeros((self.history, 3))
        self._hist_q = np.zeros((self.history, 4))
        self.n_reanchors = 0

    @property
    def ready(self) -> bool:
        if self._multi is not None:
            return self._multi.ready
        return all(s.ready for s in self._scalars)

    @property
    def n_samples(self) -> int:
        return self._n

    @property
    def reference_quaternion(self) -> np.ndarray | None:
        """``"rotvec"`` only: the reference attitude ``R_ref`` as (x, y, z, w)."""
        return None if self._qref is None else np.array(self._qref)

    # ---------------------------------------------------------------- update
    def _orientation_dofs(self, q: tuple) -> tuple[float, float, float]:
        x, y, z, w = q
        if self.orientation == "euler":
            roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
            s = 2 * (w * y - z * x)
            pitch = math.asin(1.0 if s > 1.0 else (-1.0 if s < -1.0 else s))
            yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
            pr, pp, py = self._prev_angles
            if self._n:  # unwrap against the previous (unwrapped) angle
                roll = pr + (roll - pr + math.pi) % (2 * math.pi) - math.pi
                pitch = pp + (pitch - pp + math.pi) % (2 * math.pi) - math.pi
                yaw = py + (yaw - py + math.pi) % (2 * math.pi) - math.pi
            self._prev_angles = (roll, pitch, yaw)
            return roll, pitch, yaw
        if self._qref is None:
            self._qref = q
        rx, ry, rz, rw = self._qref
        qinv = (-rx, -ry, -rz, rw)
        return _quat_log(_quat_mul(qinv, q))

    def update(self, position: np.ndarray, quaternion_xyzw: np.ndarray) -> None:
        """Feed the base pose at this tick: position (3,) in the world, quaternion (x,y,z,w)."""
        px, py, pz = np.asarray(position, dtype=float).tolist()
        qx, qy, qz, qw = np.asarray(quaternion_xyzw, dtype=float).tolist()
        nq = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
        if not (math.isfinite(nq) and nq > 0.5):
            if not math.isfinite(nq):
                raise ValueError(
                    f"PoseForecaster.update: non-finite quaternion at tick {self._n}: "
                    f"{(qx, qy, qz, qw)}"
                )
            raise ValueError(
                f"PoseForecaster.update: quaternion at tick {self._n} has norm {nq:.3g}; "
                "expected a unit quaternion in (x, y, z, w) order"
            )
        q = (qx / nq, qy / nq, qz / nq, qw / nq)
        o = self._orientation_dofs(q)
        if self.orientation == "rotvec" and math.sqrt(o[0] ** 2 + o[1] ** 2 + o[2] ** 2) > (
            self.reanchor_angle
        ):
            self._reanchor(q)
            o = self._orientation_dofs(q)
        h = self._n % self.history
        self._hist_p[h] = (px, py, pz)
        self._hist_q[h] = q
        z = self._z
        z[0], z[1], z[2], z[3], z[4], z[5] = px, py, pz, o[0], o[1], o[2]
        if self._multi is not None:
            self._multi.update(z)
        else:
            for s, v in zip(self._scalars, z, strict=True):
                s.update(float(v))
        self._n += 1

    def _reanchor(self, q: tuple) -> None:
        """Move R_ref to the current attitude and re-express the kept history relative to it."""
        self._qref = q
        self.n_reanchors += 1
        n = min(self._n, self.history)
        if n == 0:
            return
        order = (np.arange(self._n - n, self._n)) % self.history
        P = self._hist_p[order]
        Q = self._hist_q[order]
        rx, ry, rz, rw = q
        qinv = (-rx, -ry, -rz, rw)
        O = np.array([_quat_log(_quat_mul(qinv, tuple(qq))) for qq in Q])
        Z = np.concatenate([P, O], axis=1).T  # (6, n)
        if self._multi is not None:
            self._multi.prime(Z)
        else:
            for s, series in zip(self._scalars, Z, strict=True):
                s.reset()
                for v in series:
                    s.update(float(v))

    # ---------------------------------------------------------------- forecast
    def forecast(self, steps: int) -> PoseForecast:
        """Forecast poses for leads 1..steps with per-DOF variances."""
        if steps.__class__ is not int or steps < 1:
            steps = check_steps(steps)
        if self._n == 0:
            raise RuntimeError("PoseForecaster.forecast called before any update()")
        if self._multi is not None:
            mean, var = self._multi.forecast(steps)
        else:
            out = [s.forecast(steps) for s in self._scalars]
            mean = np.stack([m for m, _ in out])
            var = np.stack([v for _, v in out])
        mt = mean.T
        if self.orientation == "euler":
            if _ar_kernels.AVAILABLE:
                R = _ar_kernels.euler_rotations(np.ascontiguousarray(mt[:, 3:]))
            else:
                R = euler_to_rotation(mt[:, 3:])
        else:
            R = quat_to_rotation(np.array(self._qref)) @ rotvec_to_rotation(mt[:, 3:])
        return PoseForecast(
            positions=np.ascontiguousarray(mt[:, :3]),
            rotations=R,
            variance=np.ascontiguousarray(var.T),
            dofs=self.dofs,
        )
