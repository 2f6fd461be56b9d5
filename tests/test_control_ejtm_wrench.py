"""EJTM's wrench terms from the frame Jacobian alone (``_ejtm_wrench.wrench_terms``, compiled,
and ``wrench_terms_numpy``) against Pinocchio's kinematics derivatives and the Jacobian
derivatives, and EJTM's compiled step against its numpy pieces."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from control_scenes import tick
from swell.control import _ejtm_kernel
from swell.control._ejtm_wrench import (
    ejtm_gradient,
    one_dof_joints,
    torque_weighting,
    wrench_rotation,
    wrench_terms,
    wrench_terms_numpy,
    wrench_terms_pinocchio,
)
from swell.control.ejtm import EJTM
from swell.control.wln_external import WLNExternal
from swell.robots import ExternalWrench
from swell.robots.wrench import frame_jacobian, wrench_joint_torque

R_BASE = pin.rpy.rpyToMatrix(0.1, -0.2, 0.3)
W1 = np.array([1.0, -2.0, 3.0, 0.4, 0.5, -0.6])
NOZZLE = ExternalWrench(np.array([0, 0, 25.0, 0, 0.2, 0]), "nozzle", "local")
CASES = {
    "sawyer payload": ("sawyer", ExternalWrench.payload(3.0)),
    "sawyer base": ("sawyer", ExternalWrench(W1, None, "base")),
    "sawyer local": ("sawyer", ExternalWrench(W1[::-1], None, "local")),
    "blasting nozzle": ("blasting", NOZZLE),
    "blasting payload": ("blasting", ExternalWrench.payload(2.0, frame="nozzle")),
}


def _robot(which, sawyer, blasting):
    return sawyer if which == "sawyer" else blasting


@pytest.mark.parametrize("case", list(CASES))
def test_wrench_terms_agree_with_pinocchio_and_the_jacobian_derivatives(case, sawyer, blasting):
    """Kernel, numpy form, Pinocchio's kinematics-derivative route and the gradient from the
    exact Jacobian derivatives agree, world, base and local wrenches, virtual (prismatic) joints
    too; the compiled torque and gradient equal ``wrench_joint_torque``'s and ``ejtm_gradient``."""
    which, wrench = CASES[case]
    robot = _robot(which, sawyer, blasting)
    assert one_dof_joints(robot)
    rng = np.random.default_rng(4)
    weight = torque_weighting(robot.effort_limit)
    local = wrench.expressed_in == "local"
    fid = wrench.frame_id(robot)
    for _ in range(3):
        q = robot.random_configuration(rng)
        R = pin.exp3(0.3 * rng.standard_normal(3))
        ext_pin, cost_pin, grad_pin = wrench_terms_pinocchio(robot, q, wrench, weight, R)
        jac = frame_jacobian(robot, q, fid)
        rotation = wrench_rotation(robot, wrench, fid, R)
        ext_np, cost_np, grad_np = wrench_terms_numpy(jac, wrench.wrench, rotation, weight, local)
        ext, grad = np.full(robot.nv, np.nan), np.full(robot.nv, np.nan)
        cost = wrench_terms(jac, wrench.wrench, rotation, weight, local, ext, grad)
        expected = ejtm_gradient(robot, q, wrench, weight, R)
        scale = np.abs(expected).max()
        assert scale > 1e-6  # a gradient worth comparing
        for g in (grad, grad_np, grad_pin):
            np.testing.assert_allclose(g, expected, rtol=0, atol=1e-12 * scale)
        torque = wrench_joint_torque(robot, q, wrench, R)
        for e in (ext, ext_np, ext_pin):
            np.testing.assert_allclose(e, torque, rtol=0, atol=1e-12)
        assert cost == pytest.approx(cost_pin, rel=1e-12)
        assert cost_np == pytest.approx(cost_pin, rel=1e-12)


def test_a_zero_wrench_has_no_gradient(sawyer):
    jac = sawyer.jacobian(sawyer.home)
    ext, grad = np.full(7, np.nan), np.full(7, np.nan)
    weight = torque_weighting(sawyer.effort_limit)
    assert wrench_terms(jac, np.zeros(6), np.eye(3), weight, True, ext, grad) == 0.0
    assert not ext.any() and not grad.any()
    ext_np, cost_np, grad_np = wrench_terms_numpy(jac, np.zeros(6), np.eye(3), weight, True)
    assert cost_np == 0.0 and not ext_np.any() and not grad_np.any()


def _ticks(robot, n, seed):
    rng = np.random.default_rng(seed)
    q = robot.random_configuration(rng, 0.3)
    dq = 0.2 * rng.normal(size=robot.nv)
    if robot.virtual.any():
        dq[robot.virtual] = 0.0
    for _ in range(n):
        yield tick(robot, q, dq, R_BASE, (0.01, -0.01, 0.005), np.zeros(6))
        dq = dq + 0.01 * rng.normal(size=robot.nv)
        q = robot.integrate(q, dq, 0.01)


