"""SO(3) helpers shared by the whole library: orientation conversions and errors (App. B).

Conventions, for every function here:

- Quaternions are ``(x, y, z, w)``, Pinocchio's (and SciPy's) storage order; q and -q are the
  same rotation.
- Roll, pitch, yaw are the URDF / ``pinocchio.rpy`` angles in radians:
  ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)`` (intrinsic Z-Y'-X''), the way the thesis builds the
  base rotation from Euler angles (Eq. 3.1). Pitch lies in [-pi/2, pi/2]; the conversions back
  to angles are singular at pitch = +/-pi/2 (gimbal lock).
- Rotation matrices ``R_a_b`` map vectors from frame b to frame a.
- Every conversion is vectorised over leading axes: ``(..., 4)`` quaternions, ``(..., 3)``
  angles or rotation vectors, ``(..., 3, 3)`` matrices. Functions that work along a *series*
  (``unwrap``, :func:`quaternion_continuity`) take the samples along axis 0.
- Twists are [linear; angular].

Where two of these functions could be written with different arithmetic, the one here is the
arithmetic the simulation and forecast paths have always used (results are reproducible to the
bit): the quaternion <-> roll-pitch-yaw pair goes through SciPy's ``Rotation`` (base-motion
generation and readers), the matrix formulas are the closed forms of the forecaster.
``swell.forecast._ar_kernels.euler_rotations`` is a compiled copy of :func:`rpy_to_rotation` for
the per-tick forecast; a test checks that the two agree. Everything else comes straight from
Pinocchio (``pin.exp3``, ``pin.log3``, ``pin.skew``).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation

__all__ = [
    "quaternion_continuity",
    "quaternion_error_vector",
    "quaternion_to_rotation",
    "quaternion_to_rpy",
    "rotation_angle",
    "rotation_to_quaternion",
    "rotation_to_rpy",
    "rotvec_to_rotation",
    "rpy_to_quaternion",
    "rpy_to_rotation",
]


# ---------------------------------------------------------------------------- conversions
def quaternion_to_rotation(q: np.ndarray, normalize: bool = True) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` of quaternions ``(..., 4)`` in ``(x, y, z, w)`` order.

    With ``normalize`` each quaternion is divided by its norm first (any non-zero quaternion
    then gives a rotation); ``normalize=False`` trusts that they are unit already and saves
    that division (a non-unit quaternion then gives a matrix that is not a rotation).
    """
    q = np.asarray(q, dtype=float)
    if normalize:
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


