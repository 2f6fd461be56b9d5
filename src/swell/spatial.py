"""SO(3) helpers shared by the controllers and the logs: orientation errors (App. B).

Conventions: quaternions are (x, y, z, w) as Pinocchio stores them; twists are [linear; angular].
Roll-pitch-yaw conversions live in ``swell.motion.kinematics``; everything else comes straight
from Pinocchio (``pin.exp3``, ``pin.log3``, ``pin.rpy``, ``pin.skew``).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin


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