@pytest.mark.parametrize("case", ["sawyer payload", "sawyer local", "blasting nozzle"])
def test_compiled_step_agrees_with_the_numpy_pieces(case, sawyer, blasting):
    """EJTM's one compiled call per tick (wrench terms from the shared or the frame's own
    Jacobian, C + C^T inside) gives the torques of its numpy pieces (Pinocchio's kinematics
    derivatives for the gradient), tick after tick."""
    which, wrench = CASES[case]
    robot = _robot(which, sawyer, blasting)
    compiled = EJTM(robot, 0.01, wrench, alpha=10.0, beta=1.0, gamma=0.2)
    pieces = EJTM(robot, 0.01, wrench, alpha=10.0, beta=1.0, gamma=0.2)
    pieces._compiled = False  # the numpy path, as for a Damping subclass
    assert compiled._shares_jacobian == (case == "sawyer payload")
    for arm, base, ref in _ticks(robot, 8, 2):
        got = compiled.step(arm, base, None, ref)
        want = pieces.step(arm, base, None, ref)
        np.testing.assert_allclose(got.joint_torque, want.joint_torque, rtol=0, atol=1e-9)
        np.testing.assert_allclose(
            got.joint_acceleration, want.joint_acceleration, rtol=0, atol=1e-9
        )
        assert got.status == want.status


@pytest.mark.parametrize("case", ["sawyer payload", "sawyer local", "blasting nozzle"])
def test_wln_external_applies_the_wrench_torque(case, sawyer, blasting):
    """WLN with the wrench (its J^T R w from the tick's end-effector Jacobian for a world
    wrench at the end-effector, else the frame's own) commands M qdd + tau_c + tau_b + tau_g +
    J^T R w (Eq. 6.1) with ``wrench_joint_torque``'s J^T R w, on a tilted base."""
    which, wrench = CASES[case]
    robot = _robot(which, sawyer, blasting)
    ctrl = WLNExternal(robot, 0.01, wrench, gamma=0.2)
    assert ctrl._shares_jacobian == (case == "sawyer payload")
    for arm, base, ref in _ticks(robot, 3, 5):
        ctrl.step(arm, base, None, ref)
        t, d = ctrl.last_terms, ctrl.diagnostics
        ext = wrench_joint_torque(robot, arm.q, wrench, R_BASE)
        assert np.abs(ext).max() > 1.0
        expected = t.mass @ d.joint_acceleration + t.bias + t.gravity + ext
        np.testing.assert_allclose(d.torque_demand, expected, rtol=0, atol=1e-9)


def test_compiled_step_clips_and_names_the_joints_beyond_their_limit(sawyer):
    """With low effort limits the compiled tick's torque is clipped, counted and the joints over
    their limit named (found from the demand the tick returns, as the numpy path does)."""
    limit = np.full(7, 2.0)
    compiled = EJTM(sawyer, 0.01, CASES["sawyer payload"][1], effort_limit=limit)
    pieces = EJTM(sawyer, 0.01, CASES["sawyer payload"][1], effort_limit=limit)
    pieces._compiled = False
    for arm, base, ref in _ticks(sawyer, 2, 7):
        got = compiled.step(arm, base, None, ref)
        want = pieces.step(arm, base, None, ref)
        demand = compiled.diagnostics.torque_demand
        over = np.flatnonzero(np.abs(demand) > limit).tolist()
        assert over and got.saturated
        assert got.status.startswith(f"torque_clipped: joints {over}")
        assert got.status == want.status
        np.testing.assert_allclose(got.joint_torque, np.clip(demand, -limit, limit), atol=0)
    assert compiled.diagnostics.torque_clips == pieces.diagnostics.torque_clips == 2


def test_compiled_step_takes_numpys_pd_law_beyond_the_kernels_log3(sawyer, monkeypatch):
    """A reference turned 150 degrees from the end-effector (beyond the PD kernel's log3): the
    compiled step falls back to ``pin.log3``'s PD law (``ejtm_tick`` on its a_des) and still
    gives the numpy pieces' torque."""
    fallbacks = []
    tick_kernel = _ejtm_kernel.ejtm_tick
    monkeypatch.setattr(
        _ejtm_kernel, "ejtm_tick", lambda *args: fallbacks.append(1) or tick_kernel(*args)
    )
    wrench = CASES["sawyer payload"][1]
    compiled = EJTM(sawyer, 0.01, wrench, alpha=10.0, beta=1.0, gamma=0.2)
    pieces = EJTM(sawyer, 0.01, wrench, alpha=10.0, beta=1.0, gamma=0.2)
    pieces._compiled = False
    turn = pin.exp3(np.deg2rad(150.0) * np.array([0.6, 0.0, 0.8]))
    for arm, base, ref in _ticks(sawyer, 3, 4):
        ref.rotations[0] = turn @ ref.rotations[0]
        got = compiled.step(arm, base, None, ref)
        want = pieces.step(arm, base, None, ref)
        np.testing.assert_allclose(got.joint_torque, want.joint_torque, rtol=0, atol=1e-9)
        assert got.status == want.status
    assert len(fallbacks) == 3
