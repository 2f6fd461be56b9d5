"""SE(3) / SO(3) helpers over Pinocchio types: quaternion error (App. B), Euler angles, twists.

Conventions: quaternions are (x, y, z, w) as Pinocchio stores them; Euler angles are roll, pitch,
yaw with R = Rz(yaw) Ry(pitch) Rx(roll) (URDF rpy); twists are [linear; angular].
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def skew(v: np.ndarray) -> np.ndarray:
    """S(v), the 3 x 3 cross-product matrix: S(v) w = v x w (App. B eq. 8)."""
    return pin.skew(np.asarray(v, dtype=float))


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


def rotation_error_vector(R_desired: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Rotation vector log(R_d R^T) (axis times angle, rad) of the orientation error.

    Equal to 2 eps_e to first order (eps_e = sin(theta/2) a). Vectorised like
    ``quaternion_error_vector``.
    """
    eps = quaternion_error_vector(R_desired, R)
    norm = np.sqrt((eps * eps).sum(axis=-1, keepdims=True))
    eta = np.sqrt(np.maximum(1.0 - norm * norm, 0.0))
    # 2 atan2(|eps|, eta) / |eps|, which tends to 2 as |eps| -> 0
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = 2.0 * np.arctan2(norm, eta) / norm
    return eps * np.where(norm > 1e-12, scale, 2.0)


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
    """Angle (rad) of the rotation between two orientations, in [0, pi]."""
    cos = 0.5 * (np.trace(np.asarray(R_a).T @ np.asarray(R_b)) - 1.0)
    return float(np.arccos(np.clip(cos, -1.0, 1.0)))


def rotation_angles(R_a: np.ndarray, R_b: np.ndarray) -> np.ndarray:
    """Angles (rad) between stacks of orientations (..., 3, 3), vectorised."""
    prod = np.swapaxes(R_a, -1, -2) @ R_b
    cos = 0.5 * (np.trace(prod, axis1=-2, axis2=-1) - 1.0)
    return np.arccos(np.clip(cos, -1.0, 1.0))


def rpy_to_rotation(rpy: np.ndarray) -> np.ndarray:
    """Rotation matrix R = Rz(yaw) Ry(pitch) Rx(roll) from roll, pitch, yaw (rad)."""
    r, p, y = np.asarray(rpy, dtype=float)
    return pin.rpy.rpyToMatrix(r, p, y)


def rotation_to_rpy(R: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (rad) of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    return pin.rpy.matrixToRpy(np.asarray(R, dtype=float))


def se3(R: np.ndarray, p: np.ndarray) -> pin.SE3:
    """A ``pinocchio.SE3`` from a rotation matrix and a translation."""
    return pin.SE3(np.asarray(R, dtype=float), np.asarray(p, dtype=float))


def twist_of_point_on_body(
    twist_world: np.ndarray, origin_world: np.ndarray, point_world: np.ndarray
) -> np.ndarray:
    """Twist [v; w] of a point rigidly attached to a body, from the body's twist (Eq. 1.1).

    v_point = v + w x r, with r = point - origin, all in the world frame.
    """
    twist_world = np.asarray(twist_world, dtype=float)
    r = np.asarray(point_world, dtype=float) - np.asarray(origin_world, dtype=float)
    out = twist_world.copy()
    out[:3] += pin.skew(twist_world[3:]) @ r
    return out
