"""Compiled (numba) kernels for the pose forecaster's steady-state tick (Euler angles, AR model).

``PoseForecaster("arma:p,0")`` is called by the predictive controllers' loop and the real-time
runtime every tick: ``update(position, quaternion)`` then ``forecast(L)``. Each of the two runs
here as one compiled call when the six-DOF :class:`~swell.forecast.arma.MultiARMA` takes its
compiled path (see :mod:`swell.forecast._ar_kernels`); every other case (warm-up, a rebuild of the
normal matrix due, a non-finite or non-unit sample, ``"rotvec"`` orientation, q > 0) runs the
Python code, which the tests compare with these kernels.

:func:`euler_pose_update` is ``PoseForecaster.update`` (quaternion normalised, Z-Y-X Euler
angles unwrapped against the previous ones) followed by
:func:`~swell.forecast._ar_kernels.ar_update`; :func:`euler_pose_forecast` is
:func:`~swell.forecast._ar_kernels.ar_horizon` followed by the forecast poses (Eq. 3.1), into
arrays the caller allocates (fresh each tick: callers keep the forecasts).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from swell.forecast._ar_kernels import ar_horizon, ar_tick, euler_rotation, state_views

#: :func:`euler_pose_update` results
UPDATED, REFIT_FAILED, NOT_TAKEN = 0, 1, -1

_TWO_PI = 2 * math.pi


@njit(cache=True, nogil=True)
def _unwrap(angle: float, previous: float) -> float:
    """``angle`` moved by a multiple of 2 pi to within pi of ``previous`` (Python's float %)."""
    return previous + (angle - previous + math.pi) % _TWO_PI - math.pi


@njit(cache=True, nogil=True)
def euler_pose_update(
    position: np.ndarray,
    quaternion: np.ndarray,
    angles: np.ndarray,
    state: np.ndarray,
    dims: np.ndarray,
    count: int,
) -> int:
    """One pose sample into the six-DOF AR forecaster.

    ``position`` (3,) and ``quaternion`` (4,) ``(x, y, z, w)`` as given; ``angles`` (3,) the
    previous unwrapped roll, pitch, yaw (the window is full, so there is always a previous
    sample to unwrap against); ``state``, ``dims``, ``count``: the forecaster's state buffer and
    counter (:func:`~swell.forecast._ar_kernels.ar_tick`). Returns :data:`NOT_TAKEN` with nothing
    changed when the quaternion is not finite or its norm is at most 0.5, or the sample is not
    finite (the Python code then raises or handles it), :data:`REFIT_FAILED` when the compiled
    refit failed (the caller refits with the numpy fallbacks), else :data:`UPDATED`. (The
    history ``PoseForecaster`` keeps for re-anchoring rotation vectors is not needed in Euler
    mode and is not written.)
    """
    qx, qy, qz, qw = quaternion[0], quaternion[1], quaternion[2], quaternion[3]
    nq = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    if not (math.isfinite(nq) and nq > 0.5):
        return NOT_TAKEN
    x, y, zz, w = qx / nq, qy / nq, qz / nq, qw / nq
    # swell.spatial.quaternion_to_rpy in closed form, as PoseForecaster._orientation_dofs
    roll = math.atan2(2 * (w * x + y * zz), 1 - 2 * (x * x + y * y))
    s = 2 * (w * y - zz * x)
    pitch = math.asin(1.0 if s > 1.0 else (-1.0 if s < -1.0 else s))
    yaw = math.atan2(2 * (w * zz + x * y), 1 - 2 * (y * y + zz * zz))
    roll = _unwrap(roll, angles[0])
    pitch = _unwrap(pitch, angles[1])
    yaw = _unwrap(yaw, angles[2])
    z = np.empty(6)
    z[0], z[1], z[2] = position[0], position[1], position[2]
    z[3], z[4], z[5] = roll, pitch, yaw
    if not math.isfinite(z[0] + z[1] + z[2] + z[3] + z[4] + z[5]):
        return NOT_TAKEN
    angles[0], angles[1], angles[2] = roll, pitch, yaw
    return UPDATED if ar_tick(state, dims, z, count) else REFIT_FAILED


@njit(cache=True, nogil=True)
def euler_pose_forecast(
    state: np.ndarray,
    dims: np.ndarray,
    positions: np.ndarray,
    rotations: np.ndarray,
    variance: np.ndarray,
) -> bool:
    """The six-DOF AR forecast for leads 1..steps as poses: ``positions`` (steps, 3),
    ``rotations`` (steps, 3, 3) ``R = Rz(yaw) Ry(pitch) Rx(roll)``, ``variance`` (steps, 6).
    Returns whether ``mean[:, -1] . var[:, -1]`` is finite (when it is not the caller recovers
    with the Python code, ``MultiARMA._recover``)."""
    S, A, _, _, sigma2, _, _, _ = state_views(state, dims)
    steps = positions.shape[0]
    mean_t = np.empty((steps, 6))
    ar_horizon(S, A, sigma2, mean_t, variance)
    for i in range(steps):
        positions[i, 0], positions[i, 1], positions[i, 2] = mean_t[i, 0], mean_t[i, 1], mean_t[i, 2]
        euler_rotation(mean_t[i, 3], mean_t[i, 4], mean_t[i, 5], rotations[i])
    last = 0.0
    for c in range(6):
        last += mean_t[steps - 1, c] * variance[steps - 1, c]
    return math.isfinite(last)
