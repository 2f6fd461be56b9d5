"""The kernels around Pinocchio's calls in the torque terms (``_terms_kernels``) against their
numpy forms, and the free-flyer inputs against ``BaseState.free_flyer_velocity``."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from swell.control import _terms_kernels as kernels
from swell.robots.dynamics import BaseState


def _rotation(rng) -> np.ndarray:
    return pin.exp3(rng.normal(size=3))


def test_free_flyer_inputs_agree_with_numpy_and_the_base_state():
    rng = np.random.default_rng(0)
    for _ in range(20):
        twist, acc, R = rng.normal(size=6), rng.normal(size=6), _rotation(rng)
        g = np.array([0.1, -0.2, -9.80665])
        q, dq = rng.normal(size=7), rng.normal(size=7)
        bufs = [np.zeros(14), np.zeros(13), np.zeros(13), np.zeros(3)]
        want = [np.zeros(14), np.zeros(13), np.zeros(13), np.zeros(3)]
        kernels.free_flyer_inputs(twist, acc, R, g, q, dq, *bufs)
        kernels.free_flyer_inputs_numpy(twist, acc, R, g, q, dq, *want)
        for got, expected in zip(bufs, want, strict=True):
            np.testing.assert_allclose(got, expected, rtol=0, atol=1e-14)
        np.testing.assert_array_equal(bufs[0][7:], q)
        np.testing.assert_array_equal(bufs[1][6:], dq)
        np.testing.assert_allclose(bufs[3], R.T @ g, atol=1e-14)
        v_b, a_b = BaseState(R, twist, acc).free_flyer_velocity()
        np.testing.assert_allclose(bufs[1][:6], v_b, atol=1e-13)
        np.testing.assert_allclose(bufs[2][:6], a_b, atol=1e-13)


def test_world_pose_and_motion_agree_with_numpy_and_se3():
    rng = np.random.default_rng(1)
    for _ in range(20):
        R, p = _rotation(rng), rng.normal(size=3)
        T_base_ee = pin.SE3(_rotation(rng), rng.normal(size=3))
        vel, acc = rng.normal(size=6), rng.normal(size=6)
        pose_motion = np.full(40, np.nan)
        kernels.world_pose_and_motion(R, p, T_base_ee.homogeneous, vel, acc, pose_motion)
        T_world_ee, motion = pose_motion[:16].reshape(4, 4), pose_motion[16:]
        want = kernels.world_pose_and_motion_numpy(R, p, T_base_ee.homogeneous, vel, acc)
        np.testing.assert_allclose(T_world_ee, want[0], rtol=0, atol=1e-14)
        np.testing.assert_allclose(motion, want[1], rtol=0, atol=1e-14)
        T = pin.SE3(R, p) * T_base_ee
        np.testing.assert_allclose(T_world_ee, T.homogeneous, atol=1e-14)
        np.testing.assert_allclose(motion[:3], R @ vel[:3], atol=1e-14)
        np.testing.assert_allclose(motion[9:12], R @ acc[3:], atol=1e-14)
        np.testing.assert_array_equal(motion[12:], np.concatenate((vel, acc)))


def test_fill_free_flyer_is_free_flyer_inputs_into_one_buffer():
    rng = np.random.default_rng(2)
    g = np.array([0.1, -0.2, -9.80665])
    for given in (True, False):
        twist, acc = (rng.normal(size=6), rng.normal(size=6)) if given else (np.empty(0),) * 2
        R, q, dq = _rotation(rng), rng.normal(size=7), rng.normal(size=7)
        ff, gravity_base = np.full(14 + 13 + 13 + 3, np.nan), np.full(3, np.nan)
        ff[27 + 6 :] = 0.0  # qdd = 0: not written
        kernels.fill_free_flyer(twist, acc, R, g, q, dq, ff, gravity_base)
        want = [np.full(14, np.nan), np.zeros(13), np.zeros(13), np.zeros(3)]
        zero = np.zeros(6)
        kernels.free_flyer_inputs(
            twist if given else zero, acc if given else zero, R, g, q, dq, *want
        )
        np.testing.assert_array_equal(ff[:7], want[0][:7])
        np.testing.assert_array_equal(ff[7:40], np.concatenate(want[:3])[7:])
        np.testing.assert_array_equal(gravity_base, want[3])


def test_the_torque_guard_fills_the_terms_inputs_on_valid_ticks_only():
    from swell.control.acceleration import AccelerationReference, BaseMotionMeasurement
    from swell.control.base import ArmState
    from swell.control.validation import InputGuard
    from swell.robots import load

    robot = load("sawyer")
    rng = np.random.default_rng(4)
    ff, g, g_base = np.zeros(7 + 7 + 26 + 3), np.array([0.0, 0.0, -9.80665]), np.zeros(3)
    guard = InputGuard(robot, True, (ff, g, g_base))
    q, dq, R = robot.home.copy(), rng.normal(size=7), _rotation(rng)
    base = BaseMotionMeasurement(pin.SE3(R, np.zeros(3)), rng.normal(size=6), rng.normal(size=6))
    ref = AccelerationReference(np.zeros((1, 3)), np.eye(3)[None], np.zeros(6), np.zeros(6))
    assert guard.check(ArmState(q, dq), base, ref, 1).fault is None
    want = [np.zeros(14), np.zeros(13), np.zeros(13), np.zeros(3)]
    kernels.free_flyer_inputs(base.twist_world, base.acceleration_world, R, g, q, dq, *want)
    np.testing.assert_array_equal(ff[7:40], np.concatenate(want[:3])[7:])
    np.testing.assert_array_equal(g_base, want[3])
    before = ff.copy()
    bad = dq.copy()
    bad[2] = np.nan
    assert "arm.dq" in guard.check(ArmState(q, bad), base, ref, 1).fault
    np.testing.assert_array_equal(ff, before)  # a bad tick leaves the buffers alone
    np.testing.assert_array_equal(g_base, want[3])
    np.testing.assert_array_equal(guard.last_q, q)  # and the last valid state
