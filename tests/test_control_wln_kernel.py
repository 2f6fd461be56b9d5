"""WLN's compiled kernel (``_wln_kernel.wln_qdd``) against its numpy form and Eq. 5.12."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from swell.control._pd_kernel import pd_acceleration
from swell.control._torque_kernels import command_terms
from swell.control._wln_kernel import (
    PD_OUTSIDE,
    command_into,
    wln_qdd,
    wln_qdd_numpy,
    wln_step,
    wln_step_numpy,
    wln_tick,
    wln_tick_numpy,
)
from swell.control.acceleration import PDGains, _compute_terms, _workspace, torque_terms
from swell.gravity import STANDARD_GRAVITY
from swell.robots import load
from swell.robots.dynamics import BaseState


def _problem(seed: int, scale: float = 1.0):
    rng = np.random.default_rng(seed)
    jac = scale * rng.normal(size=(6, 7))
    root = rng.normal(size=(7, 7))
    mass = root @ root.T + 0.5 * np.eye(7)
    return jac, np.linalg.inv(mass), rng.normal(size=6), rng.normal(size=7), rng.normal(size=7)


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize(
    ("scale", "threshold"), [(1.0, 0.0), (1.0, 1e-3), (0.05, 1e-3), (1e-3, 0.05)]
)
def test_kernel_agrees_with_numpy(seed, scale, threshold):
    """Undamped, damping on but far from singular, near singular (lambda^2 > 0)."""
    jac, mass_inv, task, torque, dq = _problem(seed, scale)
    got, lam2 = wln_qdd(jac, mass_inv, task, torque, dq, 0.5, threshold, 0.1)
    want, lam2_np = wln_qdd_numpy(jac, mass_inv, task, torque, dq, 0.5, threshold, 0.1)
    assert lam2 == pytest.approx(lam2_np, rel=1e-12, abs=1e-300)
    np.testing.assert_allclose(got, want, rtol=1e-11, atol=1e-12)
    if scale < 0.01:
        assert lam2 > 0  # the damped branch is exercised


def test_kernel_meets_the_task_and_minimises_the_damped_torque():
    """Undamped qdd meets J qdd = u exactly and is Eq. 5.12's minimiser: the KKT system of
    min 1/2 tau'^T M^-1 tau', tau' = M qdd + torque + gamma M qd, s.t. J qdd = u."""
    jac, mass_inv, task, torque, dq = _problem(7)
    gamma = 0.5
    qdd, lam2 = wln_qdd(jac, mass_inv, task, torque, dq, gamma, 0.0, 0.1)
    assert lam2 == 0.0
    np.testing.assert_allclose(jac @ qdd, task, atol=1e-10)
    mass = np.linalg.inv(mass_inv)
    # stationarity: M qdd + torque + gamma M qd = J^T mu for some mu
    residual = mass @ qdd + torque + gamma * mass @ dq
    mu = np.linalg.lstsq(jac.T, residual, rcond=None)[0]
    np.testing.assert_allclose(jac.T @ mu, residual, atol=1e-9)