def rotation_to_quaternion(R: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(..., 4)``, ``(x, y, z, w)``, ``w >= 0``, of rotations ``(..., 3, 3)``.

    Shepperd's method: of the four candidates ``4 w^2 = 1 + tr R``, ``4 x^2 = 1 + 2 R00 - tr R``
    (and the same for y, z) the largest is taken as the pivot, so the result is accurate at
    every angle, half turns included. The result is normalised.
    """
    R = np.asarray(R, dtype=float)
    m = R.reshape(-1, 3, 3)
    r00, r11, r22 = m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]
    tr = r00 + r11 + r22
    # 4 * (w^2, x^2, y^2, z^2)
    cand = np.stack([1 + tr, 1 + 2 * r00 - tr, 1 + 2 * r11 - tr, 1 + 2 * r22 - tr], axis=1)
    pivot = np.argmax(cand, axis=1)
    s = 2.0 * np.sqrt(np.maximum(cand[np.arange(len(m)), pivot], 0.0))  # 4 * |pivot component|
    d21, d02, d10 = m[:, 2, 1] - m[:, 1, 2], m[:, 0, 2] - m[:, 2, 0], m[:, 1, 0] - m[:, 0, 1]
    s01, s02, s12 = m[:, 0, 1] + m[:, 1, 0], m[:, 0, 2] + m[:, 2, 0], m[:, 1, 2] + m[:, 2, 1]
    # rows: (x, y, z, w) * s for each pivot w, x, y, z
    options = np.stack(
        [
            np.stack([d21, d02, d10, 0.25 * s * s], axis=1),
            np.stack([0.25 * s * s, s01, s02, d21], axis=1),
            np.stack([s01, 0.25 * s * s, s12, d02], axis=1),
            np.stack([s02, s12, 0.25 * s * s, d10], axis=1),
        ],
        axis=0,
    )
    quat = options[pivot, np.arange(len(m))] / s[:, None]
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    quat[quat[:, 3] < 0] *= -1.0
    return quat.reshape(R.shape[:-2] + (4,))


def rpy_to_rotation(rpy: np.ndarray) -> np.ndarray:
    """``R = Rz(yaw) Ry(pitch) Rx(roll)`` ``(..., 3, 3)`` from roll, pitch, yaw ``(..., 3)`` (rad).

    The closed form, written as ``Rz(yaw) @ [Ry(pitch) Rx(roll)]`` with the inner product
    spelled out (fewer array operations than three matrix products).
    """
    rpy = np.asarray(rpy, dtype=float)
    c = np.cos(rpy)
    s = np.sin(rpy)
    cr, cp, cy = c[..., 0], c[..., 1], c[..., 2]
    sr, sp, sy = s[..., 0], s[..., 1], s[..., 2]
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


def _unwrap_roll_yaw(rpy: np.ndarray) -> np.ndarray:
    """Unwrap roll and yaw along axis 0 (pitch lies in [-pi/2, pi/2] and needs none)."""
    if rpy.ndim > 1 and len(rpy) > 1:
        rpy[:, ..., 0] = np.unwrap(rpy[:, ..., 0], axis=0)
        rpy[:, ..., 2] = np.unwrap(rpy[:, ..., 2], axis=0)
    return rpy


def rotation_to_rpy(R: np.ndarray, unwrap: bool = False) -> np.ndarray:
    """Roll, pitch, yaw ``(..., 3)`` (rad) of rotation matrices ``(..., 3, 3)``.

    ``roll = atan2(R21, R22)``, ``pitch = atan2(-R20, hypot(R21, R22))``,
    ``yaw = atan2(R10, R00)``, the values of ``pinocchio.rpy.matrixToRpy`` away from gimbal lock.
    Angles lie in (-pi, pi]; with ``unwrap`` roll and yaw are unwrapped along axis 0 (the
    samples of a series), so they have no jumps of 2 pi.
    """
    R = np.asarray(R, dtype=float)
    roll = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    pitch = np.arctan2(-R[..., 2, 0], np.hypot(R[..., 2, 1], R[..., 2, 2]))
    yaw = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    rpy = np.stack([roll, pitch, yaw], axis=-1)
    return _unwrap_roll_yaw(rpy) if unwrap else rpy


def _rotations(x: np.ndarray, width: int) -> tuple[np.ndarray, tuple[int, ...]]:
    """``x`` as a stack ``(K, width)`` for SciPy's ``Rotation``, and the leading shape."""
    x = np.asarray(x, dtype=float)
    return x.reshape(-1, width), x.shape[:-1]


def rpy_to_quaternion(rpy: np.ndarray, continuous: bool = True) -> np.ndarray:
    """Quaternions ``(..., 4)``, ``(x, y, z, w)``, from roll, pitch, yaw ``(..., 3)`` (rad).

    Computed by SciPy (``Rotation.from_euler("ZYX", [yaw, pitch, roll])``). With ``continuous``
    (the default) the quaternions along axis 0 are sign-aligned by
    :func:`quaternion_continuity`, so a series of them forms a continuous path.
    """
    flat, lead = _rotations(rpy, 3)
    q = Rotation.from_euler("ZYX", flat[:, ::-1]).as_quat().reshape(lead + (4,))
    return quaternion_continuity(q) if continuous else q


def quaternion_to_rpy(q: np.ndarray, unwrap: bool = False) -> np.ndarray:
    """Roll, pitch, yaw ``(..., 3)`` (rad) from quaternions ``(..., 4)``, ``(x, y, z, w)``.

    Computed by SciPy (``Rotation.from_quat(q).as_euler("ZYX")``, reversed); quaternions need
    not be unit. With ``unwrap`` roll and yaw are unwrapped along axis 0 (no jumps of 2 pi
    between samples); pitch lies in [-pi/2, pi/2] and needs none.
    """
    flat, lead = _rotations(q, 4)
    rpy = Rotation.from_quat(flat).as_euler("ZYX")[:, ::-1].reshape(lead + (3,)).copy()
    return _unwrap_roll_yaw(rpy) if unwrap else rpy


def quaternion_continuity(q: np.ndarray) -> np.ndarray:
    """A copy of quaternions ``(N, ..., 4)`` with signs flipped along axis 0 so that each has a
    non-negative dot product with the previous one (q and -q are the same rotation)."""
    q = np.array(q, dtype=float, copy=True)
    if q.ndim < 2 or len(q) < 2:
        return q
    dots = np.einsum("...j,...j->...", q[1:], q[:-1])
    flips = np.cumprod(np.where(dots < 0.0, -1.0, 1.0), axis=0)
    q[1:] *= flips[..., None]
    return q


def rotvec_to_rotation(phi: np.ndarray) -> np.ndarray:
    """``exp([phi]x)`` ``(..., 3, 3)`` of rotation vectors ``(..., 3)`` (Rodrigues' formula).

    ``phi`` is the rotation axis times the angle (rad); below 1e-6 rad the series expansions of
    ``sin(th)/th`` and ``(1 - cos th)/th^2`` are used.
    """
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


# ---------------------------------------------------------------------------- errors
def quaternion_error_vector(R_desired: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Vector part eps_e of the quaternion error Q_e = Q_d * conj(Q) (App. B eqs. 10-12).

    Both orientations are expressed in the same frame; so is the result. The scalar part is
    kept non-negative (the shorter way round). Works on one pair (3 x 3) or a stack (..., 3, 3),
    vectorised, which is what the predictive controller needs over its horizon (Eqs. 4.13-4.14).
    """
    R_desired = np.asarray(R_desired)
    R = np.asarray(R)
    if R_desired.ndim == 2 and R.ndim == 2:  # one pair: Pinocchio's conversion is cheapest
        quat = pin.Quaternion(R_desired @ R.T).normalized()
        vec = np.array([quat.x, quat.y, quat.z])
        return vec if quat.w >= 0 else -vec
    return _rotation_to_quaternion_vector(R_desired @ np.swapaxes(R, -1, -2))


_VEE_PLUS = np.array([7, 2, 3])  # flat indices of R[2,1], R[0,2], R[1,0]
_VEE_MINUS = np.array([5, 6, 1])  # R[1,2], R[2,0], R[0,1]
_DIAG = np.array([0, 4, 8])


def _rotation_to_quaternion_vector(R_e: np.ndarray) -> np.ndarray:
    """Vector part of the unit quaternion of rotation(s) R_e, with scalar part >= 0."""
    flat = R_e.reshape(*R_e.shape[:-2], 9)
    eta = 0.5 * np.sqrt(np.maximum(1.0 + flat.take(_DIAG, axis=-1).sum(axis=-1), 0.0))
    vee = flat.take(_VEE_PLUS, axis=-1) - flat.take(_VEE_MINUS, axis=-1)
    if eta.min() >= 1e-3:
        return vee / (4.0 * eta[..., None])
    # near a half turn the trace formula loses precision: use Pinocchio's robust conversion
    out = np.empty(vee.shape)
    flat_r = R_e.reshape(-1, 3, 3)
    flat_out = out.reshape(-1, 3)
    for k in range(flat_r.shape[0]):
        quat = pin.Quaternion(flat_r[k]).normalized()
        sign = 1.0 if quat.w >= 0 else -1.0
        flat_out[k] = sign * np.array([quat.x, quat.y, quat.z])
    return out


def rotation_angle(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """Angle (rad) of the rotation between two orientations, in [0, pi]:
    arccos((trace(R_a^T R_b) - 1) / 2), with trace(R_a^T R_b) the sum of R_a * R_b."""
    cos = 0.5 * (float(np.vdot(R_a, R_b)) - 1.0)
    return math.acos(min(max(cos, -1.0), 1.0))
