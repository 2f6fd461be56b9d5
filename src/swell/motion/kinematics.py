"""Roll-pitch-yaw rates and angular velocity: the Euler-rate map of the base-motion code.

Convention (URDF ``rpy``, Pinocchio ``pin.rpy``): ``R_world_base = Rz(yaw) @ Ry(pitch) @ Rx(roll)``,
i.e. intrinsic Z-Y'-X'' rotations, as in the thesis (Eq. 3.1). The conversions between angles,
quaternions and matrices are in :mod:`swell.spatial`.

The map from Euler-angle rates to the angular velocity is not the identity: for ZYX angles

    omega_world = roll_dot * Rz(yaw) Ry(pitch) e_x + pitch_dot * Rz(yaw) e_y + yaw_dot * e_z

which this module evaluates (and differentiates) in closed form, vectorised over samples.
It is singular at pitch = +/-90 deg (gimbal lock), far outside platform motion.
"""

from __future__ import annotations

import numpy as np

from swell.errors import InvalidArgumentError

__all__ = [
    "angular_acceleration_from_rpy",
    "angular_velocity_from_rpy",
    "rpy_rates_from_angular_velocity",
]


def _columns(rpy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple]:
    """Columns of E(rpy) with omega = E(rpy) rpy_dot (world frame), plus cached trig values."""
    _, pitch, yaw = rpy[:, 0], rpy[:, 1], rpy[:, 2]
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    zeros, ones = np.zeros_like(cp), np.ones_like(cp)
    e_roll = np.stack([cy * cp, sy * cp, -sp], axis=1)
    e_pitch = np.stack([-sy, cy, zeros], axis=1)
    e_yaw = np.stack([zeros, zeros, ones], axis=1)
    return e_roll, e_pitch, e_yaw, (cp, sp, cy, sy)


def angular_velocity_from_rpy(rpy: np.ndarray, rpy_dot: np.ndarray) -> np.ndarray:
    """Angular velocity of the base expressed in the world frame, (N, 3) rad/s.

    ``omega_world = E(rpy) @ rpy_dot`` for ZYX (URDF rpy) angles; exact, not a small-angle
    approximation.
    """
    rpy = np.atleast_2d(np.asarray(rpy, dtype=float))
    rpy_dot = np.atleast_2d(np.asarray(rpy_dot, dtype=float))
    e_roll, e_pitch, e_yaw, _ = _columns(rpy)
    return e_roll * rpy_dot[:, :1] + e_pitch * rpy_dot[:, 1:2] + e_yaw * rpy_dot[:, 2:3]


def angular_acceleration_from_rpy(
    rpy: np.ndarray, rpy_dot: np.ndarray, rpy_ddot: np.ndarray
) -> np.ndarray:
    """Angular acceleration in the world frame, (N, 3) rad/s^2: ``E rpy_ddot + dE/dt rpy_dot``."""
    rpy = np.atleast_2d(np.asarray(rpy, dtype=float))
    rd = np.atleast_2d(np.asarray(rpy_dot, dtype=float))
    rdd = np.atleast_2d(np.asarray(rpy_ddot, dtype=float))
    e_roll, e_pitch, e_yaw, (cp, sp, cy, sy) = _columns(rpy)
    pd, yd = rd[:, 1], rd[:, 2]
    de_roll = np.stack(
        [-sy * yd * cp - cy * sp * pd, cy * yd * cp - sy * sp * pd, -cp * pd],
        axis=1,
    )
    de_pitch = np.stack([-cy * yd, -sy * yd, np.zeros_like(yd)], axis=1)
    return (
        e_roll * rdd[:, :1]
        + e_pitch * rdd[:, 1:2]
        + e_yaw * rdd[:, 2:3]
        + de_roll * rd[:, :1]
        + de_pitch * rd[:, 1:2]
    )


def rpy_rates_from_angular_velocity(rpy: np.ndarray, omega_world: np.ndarray) -> np.ndarray:
    """Inverse map: Euler-angle rates (N, 3) from the world-frame angular velocity.

    Raises :class:`~swell.errors.InvalidArgumentError` within 1 degree of gimbal lock
    (|pitch| = 90 deg), where the map is singular.
    """
    rpy = np.atleast_2d(np.asarray(rpy, dtype=float))
    omega_world = np.atleast_2d(np.asarray(omega_world, dtype=float))
    bad = np.flatnonzero(np.abs(np.cos(rpy[:, 1])) < np.sin(np.radians(1.0)))
    if bad.size:
        raise InvalidArgumentError(
            f"pitch within 1 deg of +/-90 deg at sample {bad[0]}: roll-pitch-yaw rates are "
            "undefined at gimbal lock",
            name="rpy",
        )
    e_roll, e_pitch, e_yaw, _ = _columns(rpy)
    e = np.stack([e_roll, e_pitch, e_yaw], axis=2)  # (N, 3, 3), columns
    return np.linalg.solve(e, omega_world[:, :, None])[:, :, 0]
