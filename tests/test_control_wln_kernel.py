"""WLN's compiled kernel (``_wln_kernel.wln_qdd``) against its numpy form and Eq. 5.12."""

from __future__ import annotations

import numpy as np
import pytest

from swell.control._wln_kernel import wln_qdd, wln_qdd_numpy, wln_tick, wln_tick_numpy
from swell.control.acceleration import torque_terms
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