def test_kernel_on_sawyer_terms():
    robot = load("sawyer")
    rng = np.random.default_rng(3)
    q = robot.home + rng.normal(scale=0.2, size=robot.nq)
    dq = rng.normal(scale=0.3, size=robot.nv)
    terms = torque_terms(robot, q, dq, BaseState(np.eye(3), np.zeros(6), np.zeros(6)))
    task = rng.normal(size=6)
    args = (terms.jacobian, terms.mass_inv, task, terms.bias, dq, 0.5, 1e-3, 0.1)
    np.testing.assert_allclose(wln_qdd(*args)[0], wln_qdd_numpy(*args)[0], rtol=0, atol=1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_tick_agrees_with_numpy(seed):
    """The whole tick after the PD law, clipping included (a low effort limit on one seed)."""
    jac, mass_inv, _, bias, dq = _problem(seed)
    rng = np.random.default_rng(100 + seed)
    accel, drift, gravity = rng.normal(size=6), rng.normal(size=6), rng.normal(size=7)
    R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    mass = np.linalg.inv(mass_inv)
    limit = np.full(7, 0.5 if seed == 0 else 1e3)
    args = (accel, R, drift, jac, mass_inv, mass, bias, gravity, dq, 0.5, 1e-3, 0.1, 0.01, limit)
    got, want = wln_tick(*args), wln_tick_numpy(*args)
    for a, b in zip(got[:4], want[:4], strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(got[4], want[4])
    assert got[5] == want[5]
    if seed == 0:
        assert got[4].any()  # the clipping flag is exercised


def _step_args(seed: int, angle: float, limit: float, with_acc: bool):
    """``wln_step``'s arguments on Sawyer's terms at a random state on a moving base, with a
    reference ``angle`` (rad) off the end-effector's orientation (the pose inputs as the terms
    leave them to the kernel, an empty pose buffer), and the full terms."""
    robot = load("sawyer")
    rng = np.random.default_rng(200 + seed)
    q = robot.home + rng.normal(scale=0.2, size=robot.nq)
    dq = rng.normal(scale=0.3, size=robot.nv)
    R = pin.exp3(rng.normal(scale=0.2, size=3))
    base = BaseState(R, rng.normal(scale=0.3, size=6), rng.normal(scale=0.5, size=6))
    p = rng.normal(size=3)
    terms = torque_terms(robot, q, dq, base, p)
    pose_inputs = pose_inputs_of(robot, q, dq, base, p)
    T = terms.T_world_ee
    axis = rng.normal(size=3)
    ref_p = (T.translation + rng.normal(scale=0.01, size=3))[None]
    ref_R = (pin.exp3(angle * axis / np.linalg.norm(axis)) @ T.rotation)[None]
    ref_acc = rng.normal(size=6) if with_acc else np.empty(0)
    args = (
        *pose_inputs, np.full(40, np.nan), ref_p, ref_R, rng.normal(size=6), ref_acc,
        PDGains().vector, terms.R_world_base, terms.jacobian, terms.mass_inv,
        terms.mass, terms.bias, terms.gravity, dq, 0.5, 1e-3, 0.1, 0.01, np.full(7, limit),
    )  # fmt: skip
    return args, terms


def pose_inputs_of(robot, q, dq, base, p):
    """(T_base_ee, velocity, acceleration, p) the terms leave to a kernel (``fill_pose``)."""
    lazy = _compute_terms(
        robot, _workspace(robot), q, dq, base.R_world_base, base.twist_world,
        base.acceleration_world, p, STANDARD_GRAVITY, fill_pose=False,
    )  # fmt: skip
    return lazy._pose_inputs


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("with_acc", [False, True])
def test_step_agrees_with_numpy_and_with_the_pd_kernel_then_the_tick(seed, with_acc):
    """``wln_step`` = the terms' pose, the PD kernel, then ``wln_tick``, bit for bit (what
    keeps ``WLN.step``'s results), and its numpy form to 1e-12; clipping on one seed."""
    args, terms = _step_args(seed, 0.3, 5.0 if seed == 0 else 1e3, with_acc)
    got, want = np.full((3, 7), np.nan), np.full((3, 7), np.nan)
    lam2, flags = wln_step(*args, got)
    pose_motion = args[4].copy()
    np.testing.assert_array_equal(pose_motion, terms.pose_motion)
    args[4][:] = np.nan
    lam2_np, flags_np = wln_step_numpy(*args, want)
    np.testing.assert_allclose(args[4], pose_motion, rtol=0, atol=1e-14)
    assert flags == flags_np and lam2 == pytest.approx(lam2_np, rel=1e-12, abs=1e-300)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    ref_p, ref_R, ref_twist, ref_acc, gains, *rest = args[5:]
    T_ee, motion, kp, kd = pose_motion[:16].reshape(4, 4), pose_motion[16:], gains[:6], gains[6:]
    a_des = np.empty(6)
    assert pd_acceleration(T_ee, ref_p[0], ref_R[0], ref_twist, ref_acc, motion[:6], kp, kd, a_des)
    R, jac, mass_inv, mass, bias, gravity, dq, *tail = rest
    ddq, lam2_tick, tau, predicted, over, flags_tick = wln_tick(
        a_des, R, motion[18:], jac, mass_inv, mass, bias, gravity, dq, *tail
    )
    np.testing.assert_array_equal(got[[0, 2]], np.array([ddq, predicted]))
    np.testing.assert_allclose(got[1], tau, rtol=1e-13, atol=1e-12)  # M qdd: loop, BLAS
    assert (lam2, flags) == (lam2_tick, flags_tick)
    assert bool(flags & 2) == bool(over.any()) == (seed == 0)  # OVER_LIMIT exercised once


def test_step_declines_an_orientation_error_beyond_the_pd_kernel():
    args, terms = _step_args(0, 2.5, 1e3, False)
    out = np.full((3, 7), np.nan)
    assert wln_step(*args, out) == (0.0, PD_OUTSIDE)
    assert np.isnan(out).all()  # nothing computed: the caller takes the numpy PD law
    np.testing.assert_array_equal(args[4], terms.pose_motion)  # but the pose is filled


@pytest.mark.parametrize("case", ["ok", "clipped", "inf_torque", "nan_qdd", "nan_bias"])
def test_command_into_is_command_terms_into_one_buffer(case):
    """The torque, the prediction and the flags of ``command_terms`` (M qdd summed in a loop
    there, by BLAS here: to 1e-12), qdd in the first row even when it is not finite."""
    rng = np.random.default_rng(8)
    mass, ddq, bias, gravity, dq = rng.normal(size=(7, 7)), *rng.normal(size=(4, 7))
    limit = np.full(7, 0.5 if case == "clipped" else 1e3)
    if case == "inf_torque":
        gravity[2], limit[2] = np.inf, np.inf
    if case == "nan_qdd":
        ddq[4] = np.nan
    if case == "nan_bias":
        bias[1] = np.nan
    out = np.full((3, 7), -1.0)
    flags = command_into(mass, ddq, bias, gravity, dq, 0.01, limit, out)
    tau, predicted, _, want = command_terms(mass, ddq, bias, gravity, np.empty(0), dq, 0.01, limit)
    assert flags == want
    np.testing.assert_array_equal(out[0], ddq)
    if case != "nan_qdd":
        np.testing.assert_allclose(out[1], tau, rtol=1e-13, atol=1e-12)
        np.testing.assert_array_equal(out[2], predicted)
    assert {"ok": 0, "clipped": 2, "inf_torque": 4, "nan_qdd": 1, "nan_bias": 4}[case] == flags
