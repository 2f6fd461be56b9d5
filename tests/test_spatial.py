"""swell.spatial: every rotation conversion against independent references (SciPy ``Rotation``,
``pinocchio.rpy``, ``pin.Quaternion``, ``pin.exp3``). The compiled copy of ``rpy_to_rotation``
in the pose forecaster is checked in ``test_forecast_compiled.py``."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

from swell.spatial import (
    quaternion_continuity,
    quaternion_to_rotation,
    quaternion_to_rpy,
    rotation_to_quaternion,
    rotation_to_rpy,
    rotvec_to_rotation,
    rpy_to_quaternion,
    rpy_to_rotation,
)

RNG = np.random.default_rng(11)
RPY = RNG.uniform([-3.1, -1.5, -3.1], [3.1, 1.5, 3.1], size=(200, 3))
QUATS = Rotation.random(200, random_state=5).as_quat()


def _same_rotation(q_a: np.ndarray, q_b: np.ndarray, atol: float = 1e-12) -> None:
    """q and -q are the same rotation: compare up to sign, per row."""
    sign = np.where(np.einsum("...i,...i->...", q_a, q_b) < 0, -1.0, 1.0)
    np.testing.assert_allclose(q_a * sign[..., None], q_b, atol=atol)


def test_rpy_to_rotation_is_pinocchio_rpy():
    expected = np.array([pin.rpy.rpyToMatrix(*r) for r in RPY])
    np.testing.assert_allclose(rpy_to_rotation(RPY), expected, atol=1e-14)
    np.testing.assert_allclose(rpy_to_rotation(RPY[0]), expected[0], atol=1e-14)  # one (3,)
    stacked = rpy_to_rotation(RPY.reshape(20, 10, 3))  # any leading shape
    np.testing.assert_allclose(stacked.reshape(200, 3, 3), expected, atol=1e-14)


def test_rotation_to_rpy_inverts_rpy_to_rotation_and_matches_pinocchio():
    R = rpy_to_rotation(RPY)
    np.testing.assert_allclose(rotation_to_rpy(R), RPY, atol=1e-12)
    expected = np.array([pin.rpy.matrixToRpy(r) for r in R])
    np.testing.assert_allclose(rotation_to_rpy(R), expected, atol=1e-12)


def test_unwrap_removes_the_jumps_of_roll_and_yaw():
    t = np.linspace(0, 10, 501)
    rpy = np.column_stack([0.5 * t, 0.3 * np.sin(t), -0.9 * t])  # roll, yaw pass +/-pi
    R = rpy_to_rotation(rpy)
    wrapped = rotation_to_rpy(R)
    assert np.abs(np.diff(wrapped[:, 0])).max() > np.pi  # wraps without unwrap
    np.testing.assert_allclose(rotation_to_rpy(R, unwrap=True), rpy, atol=1e-12)
    q = rpy_to_quaternion(rpy)
    np.testing.assert_allclose(quaternion_to_rpy(q, unwrap=True), rpy, atol=1e-12)
    assert np.abs(quaternion_to_rpy(q)).max() <= np.pi


def test_quaternion_rpy_pair_matches_scipy_and_pinocchio():
    q = rpy_to_quaternion(RPY, continuous=False)
    np.testing.assert_array_equal(q, Rotation.from_euler("ZYX", RPY[:, ::-1]).as_quat())
    for qi, r in zip(q[:20], RPY[:20], strict=True):
        pin_q = pin.Quaternion(pin.rpy.rpyToMatrix(*r))
        _same_rotation(qi, pin_q.coeffs())  # coeffs() is (x, y, z, w)
    np.testing.assert_allclose(quaternion_to_rpy(q), RPY, atol=1e-10)
    np.testing.assert_allclose(quaternion_to_rpy(q[0]), RPY[0], atol=1e-10)  # one (4,)


def test_quaternion_to_rotation_matches_scipy_and_pinocchio():
    np.testing.assert_allclose(
        quaternion_to_rotation(QUATS), Rotation.from_quat(QUATS).as_matrix(), atol=1e-14
    )
    x, y, z, w = QUATS[7]
    np.testing.assert_allclose(
        quaternion_to_rotation(QUATS[7]), pin.Quaternion(w, x, y, z).matrix(), atol=1e-14
    )
    scaled = 3.0 * QUATS
    np.testing.assert_allclose(
        quaternion_to_rotation(scaled), quaternion_to_rotation(QUATS), atol=1e-14
    )
    # normalize=False trusts unit quaternions: the same for them, not a rotation for others
    np.testing.assert_allclose(
        quaternion_to_rotation(QUATS, normalize=False), quaternion_to_rotation(QUATS), atol=1e-14
    )
    R_bad = quaternion_to_rotation(scaled[:1], normalize=False)[0]
    assert not np.allclose(R_bad @ R_bad.T, np.eye(3))


def test_rotation_to_quaternion_matches_scipy_at_every_angle():
    R = Rotation.from_quat(QUATS).as_matrix()
    q = rotation_to_quaternion(R)
    assert np.all(q[:, 3] >= 0)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-15)
    _same_rotation(q, QUATS)
    # half turns about each axis and about a diagonal: the trace formula alone fails there
    axes = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1], [1, -2, 0.5]], dtype=float)
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    for angle in (np.pi, np.pi - 1e-9, 1e-9, 0.0):
        Rs = Rotation.from_rotvec(axes * angle)
        q = rotation_to_quaternion(Rs.as_matrix())
        _same_rotation(q, Rs.as_quat())
        np.testing.assert_allclose(quaternion_to_rotation(q), Rs.as_matrix(), atol=1e-14)
    assert rotation_to_quaternion(np.eye(3)).shape == (4,)


def test_rotvec_to_rotation_matches_scipy_and_pin_exp3():
    phi = RNG.normal(size=(50, 3))
    phi[:3] *= 1e-8  # the small-angle series
    np.testing.assert_allclose(
        rotvec_to_rotation(phi), Rotation.from_rotvec(phi).as_matrix(), atol=1e-14
    )
    np.testing.assert_allclose(rotvec_to_rotation(phi[4]), pin.exp3(phi[4]), atol=1e-14)
    np.testing.assert_array_equal(rotvec_to_rotation(np.zeros(3)), np.eye(3))


def test_quaternion_continuity_aligns_signs_and_keeps_rotations():
    q = rpy_to_quaternion(np.column_stack([np.zeros(50), np.zeros(50), np.linspace(0, 12, 50)]))
    flipped = q * np.where(RNG.random(50) < 0.5, -1.0, 1.0)[:, None]
    fixed = quaternion_continuity(flipped)
    assert np.all(np.einsum("ij,ij->i", fixed[1:], fixed[:-1]) >= 0)
    np.testing.assert_allclose(quaternion_to_rotation(fixed), quaternion_to_rotation(q))
    assert fixed[0] @ flipped[0] > 0  # the first sample keeps its sign
    np.testing.assert_array_equal(quaternion_continuity(q[:1]), q[:1])


@pytest.mark.parametrize("pitch", [np.pi / 2 - 1e-3, -np.pi / 2 + 1e-3])
def test_round_trips_near_gimbal_lock_keep_the_rotation(pitch):
    R = rpy_to_rotation(np.array([0.4, pitch, -1.1]))
    np.testing.assert_allclose(rpy_to_rotation(rotation_to_rpy(R)), R, atol=1e-9)
    q = rotation_to_quaternion(R)
    np.testing.assert_allclose(
        quaternion_to_rotation(rpy_to_quaternion(quaternion_to_rpy(q))), R, atol=1e-9
    )
