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

from swell.errors import InvalidArgumentError, NotReadyError
from swell.forecast import _ar_kernels, _pose_kernels
from swell.forecast.arma import MultiARMA
from swell.forecast.base import ScalarForecaster, check_steps
from swell.spatial import quaternion_to_rotation, rotvec_to_rotation

__all__ = ["PoseForecast", "PoseForecaster"]

POSITION_DOFS = ("x", "y", "z")
ORIENTATIONS = {"euler": ("roll", "pitch", "yaw"), "rotvec": ("rx", "ry", "rz")}
_NOT_TAKEN, _UPDATED = _pose_kernels.NOT_TAKEN, _pose_kernels.UPDATED
_MULTI_ARMA_MAX_STATE = 96  # 6 * (p + q) above which six scalar ARMAs are cheaper than one batch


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
            raise InvalidArgumentError(
                f"orientation must be one of {tuple(ORIENTATIONS)}, got {orientation!r}",
                name="orientation",
            )
        if not (0 < reanchor_angle < math.pi):
            raise InvalidArgumentError(
                f"reanchor_angle must be in (0, pi), got {reanchor_angle!r}", name="reanchor_angle"
            )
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
        # the tick in two compiled calls (swell.forecast._pose_kernels) where MultiARMA allows
        m = self._multi
        self._fused = m is not None and orientation == "euler" and m.q == 0 and m.refit_every == 1
        # the longest horizon the fused forecast takes (MultiARMA.compiled_forecast)
        self._fused_steps = _ar_kernels.COMPILED_HORIZON_COST // (m.p * m.p) if self._fused else 0
        self.reset()

    # ---------------------------------------------------------------- state
    def reset(self) -> None:
        """Forget every sample."""
        if self._multi is not None:
            self._multi.reset()
        for s in self._scalars:
            s.reset()
        self._n = 0
        self._angles = np.zeros(3)  # the previous (unwrapped) Euler angles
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

    # ---------------------------------------------------------------- update
    def _orientation_dofs(self, q: tuple) -> tuple[float, float, float]:
        x, y, z, w = q
        if self.orientation == "euler":
            # swell.spatial.quaternion_to_rpy in closed form, on scalars: a tick's one sample
            roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
            s = 2 * (w * y - z * x)
            pitch = math.asin(1.0 if s > 1.0 else (-1.0 if s < -1.0 else s))
            yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
            if self._n:  # unwrap against the previous (unwrapped) angle
                pr, pp, py = self._angles.tolist()
                roll = pr + (roll - pr + math.pi) % (2 * math.pi) - math.pi
                pitch = pp + (pitch - pp + math.pi) % (2 * math.pi) - math.pi
                yaw = py + (yaw - py + math.pi) % (2 * math.pi) - math.pi
            self._angles[:] = (roll, pitch, yaw)
            return roll, pitch, yaw
        if self._qref is None:
            self._qref = q
        rx, ry, rz, rw = self._qref
        qinv = (-rx, -ry, -rz, rw)
        return _quat_log(_quat_mul(qinv, q))

    def update(self, position: np.ndarray, quaternion_xyzw: np.ndarray) -> None:
        """Feed the base pose at this tick: position (3,) in the world, quaternion (x,y,z,w)."""
        m = self._multi
        if (  # MultiARMA._compiled_mode, inline (this is every tick of a control loop)
            self._fused
            and _ar_kernels.ENABLED
            and m._count >= m.window
            and m._since_rebuild + 1 < m.window
        ):
            # the tick in one compiled call (_pose_kernels.euler_pose_update) unless the sample
            # is not a finite pose of the right shapes: then the Python code below raises or
            # handles it (the kernel changed nothing)
            p = np.asarray(position, dtype=float)
            q = np.asarray(quaternion_xyzw, dtype=float)
            if p.shape == (3,) and q.shape == (4,):
                status = _pose_kernels.euler_pose_update(
                    p, q, self._angles, m._state, m._dims, m._count
                )
                if status != _NOT_TAKEN:
                    self._n += 1
                    m._count += 1  # MultiARMA._compiled_done, inline
                    m._since_rebuild += 1
                    m._since_refit = 0
                    if status != _UPDATED:
                        m._refit()
                    return
        px, py, pz = np.asarray(position, dtype=float).tolist()
        qx, qy, qz, qw = np.asarray(quaternion_xyzw, dtype=float).tolist()
        nq = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
        if not (math.isfinite(nq) and nq > 0.5):
            if not math.isfinite(nq):
                raise InvalidArgumentError(
                    f"PoseForecaster.update: non-finite quaternion at tick {self._n}: "
                    f"{(qx, qy, qz, qw)}",
                    name="quaternion_xyzw",
                )
            raise InvalidArgumentError(
                f"PoseForecaster.update: quaternion at tick {self._n} has norm {nq:.3g}; "
                "expected a unit quaternion in (x, y, z, w) order",
                name="quaternion_xyzw",
            )
        q = (qx / nq, qy / nq, qz / nq, qw / nq)
        o = self._orientation_dofs(q)
        if self.orientation == "rotvec" and math.sqrt(o[0] ** 2 + o[1] ** 2 + o[2] ** 2) > (
            self.reanchor_angle
        ):
            self._reanchor(q)
            o = self._orientation_dofs(q)
        h = self._n % self.history
        self._hist_p[h] = (px, py, pz)  # read by _reanchor only ("rotvec")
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
            raise NotReadyError("PoseForecaster.forecast called before any update()")
        m = self._multi
        if (  # MultiARMA.compiled_forecast, inline
            self._fused
            and _ar_kernels.ENABLED
            and m._count >= m.window
            and steps <= self._fused_steps
        ):
            positions, variance = np.empty((steps, 3)), np.empty((steps, 6))
            rotations = np.empty((steps, 3, 3))
            if _pose_kernels.euler_pose_forecast(m._state, m._dims, positions, rotations, variance):
                return PoseForecast(positions, rotations, variance, self.dofs)
        if self._multi is not None:
            mean, var = self._multi.forecast(steps)
        else:
            out = [s.forecast(steps) for s in self._scalars]
            mean = np.stack([m for m, _ in out])
            var = np.stack([v for _, v in out])
        mt = mean.T
        if self.orientation == "euler":  # swell.spatial.rpy_to_rotation, compiled
            R = _ar_kernels.euler_rotations(np.ascontiguousarray(mt[:, 3:]))
        else:
            R = quaternion_to_rotation(np.array(self._qref)) @ rotvec_to_rotation(mt[:, 3:])
        return PoseForecast(
            positions=np.ascontiguousarray(mt[:, :3]),
            rotations=R,
            variance=np.ascontiguousarray(var.T),
            dofs=self.dofs,
        )
