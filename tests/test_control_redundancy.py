"""Redundancy tools (App. C) against their defining properties and independent references."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swell.control.redundancy import (
    Damping,
    JointLimitWeighting,
    joint_limit_gradient,
    null_space_projector,
    scale_into_capacity,
    scale_to_limits,
    weighted_pseudoinverse,
)
from swell.spatial import quaternion_error_vector, rotation_angle

RNG = np.random.default_rng(0)


def test_weighted_pseudoinverse_is_the_weighted_least_norm_solution():
    jac = RNG.normal(size=(6, 7))
    w = RNG.uniform(0.5, 3.0, size=7)
    xd = RNG.normal(size=6)
    pinv = weighted_pseudoinverse(jac, 1.0 / w)
    np.testing.assert_allclose(jac @ pinv, np.eye(6), atol=1e-10)
    # App. C eqs. 30-31 by Lagrange multipliers, solved as one KKT system
    kkt = np.block([[np.diag(w), jac.T], [jac, np.zeros((6, 6))]])
    sol = np.linalg.solve(kkt, np.concatenate([np.zeros(7), xd]))
    np.testing.assert_allclose(pinv @ xd, sol[:7], atol=1e-10)


def test_null_space_projector_leaves_the_end_effector_still():
    jac = RNG.normal(size=(6, 7))
    pinv = weighted_pseudoinverse(jac, RNG.uniform(0.5, 2, size=7))
    proj = null_space_projector(jac, pinv)
    np.testing.assert_allclose(jac @ proj, 0.0, atol=1e-10)
    np.testing.assert_allclose(proj @ proj, proj, atol=1e-10)  # idempotent


def test_damped_least_squares_bounds_the_solution_at_a_singularity(ur3):
    robot = ur3
    q = np.zeros(6)  # UR3 straight: wrist singular
    jac = robot.jacobian(q)
    assert robot.manipulability(q) < 1e-6
    xd = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.1])
    damped = weighted_pseudoinverse(jac, damping=Damping(threshold=1e-3, max_damping=0.05)) @ xd
    assert np.all(np.isfinite(damped)) and np.linalg.norm(damped) < 10
    # far from singular the damping is off: same as the plain pseudoinverse
    q_ok = np.array([0.3, -1.2, 1.4, -1.0, -1.3, 0.2])
    jac_ok = robot.jacobian(q_ok)
    assert robot.manipulability(q_ok) > 1e-3
    np.testing.assert_allclose(
        weighted_pseudoinverse(jac_ok, damping=Damping()), np.linalg.pinv(jac_ok), atol=1e-9
    )


def test_joint_limit_gradient_matches_finite_difference_of_chan_dubey_cost():
    lower, upper = np.array([-1.0, -2.0]), np.array([2.0, 1.0])

    def cost(q):
        return np.sum((upper - lower) ** 2 / (4 * (upper - q) * (q - lower)))

    q = np.array([1.5, -1.7])
    h = 1e-7
    fd = [(cost(q + h * e) - cost(q - h * e)) / (2 * h) for e in np.eye(2)]
    np.testing.assert_allclose(joint_limit_gradient(q, lower, upper), fd, rtol=1e-5)
    mid = 0.5 * (lower + upper)
    np.testing.assert_allclose(joint_limit_gradient(mid, lower, upper), 0.0, atol=1e-12)


def test_joint_limit_weighting_penalises_only_motion_toward_a_limit():
    weighting = JointLimitWeighting(np.array([-1.0]), np.array([1.0]))
    weighting.weights(np.array([0.5]))
    assert weighting.weights(np.array([0.8]))[0] > 1.0  # toward the upper limit
    assert weighting.weights(np.array([0.6]))[0] == 1.0  # back toward the middle


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.floats(-50, 50), min_size=7, max_size=7),
    st.lists(st.floats(0.01, 5), min_size=7, max_size=7),
)
def test_scale_to_limits_keeps_direction_and_respects_limits(dq, limit):
    dq, limit = np.array(dq), np.array(limit)
    scaled, factor = scale_to_limits(dq, -limit, limit)
    assert 0.0 <= factor <= 1.0
    assert np.all(np.abs(scaled) <= limit * (1 + 1e-12))
    np.testing.assert_allclose(scaled, factor * dq)


def test_scale_into_capacity_fits_the_secondary_task():
    primary = np.array([0.5, -0.2])
    secondary = np.array([1.0, -1.0])
    out, s = scale_into_capacity(primary, secondary, -np.ones(2), np.ones(2))
    assert s == pytest.approx(0.5)
    assert np.all(np.abs(out) <= 1 + 1e-12)


def test_orientation_errors_against_pinocchio():
    import pinocchio as pin

    R = pin.exp3(np.array([0.1, -0.4, 0.2]))
    R_d = pin.exp3(np.array([0.3, 0.1, -0.2]))
    quat = pin.Quaternion(R_d @ R.T)
    sign = 1 if quat.w >= 0 else -1
    np.testing.assert_allclose(
        quaternion_error_vector(R_d, R), sign * np.array([quat.x, quat.y, quat.z]), atol=1e-12
    )
    assert rotation_angle(R_d, R) == pytest.approx(np.linalg.norm(pin.log3(R_d @ R.T)), abs=1e-12)
    stack = np.stack([R_d, R])
    assert quaternion_error_vector(stack, np.stack([R, R])).shape == (2, 3)
    # near a half turn the robust branch is used
    R_half = pin.exp3(np.array([0.0, 0.0, np.pi - 1e-5]))
    np.testing.assert_allclose(
        np.abs(quaternion_error_vector(R_half, np.eye(3))), [0, 0, 1.0], atol=1e-6
    )
