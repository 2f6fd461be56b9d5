"""Torque-level control of Chapter 5: Eq. 5.20 frames, WLN (5.11-5.12), PJTM (5.13-5.19)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from control_scenes import tick
from swell.control import ArmState, StaticForecast
from swell.control.acceleration import (
    AccelerationReference,
    PDGains,
    pd_acceleration,
    torque_terms,
)
from swell.control.joint_limits import limit_penalty
from swell.control.pjtm import (
    PJTM,
    mass_matrix_derivative,
    mean_gravity_change,
    mean_gravity_change_base,
)
from swell.control.redundancy import (
    Damping,
    WeightedPseudoinverse,
    joint_limit_gradient,
    null_space_projector,
    resolve_acceleration,
    weighted_pseudoinverse,
)
from swell.control.wln import WLN, wln_acceleration
from swell.robots import STANDARD_GRAVITY, BaseState, gravity_torque, manipulability, mass_matrix

DT = 0.01


def _wln(terms, xdd, dq, gamma):
    """Eq. 5.12 for these terms and task acceleration xdd (exact pseudoinverse)."""
    res = WeightedPseudoinverse(terms.jacobian, terms.mass_inv)
    task = xdd - terms.jacobian_dot @ dq
    return wln_acceleration(res, task, terms.mass_inv, terms.bias, dq, gamma)


def _pjtm(terms, mdot, xdd, dq, dq_r, ddq_r):
    """Eq. 5.14 for these terms (W = M, exact pseudoinverse)."""
    res = WeightedPseudoinverse(terms.jacobian, terms.mass_inv)
    task = xdd - terms.jacobian_dot @ dq
    return resolve_acceleration(
        res, task, terms.jacobian_dot, terms.mass_inv, dq, dq_r, ddq_r, mass_dot=mdot
    )


def _state(robot, seed=0):
    rng = np.random.default_rng(seed)
    q = robot.home + 0.2 * rng.standard_normal(robot.nv)
    dq = 0.5 * rng.standard_normal(robot.nv)
    R = pin.exp3(0.2 * rng.standard_normal(3))
    base = BaseState(
        R, rng.standard_normal(6) * [0.3, 0.3, 0.3, 0.4, 0.4, 0.4], rng.standard_normal(6)
    )
    return rng, q, dq, base


def _world_twist(robot, q_ff, v_ff):
    ff_model, ff_data = robot.free_flyer()
    fid = ff_model.getFrameId(robot.ee_frame)
    pin.forwardKinematics(ff_model, ff_data, q_ff, v_ff)
    pin.updateFramePlacements(ff_model, ff_data)
    v = pin.getFrameVelocity(ff_model, ff_data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    return np.concatenate((v.linear, v.angular))


def test_world_acceleration_matches_finite_differences(sawyer):
    """a_world = drift + R J qdd is d/dt of the world end-effector twist along the true motion."""
    rng, q, dq, base = _state(sawyer, 1)
    ddq = rng.standard_normal(sawyer.nv)
    p_base = np.array([0.3, -0.2, 0.1])
    terms = torque_terms(sawyer, q, dq, base, p_base)
    ff_model, _ = sawyer.free_flyer()
    v_b, a_b = base.free_flyer_velocity()
    q_ff = np.concatenate((p_base, pin.Quaternion(base.R_world_base).coeffs(), q))
    v_ff = np.concatenate((v_b, dq))
    a_ff = np.concatenate((a_b, ddq))
    h = 1e-5

    def twist_at(s):
        qs = pin.integrate(ff_model, q_ff, s * v_ff + 0.5 * s * s * a_ff)
        return _world_twist(sawyer, qs, v_ff + s * a_ff)

    fd = (twist_at(h) - twist_at(-h)) / (2 * h)
    np.testing.assert_allclose(terms.world_acceleration(ddq), fd, atol=1e-5)
    np.testing.assert_allclose(terms.ee_twist_world, twist_at(0.0), atol=1e-12)
    # without the base motion the drift would be wrong: the test can tell
    still = torque_terms(sawyer, q, dq, BaseState(base.R_world_base), p_base)
    assert np.abs(still.world_acceleration(ddq) - fd).max() > 1e-2


def test_drift_has_the_base_terms_of_eq_5_20(sawyer):
    """With the arm still, a_ee = dv_b + dw_b x r + w_b x (w_b x r), dw_ee = dw_b (Eq. 5.20)."""
    _, q, _, base = _state(sawyer, 2)
    terms = torque_terms(sawyer, q, np.zeros(sawyer.nv), base, np.zeros(3))
    r = terms.T_world_ee.translation
    w, dw = base.twist_world[3:], base.acceleration_world[3:]
    lin = base.acceleration_world[:3] + np.cross(dw, r) + np.cross(w, np.cross(w, r))
    np.testing.assert_allclose(terms.drift_world, np.concatenate((lin, dw)), atol=1e-10)


def test_pd_task_acceleration_is_realised_exactly(sawyer):
    """J qdd + Jdot qd = xdd from Eq. 5.20 gives the desired world acceleration a_des."""
    rng, q, dq, base = _state(sawyer, 3)
    terms = torque_terms(sawyer, q, dq, base, np.zeros(3))
    T = terms.T_world_ee
    ref = AccelerationReference(
        (T.translation + [0.01, -0.02, 0.005])[None],
        (T.rotation @ pin.exp3(np.array([0.02, 0.0, -0.01])))[None],
        rng.standard_normal(6) * 0.1,
        rng.standard_normal(6),
    )
    a_des, xdd = pd_acceleration(terms, ref, PDGains())
    ddq = _wln(terms, xdd, dq, 0.5)
    np.testing.assert_allclose(terms.world_acceleration(ddq), a_des, atol=1e-8)
    # PD terms present: with zero gains only the feedforward is left
    a_ff, _ = pd_acceleration(terms, ref, PDGains(0.0, 0.0, 0.0, 0.0))
    np.testing.assert_allclose(a_ff, ref.acceleration_world)
    assert np.abs(a_des - a_ff).max() > 0.1


@pytest.mark.parametrize("gamma", [0.0, 0.7])
def test_wln_is_the_kkt_minimiser(sawyer, gamma):
    """Eq. 5.11 / 5.12 equal min 1/2 tau'^T M^-1 tau' s.t. J qdd = xdd - Jdot qd (5.9-5.10)."""
    rng, q, dq, base = _state(sawyer, 4)
    terms = torque_terms(sawyer, q, dq, base)
    J, Jd, M = terms.jacobian, terms.jacobian_dot, terms.mass
    xdd = rng.standard_normal(6)
    h = terms.bias + gamma * M @ dq  # tau' = M qdd + tau_c + tau_b + gamma M qd
    n = sawyer.nv
    kkt = np.block([[M, J.T], [J, np.zeros((6, 6))]])
    sol = np.linalg.solve(kkt, np.concatenate((-h, xdd - Jd @ dq)))
    ddq = _wln(terms, xdd, dq, gamma)
    np.testing.assert_allclose(ddq, sol[:n], atol=1e-8)
    # it is a minimiser: a feasible perturbation in the null space costs more
    N = null_space_projector(J, weighted_pseudoinverse(J, terms.mass_inv))
    other = ddq + N @ rng.standard_normal(n)

    def cost(a):
        tau = M @ a + h
        return tau @ terms.mass_inv @ tau

    assert cost(other) > cost(ddq)


def test_wln_null_space_acceleration(sawyer):
    """The null-space part of Eq. 5.12 is -N_W (M^-1 (tau_c + tau_b) + gamma qd)."""
    rng, q, dq, base = _state(sawyer, 5)
    terms = torque_terms(sawyer, q, dq, base)
    J = terms.jacobian
    pinv = weighted_pseudoinverse(J, terms.mass_inv)
    N = null_space_projector(J, pinv)
    ddq = _wln(terms, np.zeros(6), dq, 2.0)
    np.testing.assert_allclose(N @ ddq, -N @ (terms.mass_inv @ terms.bias + 2.0 * dq), atol=1e-9)


def test_mass_matrix_derivative_matches_finite_differences(sawyer):
    _, q, dq, _ = _state(sawyer, 6)
    h = 1e-6
    fd = (mass_matrix(sawyer, q + h * dq) - mass_matrix(sawyer, q - h * dq)) / (2 * h)
    np.testing.assert_allclose(mass_matrix_derivative(sawyer, q, dq), fd, atol=1e-6)


def _pjtm_inputs(sawyer, seed):
    rng, q, dq, base = _state(sawyer, seed)
    terms = torque_terms(sawyer, q, dq, base)
    mdot = mass_matrix_derivative(sawyer, q, dq)
    return rng, q, dq, terms, mdot


def test_pjtm_task_acceleration_is_exact_for_any_null_space_state(sawyer):
    rng, q, dq, terms, mdot = _pjtm_inputs(sawyer, 7)
    J, Jd = terms.jacobian, terms.jacobian_dot
    xdd = rng.standard_normal(6)
    for _ in range(3):
        dq_r, ddq_r = rng.standard_normal(sawyer.nv), rng.standard_normal(sawyer.nv)
        ddq = _pjtm(terms, mdot, xdd, dq, dq_r, ddq_r)
        np.testing.assert_allclose(J @ ddq + Jd @ dq, xdd, atol=1e-9)


def test_pjtm_is_the_time_derivative_of_the_velocity_law(sawyer):
    """While Eq. 5.13 holds (N_W qd = N_W qd_r), Eq. 5.14 equals d/dt [J_W^+ xd + N_W qd_r]
    along the motion (W = M(q) varying too): the null-space velocity follows the task."""
    rng, q, dq, terms, mdot = _pjtm_inputs(sawyer, 8)
    J, Jd = terms.jacobian, terms.jacobian_dot
    pinv = weighted_pseudoinverse(J, terms.mass_inv)
    dq_r = dq + pinv @ rng.standard_normal(6)  # same null-space part as dq, so Eq. 5.13 holds
    xd = J @ dq
    np.testing.assert_allclose(pinv @ xd + null_space_projector(J, pinv) @ dq_r, dq, atol=1e-10)
    xdd, ddq_r = rng.standard_normal(6), rng.standard_normal(sawyer.nv)
    ddq = _pjtm(terms, mdot, xdd, dq, dq_r, ddq_r)

    def law(s):
        qs = q + s * dq
        Js = sawyer.jacobian(qs)
        pinv_s = weighted_pseudoinverse(Js, np.linalg.inv(mass_matrix(sawyer, qs)))
        return pinv_s @ (xd + s * xdd) + null_space_projector(Js, pinv_s) @ (dq_r + s * ddq_r)

    h = 1e-6
    np.testing.assert_allclose(ddq, (law(h) - law(-h)) / (2 * h), atol=1e-5)
    # the curvature term matters: leaving it out misses the derivative
    plain = pinv @ (xdd - Jd @ dq) + null_space_projector(J, pinv) @ ddq_r
    assert np.abs(plain - ddq).max() > 1e-3


def test_mean_gravity_change_by_hand():
    """Eq. 5.17 for base rolls of 0.1 and 0.3 rad about x from level, and Eqs. 5.18-5.19."""
    g = 9.80665
    rolls = [0.1, 0.3]
    R_fc = np.array([pin.rpy.rpyToMatrix(a, 0.0, 0.0) for a in rolls])
    # R_x(a)^T [0, 0, -g] = [0, -g sin a, -g cos a]
    expected = np.array([0.0, -g * np.mean(np.sin(rolls)), -g * (np.mean(np.cos(rolls)) - 1.0)])
    delta = mean_gravity_change(np.eye(3), R_fc, STANDARD_GRAVITY)
    np.testing.assert_allclose(delta, expected, atol=1e-12)
    g_b = np.einsum("lkj,k->lj", R_fc, STANDARD_GRAVITY)
    np.testing.assert_allclose(mean_gravity_change_base(STANDARD_GRAVITY, g_b), expected)
    with pytest.raises(ValueError, match="R_world_base_forecast"):
        mean_gravity_change(np.eye(3), np.eye(3))
    with pytest.raises(ValueError, match="gravity_base_forecast"):
        mean_gravity_change_base(STANDARD_GRAVITY, np.zeros(3))


def test_pjtm_gravity_torque_uses_the_predicted_change(sawyer):
    """Delta tau_g of Eq. 5.15 is tau_g evaluated with Delta g (Eq. 5.17) in place of g."""
    q = sawyer.home
    arm, base, ref = tick(sawyer, q)
    L = 4
    R_fc = np.array([pin.rpy.rpyToMatrix(0.02 * (i + 1), 0.0, 0.0) for i in range(L)])
    fc = StaticForecast(np.zeros((L, 3)), R_fc)
    pjtm, flat = PJTM(sawyer, DT, horizon=L, gamma=0.0), PJTM(sawyer, DT, horizon=0, gamma=0.0)
    pjtm.step(arm, base, fc, ref)
    flat.step(arm, base, None, ref)
    delta_g = mean_gravity_change(np.eye(3), R_fc)
    np.testing.assert_allclose(pjtm.diagnostics.gravity_change, delta_g)
    # at rest, tau_c = tau_b = 0: the null-space accelerations differ by N_W M^-1 Delta tau_g
    terms = pjtm.last_terms
    N = null_space_projector(terms.jacobian, weighted_pseudoinverse(terms.jacobian, terms.mass_inv))
    diff = pjtm.diagnostics.joint_acceleration - flat.diagnostics.joint_acceleration
    np.testing.assert_allclose(
        diff, N @ terms.mass_inv @ gravity_torque(sawyer, q, delta_g), atol=1e-9
    )
    assert np.abs(diff).max() > 1e-4
    # gravity_sign=-1 (Eq. 24 read by its formula) mirrors the null-space response
    follow = PJTM(sawyer, DT, horizon=L, gamma=0.0, gravity_sign=-1)
    follow.step(arm, base, fc, ref)
    np.testing.assert_allclose(
        follow.diagnostics.joint_acceleration - flat.diagnostics.joint_acceleration,
        -diff,
        atol=1e-9,
    )
    with pytest.raises(ValueError, match="gravity_sign"):
        PJTM(sawyer, DT, horizon=L, gravity_sign=0.5)


def test_controllers_clip_torque_and_say_so(sawyer):
    arm, base, ref = tick(sawyer, sawyer.home)
    limit = np.full(sawyer.nv, 1.0)
    for ctrl in (WLN(sawyer, DT, effort_limit=limit), PJTM(sawyer, DT, effort_limit=limit)):
        cmd = ctrl.step(arm, base, None, ref)
        assert cmd.saturated and cmd.status.startswith("torque_clipped")
        assert np.all(np.abs(cmd.joint_torque) <= limit + 1e-12)
        assert ctrl.diagnostics.torque_clips == 1
        assert np.abs(ctrl.diagnostics.torque_demand).max() > 1.0
    cmd = WLN(sawyer, DT).step(arm, base, None, ref)
    assert not cmd.saturated and cmd.status == "ok"
    # holding still at rest: the torque is the gravity torque
    np.testing.assert_allclose(
        cmd.joint_torque, gravity_torque(sawyer, sawyer.home, STANDARD_GRAVITY), atol=1e-8
    )


def test_damped_least_squares_is_reported(sawyer):
    arm, base, ref = tick(sawyer, sawyer.home)
    ctrl = PJTM(sawyer, DT, damping=Damping(threshold=10.0, max_damping=0.05))
    cmd = ctrl.step(arm, base, None, ref)
    assert "damped" in cmd.status and cmd.fallback and ctrl.diagnostics.damped_steps == 1


def test_missing_base_state_is_reported(sawyer):
    from swell.control import BaseMeasurement, Reference

    arm, base, _ = tick(sawyer, sawyer.home)
    T = sawyer.fk(sawyer.home)
    ctrl = WLN(sawyer, DT)
    cmd = ctrl.step(
        arm,
        BaseMeasurement(base.T_world_base),
        None,
        Reference(T.translation[None], T.rotation[None]),
    )
    assert "base_state_incomplete" in cmd.status and ctrl.diagnostics.incomplete_base_states == 1


def test_bad_input_names_the_argument(sawyer):
    arm, base, ref = tick(sawyer, sawyer.home)
    with pytest.raises(ValueError, match="gamma"):
        WLN(sawyer, DT, gamma=-0.1)
    with pytest.raises(ValueError, match="gamma"):
        PJTM(sawyer, DT, gamma=float("nan"))
    with pytest.raises(ValueError, match="horizon"):
        PJTM(sawyer, DT, horizon=-1)
    with pytest.raises(ValueError, match="dt"):
        WLN(sawyer, 0.0)
    with pytest.raises(ValueError, match="effort_limit"):
        WLN(sawyer, DT, effort_limit=np.ones(3))
    bad_q = arm.q.copy()
    bad_q[2] = np.nan
    # a bad value is not a caller mistake: the safe command, naming the element
    cmd = WLN(sawyer, DT).step(ArmState(bad_q, arm.dq), base, None, ref)
    assert cmd.status == "hold: non-finite joint position arm.q[2]" and cmd.fallback
    with pytest.raises(ValueError, match="arm.dq"):
        WLN(sawyer, DT).step(ArmState(arm.q, np.zeros(3)), base, None, ref)
    pjtm = PJTM(sawyer, DT, horizon=5)
    with pytest.raises(ValueError, match="needs a base forecast"):
        pjtm.step(arm, base, None, ref)
    with pytest.raises(ValueError, match="forecast.rotations"):
        pjtm.step(arm, base, StaticForecast(np.zeros((2, 3)), np.tile(np.eye(3), (2, 1, 1))), ref)
    nan_fc = StaticForecast(np.zeros((5, 3)), np.full((5, 3, 3), np.nan))
    cmd = pjtm.step(arm, base, nan_fc, ref)
    assert "forecast_rejected" in cmd.status and pjtm.diagnostics.forecast_rejections == 1


# ---------------------------------------------------------------------- fast paths (performance)
def test_terms_match_the_two_rnea_form(sawyer):
    """torque_terms (one RNEA, base-aligned frame, generalized gravity, Cholesky M^-1) gives the
    numbers of the direct form: two world-frame free-flyer RNEAs, np.linalg.inv, FK with R."""
    _, q, dq, base = _state(sawyer, 7)
    p = np.array([0.3, -0.2, 0.1])
    g = STANDARD_GRAVITY
    terms = torque_terms(sawyer, q, dq, base, p, g)
    ff_model, ff_data = sawyer.free_flyer()
    v_b, a_b = base.free_flyer_velocity()
    q_ff = np.concatenate((p, pin.Quaternion(base.R_world_base).coeffs(), q))
    v_ff, a_ff = np.concatenate((v_b, dq)), np.concatenate((a_b, np.zeros(sawyer.nv)))
    ff_model.gravity.linear = np.zeros(3)
    bias = pin.rnea(ff_model, ff_data, q_ff, v_ff, a_ff)[6:].copy()
    ff_model.gravity.linear = g
    gravity = pin.rnea(ff_model, ff_data, q_ff, v_ff, a_ff)[6:] - bias
    fid = ff_model.getFrameId(sawyer.ee_frame)
    pin.forwardKinematics(ff_model, ff_data, q_ff, v_ff, a_ff)
    pin.updateFramePlacement(ff_model, ff_data, fid)
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    acc = pin.getFrameClassicalAcceleration(ff_model, ff_data, fid, lwa)
    vel = pin.getFrameVelocity(ff_model, ff_data, fid, lwa)
    np.testing.assert_allclose(terms.bias, bias, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(terms.gravity, gravity, rtol=1e-12, atol=1e-11)
    np.testing.assert_allclose(terms.mass_inv, np.linalg.inv(terms.mass), rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(terms.drift_world, np.r_[acc.linear, acc.angular], atol=1e-12)
    np.testing.assert_allclose(terms.ee_twist_world, np.r_[vel.linear, vel.angular], atol=1e-12)
    np.testing.assert_allclose(
        terms.T_world_ee.homogeneous, ff_data.oMf[fid].homogeneous, atol=1e-14
    )
    R = base.R_world_base
    np.testing.assert_allclose(
        terms.drift_base, np.r_[R.T @ acc.linear, R.T @ acc.angular], atol=1e-12
    )
    xdd = terms.task_acceleration(np.arange(6.0))
    np.testing.assert_allclose(
        terms.task_error(np.arange(6.0)), xdd - terms.jacobian_dot @ dq, atol=1e-12
    )


@pytest.mark.parametrize("lam2", [0.0, 1e-3])
def test_resolution_applies_the_pseudoinverse_and_projector(sawyer, lam2):
    _, q, dq, base = _state(sawyer, 8)
    terms = torque_terms(sawyer, q, dq, base)
    jac, a = terms.jacobian, terms.mass_inv
    res = WeightedPseudoinverse(jac, a, lam2)
    gram = jac @ a @ jac.T + lam2 * np.eye(6)
    pinv = a @ jac.T @ np.linalg.inv(gram)
    null = np.eye(sawyer.nv) - pinv @ jac
    u, v = np.arange(1.0, 7.0), np.linspace(-1, 1, sawyer.nv)
    np.testing.assert_allclose(res.pinv(u), pinv @ u, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(res.null(v), null @ v, rtol=1e-10, atol=1e-10)
    P, N = res.matrices()
    np.testing.assert_allclose(P, pinv, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(N, null, rtol=1e-10, atol=1e-10)
    assert manipulability(jac) == pytest.approx(np.sqrt(np.linalg.det(jac @ jac.T)), rel=1e-12)
    assert manipulability(np.zeros((6, 7))) == 0.0


def test_compiled_limit_penalty_equals_the_numpy_form(sawyer, blasting):
    """EJTM's joint-limit weighting (Eqs. 6.17-6.18) from the numba kernel is bit-for-bit the
    numpy form: joint_limit_gradient and its central difference, active where the rate > 0."""
    h = 1e-6
    for robot in (sawyer, blasting):
        lower, upper = robot.lower, robot.upper
        rng = np.random.default_rng(5)
        active_seen = 0
        for _ in range(200):
            q, dq = robot.random_configuration(rng, margin=0.0), rng.standard_normal(robot.nv)
            penalty, rate = limit_penalty(q, dq, lower, upper)
            grad = joint_limit_gradient(q, lower, upper)
            curvature = (
                joint_limit_gradient(q + h, lower, upper)
                - joint_limit_gradient(q - h, lower, upper)
            ) / (2 * h)
            ref_rate = np.sign(grad) * curvature * dq
            active = ref_rate > 0
            assert np.array_equal(penalty, np.where(active, np.abs(grad), 0.0))
            assert np.array_equal(rate, np.where(active, ref_rate, 0.0))
            active_seen += int(active.sum())
        assert active_seen > 0


def test_gravity_set_after_construction_is_the_one_used(sawyer):
    """The guard computes R^T g for the terms: a gravity assigned later reaches it."""
    arm, base, ref = tick(sawyer, sawyer.home)
    moon = np.array([0.0, 0.0, -1.62])
    later = WLN(sawyer, DT)
    later.gravity_world = moon
    given = WLN(sawyer, DT, gravity_world=moon)
    np.testing.assert_array_equal(
        later.step(arm, base, None, ref).joint_torque, given.step(arm, base, None, ref).joint_torque
    )
    np.testing.assert_array_equal(later.gravity_world, moon)
    assert later.gravity_world is not moon  # the controller's copy


def test_wln_terms_give_the_jacobian_derivative_when_asked(sawyer):
    """WLN evaluates its terms without dJ/dt (Eq. 5.12 does not need it); asked for, it is
    the one the full terms give, and J is the same to the bit."""
    rng = np.random.default_rng(11)
    q = sawyer.home + rng.normal(scale=0.2, size=sawyer.nq)
    dq = rng.normal(scale=0.5, size=sawyer.nv)
    arm, base, ref = tick(sawyer, q, dq)
    wln = WLN(sawyer, DT)
    wln.step(arm, base, None, ref)
    lazy = wln.last_terms
    assert lazy._jacobian_dot is None
    full = torque_terms(sawyer, q, dq, BaseState(np.eye(3), np.zeros(6), np.zeros(6)))
    np.testing.assert_array_equal(lazy.jacobian, full.jacobian)
    np.testing.assert_array_equal(lazy.jacobian_dot, full.jacobian_dot)
    assert np.abs(full.jacobian_dot).max() > 1e-3
    np.testing.assert_array_equal(
        lazy.task_acceleration(np.ones(6)), full.task_acceleration(np.ones(6))
    )
