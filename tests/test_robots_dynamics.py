"""Moving-base dynamics against independent references (Eqs. 1.2, 5.8, 6.1)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from swell.control import WLN
from swell.errors import InvalidArgumentError
from swell.robots import (
    STANDARD_GRAVITY,
    BaseState,
    ExternalWrench,
    coriolis_matrix,
    coriolis_torque,
    forward_dynamics,
    gravity_torque,
    load,
    mass_matrix,
    torque_split,
)
from swell.robots.validation import check_vector
from swell.sim.torque_plant import TorquePlant

G = np.array([0.0, 0.0, -9.80665])


@pytest.fixture(scope="module", params=["sawyer", "ur3", "robolink"])
def robot(request):
    return load(request.param)


def _state(robot, seed=0):
    rng = np.random.default_rng(seed)
    q = robot.random_configuration(rng, margin=0.1)
    return q, rng.normal(size=robot.nv), rng.normal(size=robot.nv)


def _moving_base(seed=3):
    rng = np.random.default_rng(seed)
    rot = pin.exp3(rng.normal(size=3) * 0.3)
    return BaseState(rot, rng.normal(size=6), rng.normal(size=6))


def test_mass_matrix_symmetric_positive_definite(robot):
    q, _, _ = _state(robot)
    mat = mass_matrix(robot, q)
    np.testing.assert_allclose(mat, mat.T, atol=1e-12)
    assert np.linalg.eigvalsh(mat).min() > 0


def test_split_sums_to_full_rnea(robot):
    q, dq, ddq = _state(robot)
    base = _moving_base()
    wrench = ExternalWrench(np.array([1.0, -2.0, 3.0, 0.1, 0.2, -0.3]), None, "world")
    s = torque_split(robot, q, dq, ddq, base, G, wrench)
    total = s.inertial + s.coriolis + s.gravity + s.base + s.external
    np.testing.assert_allclose(total, s.total, atol=1e-9)


def test_gravity_part_equals_generalized_gravity_for_the_tilt(robot):
    q, dq, ddq = _state(robot)
    base = _moving_base()
    s = torque_split(robot, q, dq, ddq, base, G, ExternalWrench(np.ones(6), None, "local"))
    expected = gravity_torque(robot, q, base.R_world_base.T @ G)
    np.testing.assert_allclose(s.gravity, expected, atol=1e-9)


def test_coriolis_part_is_C_times_dq(robot):
    q, dq, _ = _state(robot)
    np.testing.assert_allclose(
        coriolis_torque(robot, q, dq), coriolis_matrix(robot, q, dq) @ dq, atol=1e-9
    )
    s = torque_split(robot, q, dq, np.zeros(robot.nv), BaseState(), G)
    np.testing.assert_allclose(s.coriolis, coriolis_matrix(robot, q, dq) @ dq, atol=1e-9)


def test_base_torque_is_zero_for_a_still_base(robot):
    q, dq, ddq = _state(robot)
    s = torque_split(robot, q, dq, ddq, BaseState.still(pin.exp3(np.array([0.2, -0.1, 0.4]))), G)
    np.testing.assert_allclose(s.base, 0.0, atol=1e-9)


def test_base_accelerating_up_equals_stronger_gravity(robot):
    """Fig. 1.5: a base accelerating up at a is like gravity g + a on a still base."""
    q, dq, ddq = _state(robot)
    a = 3.0
    up = BaseState(np.eye(3), np.zeros(6), np.array([0, 0, a, 0, 0, 0]))
    moving = torque_split(robot, q, dq, ddq, up, G)
    still = torque_split(robot, q, dq, ddq, BaseState(), np.array([0, 0, -(9.80665 + a)]))
    np.testing.assert_allclose(moving.total, still.total, atol=1e-9)
    np.testing.assert_allclose(moving.base, still.gravity - moving.gravity, atol=1e-9)


def test_base_torque_matches_finite_difference_of_momentum_free_flyer(robot):
    """tau_b against an independent derivation: M_qb bdd + C_qb bd from the free-flyer CRBA
    and a finite difference of the free-flyer bias over the base velocity."""
    q, dq, ddq = _state(robot)
    base = _moving_base()
    s = torque_split(robot, q, dq, ddq, base, G)
    ff_model, ff_data = robot.free_flyer()
    v_b, a_b = base.free_flyer_velocity()
    q_ff = np.concatenate([np.zeros(3), pin.Quaternion(base.R_world_base).coeffs(), q])
    M_full = pin.crba(ff_model, ff_data, q_ff).copy()
    M_full = np.triu(M_full) + np.triu(M_full, 1).T
    ff_model.gravity.linear = np.zeros(3)
    bias = pin.nonLinearEffects(ff_model, ff_data, q_ff, np.concatenate([v_b, dq]))[6:]
    bias_still = pin.nonLinearEffects(ff_model, ff_data, q_ff, np.concatenate([0 * v_b, dq]))[6:]
    expected = M_full[6:, :6] @ a_b + (bias - bias_still)
    np.testing.assert_allclose(s.base, expected, atol=1e-8)


def test_base_wrench_of_a_still_arm_is_its_weight(robot):
    q = robot.neutral()
    s = torque_split(robot, q, np.zeros(robot.nv), np.zeros(robot.nv), BaseState(), G)
    total_mass = sum(inertia.mass for inertia in robot.model.inertias)
    np.testing.assert_allclose(s.base_wrench[:3], -total_mass * G, atol=1e-9)


def test_external_part_is_what_the_wrench_adds_to_the_rnea(robot):
    q, dq, ddq = _state(robot)
    base = _moving_base()
    for where in ("base", "world", "local"):
        wrench = ExternalWrench(np.array([0.0, 0.0, 25.0, 0.0, 0.0, 0.0]), None, where)
        with_w = torque_split(robot, q, dq, ddq, base, G, wrench)
        without = torque_split(robot, q, dq, ddq, base, G)
        np.testing.assert_allclose(with_w.total - without.total, with_w.external, atol=1e-9)
        assert np.abs(with_w.external).max() > 1e-3


def test_inverse_then_forward_dynamics_returns_ddq(robot):
    q, dq, ddq = _state(robot)
    base = _moving_base()
    wrench = ExternalWrench(np.array([2.0, 0.0, -1.0, 0.0, 0.3, 0.0]), None, "base")
    tau = torque_split(robot, q, dq, ddq, base, G, wrench).total
    np.testing.assert_allclose(forward_dynamics(robot, q, dq, tau, base, G, wrench), ddq, atol=1e-8)


def test_power_balance_of_a_free_arm(sawyer):
    """Energy balance: with tau = 0 on a still base, d/dt(kinetic + potential) = 0."""
    robot = sawyer
    q, dq, _ = _state(robot, seed=5)
    ddq = forward_dynamics(robot, q, dq, np.zeros(7), BaseState(), G)
    mat = mass_matrix(robot, q)
    h = 1e-6
    dmat = (mass_matrix(robot, q + h * dq) - mass_matrix(robot, q - h * dq)) / (2 * h)
    kinetic_rate = dq @ mat @ ddq + 0.5 * dq @ dmat @ dq
    potential_rate = gravity_torque(robot, q, G) @ dq
    assert kinetic_rate + potential_rate == pytest.approx(0.0, abs=1e-8)


def test_blasting_arm_massless_joints_handled_as_eq_6_23(blasting):
    robot = blasting
    rng = np.random.default_rng(2)
    q = robot.random_configuration(rng, margin=0.1)
    dq = rng.normal(size=9) * 0.3
    mat = mass_matrix(robot, q)
    assert np.linalg.matrix_rank(mat) == 6
    np.testing.assert_allclose(mat[6:, :], 0.0, atol=1e-12)
    ddq = rng.normal(size=9)
    wrench = ExternalWrench(np.array([0, 0, 25.0, 0, 0, 0]), "nozzle", "local")
    tau = torque_split(robot, q, dq, ddq, BaseState(), G, wrench).total
    np.testing.assert_allclose(tau[6:], 0.0, atol=1e-9)  # massless and the force acts before them
    back = forward_dynamics(robot, q, dq, tau, BaseState(), G, wrench, virtual_acceleration=ddq[6:])
    np.testing.assert_allclose(back, ddq, atol=1e-8)


@pytest.mark.parametrize("bad", [np.full(7, np.nan), np.zeros(5)])
def test_bad_dynamics_input_is_a_clear_error(bad, sawyer):
    z = np.zeros(7)
    with pytest.raises(InvalidArgumentError, match="ddq") as err:
        torque_split(sawyer, z, z, bad)
    assert err.value.name == "ddq"
    with pytest.raises(InvalidArgumentError, match="twist_world"):
        BaseState(np.eye(3), np.r_[0, 0, np.nan, 0, 0, 0], np.zeros(6))
    with pytest.raises(InvalidArgumentError, match="not a rotation"):
        BaseState(np.ones((3, 3)))


def test_gravity_constant_is_read_only_and_never_shared(sawyer):
    """STANDARD_GRAVITY is one read-only value; whoever keeps a gravity keeps a copy."""
    assert not STANDARD_GRAVITY.flags.writeable
    np.testing.assert_array_equal(STANDARD_GRAVITY, [0.0, 0.0, -9.80665])
    with pytest.raises(ValueError, match="read-only"):
        STANDARD_GRAVITY[2] = -1.0
    wln = WLN(sawyer, 0.01)
    plant = TorquePlant(sawyer, 0.01, sawyer.home)
    for kept in (wln.gravity_world, plant.gravity_world):
        assert kept is not STANDARD_GRAVITY and not np.shares_memory(kept, STANDARD_GRAVITY)
        np.testing.assert_array_equal(kept, STANDARD_GRAVITY)
    wln.gravity_world[2] = -1.0  # one controller's gravity is its own
    assert STANDARD_GRAVITY[2] == -9.80665 and WLN(sawyer, 0.01).gravity_world[2] == -9.80665
    given = np.array([0.0, 0.0, -3.7])
    checked = check_vector(given, 3, "g")
    assert checked is not given and not np.shares_memory(checked, given)
