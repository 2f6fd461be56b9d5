"""Kinematics of every built-in robot against finite differences of fk and jacobian."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from swell.errors import UnreachableError
from swell.robots import BUILTIN, load, solve_ik

ROBOTS = list(BUILTIN)


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    return load(request.param)


def _configs(robot, n=3, seed=0):
    rng = np.random.default_rng(seed)
    return [robot.random_configuration(rng, margin=0.1) for _ in range(n)]


def test_jacobian_matches_finite_differences_of_fk(robot):
    h = 1e-6
    for q in _configs(robot):
        jac = robot.jacobian(q)
        T0 = robot.fk(q)
        for k in range(robot.nv):
            dq = np.zeros(robot.nv)
            dq[k] = h
            Tp, Tm = robot.fk(q + dq), robot.fk(q - dq)
            lin = (Tp.translation - Tm.translation) / (2 * h)
            # angular velocity in the base frame: log of R(q+h) R(q-h)^T / 2h
            ang = pin.log3(Tp.rotation @ Tm.rotation.T) / (2 * h)
            np.testing.assert_allclose(jac[:3, k], lin, atol=1e-6)
            np.testing.assert_allclose(jac[3:, k], ang, atol=1e-6)
        assert T0.translation.shape == (3,)


def test_jacobian_dot_matches_finite_difference_along_motion(robot):
    rng = np.random.default_rng(1)
    h = 1e-6
    for q in _configs(robot):
        dq = rng.normal(size=robot.nv)
        jd = robot.jacobian_dot(q, dq)
        fd = (robot.jacobian(q + h * dq) - robot.jacobian(q - h * dq)) / (2 * h)
        np.testing.assert_allclose(jd, fd, atol=1e-6)


def test_jacobian_derivative_matches_finite_differences(robot):
    h = 1e-6
    for q in _configs(robot, n=2):
        deriv = robot.jacobian_derivative(q)
        assert deriv.shape == (robot.nv, 6, robot.nv)
        for k in range(robot.nv):
            e = np.zeros(robot.nv)
            e[k] = h
            fd = (robot.jacobian(q + e) - robot.jacobian(q - e)) / (2 * h)
            np.testing.assert_allclose(deriv[k], fd, atol=1e-6)


def test_kinematics_bundle_agrees_with_separate_calls(robot):
    q = _configs(robot, n=1)[0]
    dq = np.linspace(-0.5, 0.5, robot.nv)
    T, jac, jac_dot = robot.kinematics(q, dq)
    assert np.allclose(T.homogeneous, robot.fk(q).homogeneous)
    assert np.allclose(jac, robot.jacobian(q))
    assert np.allclose(jac_dot, robot.jacobian_dot(q, dq))
    T2, jac2 = robot.pose_and_jacobian(q)
    assert np.allclose(T2.homogeneous, T.homogeneous) and np.allclose(jac2, jac)


def test_manipulability_is_yoshikawa_measure(robot):
    q = _configs(robot, n=1)[0]
    jac = robot.jacobian(q)
    expected = np.prod(np.linalg.svd(jac, compute_uv=False))
    assert robot.manipulability(q) == pytest.approx(expected, rel=1e-9)


def test_limits_have_length_nv_and_are_ordered(robot):
    for arr in (robot.lower, robot.upper, robot.velocity_limit, robot.effort_limit):
        assert arr.shape == (robot.nv,)
    assert np.all(robot.lower < robot.upper)
    assert np.all(robot.velocity_limit > 0)
    assert len(robot.joint_names) == robot.nv


def test_other_frames_are_reachable_by_name(sawyer):
    robot = sawyer
    q = robot.neutral()
    T_l3 = robot.fk(q, frame="right_l3")
    assert not np.allclose(T_l3.translation, robot.fk(q).translation)
    assert robot.jacobian(q, frame="right_l3")[:, 4:].any() == 0


def test_ik_reaches_a_pose_and_names_an_unreachable_one(sawyer):
    q_goal = sawyer.home + 0.1
    T = sawyer.fk(q_goal)
    q = solve_ik(sawyer, T)
    np.testing.assert_allclose(sawyer.fk(q).translation, T.translation, atol=1e-5)
    far = pin.SE3(T.rotation, np.array([3.0, 0.0, 0.0]))
    with pytest.raises(UnreachableError, match="start pose .* not reachable") as err:
        solve_ik(sawyer, far, restarts=1, what="start pose")
    assert err.value.what == "start pose"
    assert err.value.residual > 1.0  # m: Sawyer reaches about 1.3 m of the 3 m
    assert f"best residual {1000 * err.value.residual:.1f} mm" in str(err.value)
