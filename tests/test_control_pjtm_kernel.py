"""PJTM's compiled kernel (``_pjtm_kernel.pjtm_tick``) against its numpy form and Eq. 5.14."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from swell.control._pd_kernel import pd_acceleration
from swell.control._pjtm_kernel import (
    gravity_change,
    pjtm_step,
    pjtm_step_numpy,
    pjtm_tick,
    pjtm_tick_numpy,
)
from swell.control._wln_kernel import PD_OUTSIDE
from swell.control.acceleration import PDGains, torque_terms
from swell.control.pjtm import _mean_gravity_change
from swell.robots import load
from swell.robots.dynamics import BaseState
from test_control_wln_kernel import pose_inputs_of


def _args(seed: int, first: bool, scale: float = 1.0, limit: float = 1e3):
    rng = np.random.default_rng(seed)
    jac, jac_dot = scale * rng.normal(size=(6, 7)), rng.normal(size=(6, 7))
    root = rng.normal(size=(7, 7))
    mass = root @ root.T + 0.5 * np.eye(7)
    C = rng.normal(size=(7, 7))
    R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    vectors = [rng.normal(size=k) for k in (6, 6, 7, 7, 7, 7, 7)]
    accel, drift, bias, gravity, delta_tau_g, dq, dq_r = vectors
    return (
        accel, R, drift, jac, jac_dot, np.linalg.inv(mass), mass, C + C.T, bias, gravity,
        delta_tau_g, dq, dq_r, first, 0.5, 1e-3, 0.1, 0.01, np.full(7, limit),
    )  # fmt: skip


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("first", [True, False])
@pytest.mark.parametrize(("scale", "limit"), [(1.0, 1e3), (1e-3, 1e3), (1.0, 0.5)])
def test_kernel_agrees_with_numpy(seed, first, scale, limit):
    """Undamped and damped (a near-singular J), first tick and later, clipping."""
    args = _args(seed, first, scale, limit)
    got, want = pjtm_tick(*args), pjtm_tick_numpy(*args)
    assert got[1] == pytest.approx(want[1], rel=1e-12, abs=1e-300)
    for a, b in zip(got[:5], want[:5], strict=True):
        if np.ndim(a):
            np.testing.assert_allclose(a, b, rtol=1e-11, atol=1e-11)
    np.testing.assert_array_equal(got[5], want[5])
    assert got[6] == want[6]
    if scale < 0.01:
        assert got[1] > 0
    if limit < 1:
        assert got[5].any()


def test_kernel_meets_the_task():
    """J qdd + Jdot qd = xdd (Eq. 5.14's constraint) for an undamped tick: J qdd = u."""
    args = list(_args(9, False))
    args[15] = 0.0  # no damping
    ddq = pjtm_tick(*args)[0]
    accel, R, drift, jac = args[0], args[1], args[2], args[3]
    task = (accel.reshape(2, 3) @ R).reshape(6) - drift
    np.testing.assert_allclose(jac @ ddq, task, atol=1e-9)


def _step_args(seed: int, angle: float, first: bool, limit: float = 1e3):
    """``pjtm_step``'s arguments on Sawyer's terms at a random state on a moving base, with a
    reference ``angle`` (rad) off the end-effector's orientation and Pinocchio's C (the pose
    inputs as the terms leave them to the kernel, an empty pose buffer), and the full terms."""
    robot = load("sawyer")
    rng = np.random.default_rng(300 + seed)
    q = robot.home + rng.normal(scale=0.2, size=robot.nq)
    dq = rng.normal(scale=0.3, size=robot.nv)
    R = pin.exp3(rng.normal(scale=0.2, size=3))
    base = BaseState(R, rng.normal(scale=0.3, size=6), rng.normal(scale=0.5, size=6))
    p = rng.normal(size=3)
    terms = torque_terms(robot, q, dq, base, p)
    pose_inputs = pose_inputs_of(robot, q, dq, base, p)
    coriolis = pin.computeCoriolisMatrix(robot.model, robot.data, q, dq)
    T = terms.T_world_ee
    axis = rng.normal(size=3)
    ref_p = (T.translation + rng.normal(scale=0.01, size=3))[None]
    ref_R = (pin.exp3(angle * axis / np.linalg.norm(axis)) @ T.rotation)[None]
    args = (
        *pose_inputs, np.full(40, np.nan), ref_p, ref_R, rng.normal(size=6), rng.normal(size=6),
        PDGains().vector, terms.R_world_base, terms.jacobian, terms.jacobian_dot,
        terms.mass_inv, terms.mass, coriolis, terms.bias, terms.gravity, rng.normal(size=7), dq,
        rng.normal(scale=0.3, size=7), first, 0.5, 1e-3, 0.1, 0.01, np.full(7, limit),
    )  # fmt: skip
    return args, terms


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("first", [True, False])
def test_step_agrees_with_numpy_and_with_the_pd_kernel_then_the_tick(seed, first):
    """``pjtm_step`` = the terms' pose, the PD kernel, C + C^T, then ``pjtm_tick``, bit for
    bit (what keeps ``PJTM.step``'s results), and its numpy form to 1e-12; clipping on one
    seed."""
    args, terms = _step_args(seed, 0.3, first, 5.0 if seed == 0 else 1e3)
    got, want = np.full((4, 7), np.nan), np.full((4, 7), np.nan)
    lam2, flags = pjtm_step(*args, got)
    pose_motion = args[4].copy()
    np.testing.assert_array_equal(pose_motion, terms.pose_motion)
    args[4][:] = np.nan
    lam2_np, flags_np = pjtm_step_numpy(*args, want)
    np.testing.assert_allclose(args[4], pose_motion, rtol=0, atol=1e-14)
    assert flags == flags_np and lam2 == pytest.approx(lam2_np, rel=1e-12, abs=1e-300)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    ref_p, ref_R, ref_twist, ref_acc, gains, R, jac, jac_dot, *rest = args[5:]
    T_ee, motion, kp, kd = pose_motion[:16].reshape(4, 4), pose_motion[16:], gains[:6], gains[6:]
    a_des = np.empty(6)
    assert pd_acceleration(T_ee, ref_p[0], ref_R[0], ref_twist, ref_acc, motion[:6], kp, kd, a_des)
    mass_inv, mass, coriolis, *tail = rest
    ddq, lam2_tick, next_dq_r, tau, predicted, over, flags_tick = pjtm_tick(
        a_des, R, motion[18:], jac, jac_dot, mass_inv, mass, coriolis + coriolis.T, *tail
    )
    np.testing.assert_array_equal(got[[0, 2, 3]], np.array([ddq, predicted, next_dq_r]))
    np.testing.assert_allclose(got[1], tau, rtol=1e-13, atol=1e-12)  # M qdd: loop, BLAS
    assert (lam2, flags) == (lam2_tick, flags_tick)
    assert bool(flags & 2) == bool(over.any()) == (seed == 0)  # OVER_LIMIT exercised once


def test_step_declines_an_orientation_error_beyond_the_pd_kernel():
    args, terms = _step_args(0, 2.5, False)
    out = np.full((4, 7), np.nan)
    assert pjtm_step(*args, out) == (0.0, PD_OUTSIDE)
    assert np.isnan(out).all()  # nothing computed: the caller takes the numpy PD law
    np.testing.assert_array_equal(args[4], terms.pose_motion)  # but the pose is filled


def test_gravity_change_is_eq_5_17_bit_for_bit_and_rejects_bad_rotations():
    rng = np.random.default_rng(5)
    g = np.array([0.01, -0.02, -9.80665])
    for L in (1, 3, 30):
        rotations = np.array([pin.exp3(rng.normal(size=3)) for _ in range(L + 2)])
        R_now = np.asfortranarray(pin.exp3(rng.normal(size=3)))  # as SE3.rotation gives it
        delta_g, now = np.empty(3), R_now.T @ g
        assert gravity_change(rotations, L, g, now, delta_g)
        np.testing.assert_array_equal(delta_g, _mean_gravity_change(R_now, rotations[:L], g))
        bad = rotations.copy()
        bad[L - 1, 0, 0] = np.nan
        assert not gravity_change(bad, L, g, now, delta_g)
        bad[L - 1] = 2.0 * rotations[L - 1]  # finite, not a rotation
        assert not gravity_change(bad, L, g, now, delta_g)
        bad[L - 1] = rotations[L - 1]
        bad[L, 0, 0] = np.nan  # beyond the first L rows: not looked at
        assert gravity_change(bad, L, g, now, delta_g)
