"""PEEC (Chapter 4): closed form, structured QP against the full QP, limits, fallback, errors."""

from __future__ import annotations

import logging

import daqp
import numpy as np
import pinocchio as pin
import pytest
import qpsolvers
from hypothesis import given, settings
from hypothesis import strategies as st

from swell.control import (
    PEEC,
    ArmState,
    BaseMeasurement,
    JointResolver,
    Reference,
    StaticForecast,
    _peec_kernels,
)
from swell.control.peec import closed_form, horizon_errors, horizon_matrices

DT = 0.01


def _scene(robot, seed, horizon=10, spread=0.05):
    """A random arm state and a random moving target around the current end-effector."""
    rng = np.random.default_rng(seed)
    q = robot.random_configuration(rng, margin=0.2)
    dq = rng.normal(size=robot.nv) * 0.2
    T_world_base = pin.SE3(pin.exp3(rng.normal(size=3) * 0.05), rng.normal(size=3) * 0.02)
    T_world_ee = T_world_base * robot.fk(q)
    steps = np.arange(horizon + 1)[:, None]
    positions = T_world_ee.translation + spread * rng.normal(size=3) * steps / horizon
    rot_step = pin.exp3(rng.normal(size=3) * spread)
    rotations = np.array(
        [T_world_ee.rotation @ np.linalg.matrix_power(rot_step, k) for k in steps[:, 0]]
    )
    fc_pos = T_world_base.translation + 0.01 * rng.normal(size=(horizon, 3))
    fc_rot = np.array(
        [T_world_base.rotation @ pin.exp3(0.01 * rng.normal(size=3)) for _ in range(horizon)]
    )
    return (
        ArmState(q, dq),
        BaseMeasurement(T_world_base, np.zeros(6)),
        StaticForecast(fc_pos, fc_rot),
        Reference(positions, rotations, np.zeros(6)),
    )


def test_structured_first_action_equals_dense_closed_form(sawyer):
    horizon = 8
    arm, base, forecast, ref = _scene(sawyer, 1, horizon)
    rng = np.random.default_rng(2)
    G = rng.uniform(0.5, 2.0, size=6 * horizon)
    Q = rng.uniform(0.0, 0.1, size=6 * horizon)
    peec = PEEC(sawyer, JointResolver(sawyer, DT), horizon, G, Q, constrained=False)
    T = sawyer.fk(arm.q)
    errors = horizon_errors(T, forecast, ref, horizon)
    twist_now = sawyer.jacobian(arm.q) @ arm.dq
    dense = closed_form(errors, twist_now, np.diag(G), np.diag(Q), DT)
    np.testing.assert_allclose(
        peec.first_action_unconstrained(errors, twist_now), dense[:6], atol=1e-9
    )


def test_unconstrained_command_is_pinv_of_closed_form_when_within_limits(sawyer):
    arm, base, forecast, ref = _scene(sawyer, 3, spread=0.002)
    peec = PEEC(sawyer, JointResolver(sawyer, DT), 10, 1.0, 1e-3, constrained=False)
    cmd = peec.step(arm, base, forecast, ref)
    errors = horizon_errors(sawyer.fk(arm.q), forecast, ref, 10)
    dense = closed_form(errors, sawyer.jacobian(arm.q) @ arm.dq, np.eye(60), 1e-3 * np.eye(60), DT)
    assert not cmd.saturated
    np.testing.assert_allclose(
        cmd.joint_velocity, np.linalg.pinv(sawyer.jacobian(arm.q)) @ dense[:6], atol=1e-8
    )


@pytest.mark.parametrize("seed", range(6))
def test_reduced_qp_equals_the_full_horizon_qp(sawyer, seed):
    """Eqs. 4.28-4.29 posed in full (6L variables, constraint on the first action) give the
    same first action as swell's exact 6-variable reduction."""
    horizon = 6
    limit = np.full(7, 0.3)  # low limits so the constraint is active
    resolver = JointResolver(sawyer, DT, velocity_limit=limit)
    peec = PEEC(sawyer, resolver, horizon, 1.0, 0.1, constrained=True)
    arm, base, forecast, ref = _scene(sawyer, seed, horizon, spread=0.2)
    cmd = peec.step(arm, base, forecast, ref)

    T = sawyer.fk(arm.q)
    jac = sawyer.jacobian(arm.q)
    errors = horizon_errors(T, forecast, ref, horizon).reshape(-1)
    A, B = horizon_matrices(horizon, DT)
    G, Q = np.eye(6 * horizon), 0.1 * np.eye(6 * horizon)
    u0 = np.concatenate([jac @ arm.dq, np.zeros(6 * (horizon - 1))])
    pinv = np.linalg.pinv(jac)
    lo, hi = resolver.bounds(arm.q)
    selector = np.hstack([pinv, np.zeros((7, 6 * (horizon - 1)))])
    u = qpsolvers.solve_qp(
        A.T @ G @ A + B.T @ Q @ B,
        -(A.T @ G @ errors + B.T @ Q @ u0),
        np.vstack([selector, -selector]),
        np.concatenate([hi, -lo]),
        solver="daqp",
    )
    np.testing.assert_allclose(cmd.ee_twist_base, u[:6], atol=1e-6)
    np.testing.assert_allclose(cmd.joint_velocity, pinv @ u[:6], atol=1e-6)


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    spread=st.floats(0.0, 0.5),
    limit=st.floats(0.05, 2.0),
    constrained=st.booleans(),
)
def test_commands_never_exceed_joint_speed_limits(sawyer, seed, spread, limit, constrained):
    robot = sawyer
    resolver = JointResolver(robot, DT, velocity_limit=np.full(7, limit))
    peec = PEEC(robot, resolver, 10, 1.0, 0.1, constrained=constrained)
    arm, base, forecast, ref = _scene(robot, seed, 10, spread)
    cmd = peec.step(arm, base, forecast, ref)
    assert np.all(np.abs(cmd.joint_velocity) <= limit * (1 + 1e-9))
    lo, hi = resolver.bounds(arm.q)
    assert np.all(cmd.joint_velocity >= lo - 1e-9) and np.all(cmd.joint_velocity <= hi + 1e-9)


def _break_solver(monkeypatch, solver: str, broken) -> None:
    """Make the QP of ``solver`` fail: daqp is called directly (``daqp.solve``, whose failure
    is an exit flag <= 0 or an exception), any other solver through ``qpsolvers.solve_qp``."""
    if solver == "daqp":

        def failing(*args, **kwargs):
            out = broken(*args, **kwargs)
            return (None, None, -1, {}) if out is None else out

        monkeypatch.setattr(daqp, "solve", failing)
    else:
        monkeypatch.setattr(qpsolvers, "solve_qp", broken)


@pytest.mark.parametrize("solver", ["daqp", "clarabel"])
def test_qp_failure_falls_back_to_scaled_solution_and_is_counted(
    sawyer, monkeypatch, caplog, solver
):
    limit = np.full(7, 0.2)
    resolver = JointResolver(sawyer, DT, velocity_limit=limit)
    peec = PEEC(sawyer, resolver, 10, 1.0, 0.1, solver=solver)
    _break_solver(monkeypatch, solver, lambda *a, **k: None)
    arm, base, forecast, ref = _scene(sawyer, 4, spread=0.3)
    with caplog.at_level(logging.WARNING, logger="swell.control.peec"):
        cmd = peec.step(arm, base, forecast, ref)
        peec.step(arm, base, forecast, ref)
    assert cmd.fallback and cmd.status.startswith("qp_failed")
    assert peec.diagnostics.qp_failures == 2
    assert np.all(np.abs(cmd.joint_velocity) <= limit * (1 + 1e-9))
    assert sum("QP failed" in r.message for r in caplog.records) == 1  # logged once, then counted


@pytest.mark.parametrize("solver", ["daqp", "clarabel"])
def test_qp_solver_exception_is_a_failure_not_a_crash(sawyer, monkeypatch, solver):
    def boom(*args, **kwargs):
        raise RuntimeError("solver crashed")

    peec = PEEC(sawyer, JointResolver(sawyer, DT), 10, solver=solver)
    _break_solver(monkeypatch, solver, boom)
    cmd = peec.step(*_scene(sawyer, 5))
    assert cmd.fallback and peec.diagnostics.qp_failures == 1


@pytest.mark.parametrize("horizon", [0, -3, 2.5, True])
def test_bad_horizon(sawyer, horizon):
    with pytest.raises(ValueError, match="horizon"):
        PEEC(sawyer, JointResolver(sawyer, DT), horizon)


@pytest.mark.parametrize("weight", [np.ones(5), np.ones((60, 60)), np.ones(59)])
def test_weights_of_the_wrong_shape(sawyer, weight):
    with pytest.raises(ValueError, match="G must be"):
        PEEC(sawyer, JointResolver(sawyer, DT), 10, G=weight)
    with pytest.raises(ValueError, match="Q must be"):
        PEEC(sawyer, JointResolver(sawyer, DT), 10, Q=weight)


def test_non_positive_weights(sawyer):
    with pytest.raises(ValueError, match="positive definite"):
        PEEC(sawyer, JointResolver(sawyer, DT), 10, G=0.0)
    with pytest.raises(ValueError, match="semi-definite"):
        PEEC(sawyer, JointResolver(sawyer, DT), 10, Q=-1.0)


def test_forecast_or_reference_shorter_than_horizon(sawyer):
    arm, base, forecast, ref = _scene(sawyer, 6, horizon=5)
    peec = PEEC(sawyer, JointResolver(sawyer, DT), 10)
    with pytest.raises(ValueError, match="forecast covers 5 steps but the PEEC horizon is 10"):
        peec.step(arm, base, forecast, Reference(np.zeros((11, 3)), np.tile(np.eye(3), (11, 1, 1))))
    long_fc = StaticForecast(np.zeros((10, 3)), np.tile(np.eye(3), (10, 1, 1)))
    with pytest.raises(ValueError, match="reference covers 5 steps"):
        peec.step(arm, base, long_fc, ref)
    with pytest.raises(ValueError, match="needs a base forecast"):
        peec.step(arm, base, None, ref)


def test_unknown_solver_and_orientation_error(sawyer):
    with pytest.raises(ValueError, match="not available"):
        PEEC(sawyer, JointResolver(sawyer, DT), 10, solver="nope")
    with pytest.raises(ValueError, match="orientation_error"):
        PEEC(sawyer, JointResolver(sawyer, DT), 10, orientation_error="euler")


@pytest.mark.parametrize("orientation_error", ["rotation_vector", "quaternion"])
def test_compiled_horizon_step_equals_numpy_and_pinocchio(sawyer, orientation_error):
    peec = PEEC(sawyer, JointResolver(sawyer, DT), 10, orientation_error=orientation_error)
    for seed in range(5):
        arm, base, forecast, ref = _scene(sawyer, seed, spread=0.8)
        if seed == 4:  # a half turn between reference and end-effector
            ref.rotations[:] = ref.rotations @ pin.exp3(np.array([0.0, 0.0, np.pi - 1e-6]))
        T = sawyer.fk(arm.q)
        twist = sawyer.jacobian(arm.q) @ arm.dq
        errors, target, _, _ = _peec_kernels.horizon_step(
            forecast.positions,
            forecast.rotations,
            ref.positions[1:],
            ref.rotations[1:],
            T.translation,
            T.rotation,
            base.T_world_base.translation,
            base.T_world_base.rotation,
            peec.gains.K,
            peec.gains.k0,
            twist,
            orientation_error == "rotation_vector",
        )
        expected = horizon_errors(T, forecast, ref, 10, orientation_error)
        if seed == 4:  # +pi and -pi are the same half turn: compare up to the sign
            np.testing.assert_allclose(np.abs(errors), np.abs(expected), atol=1e-5)
            continue
        np.testing.assert_allclose(errors, expected, atol=1e-12)
        np.testing.assert_allclose(
            target, peec.first_action_unconstrained(expected, twist), atol=1e-9
        )


def test_broken_forecast_is_rejected_counted_and_replaced(sawyer, caplog):
    peec = PEEC(sawyer, JointResolver(sawyer, DT), 10)
    arm, base, forecast, ref = _scene(sawyer, 8)
    forecast.positions[3, 1] = np.nan
    with caplog.at_level(logging.WARNING, logger="swell.control.peec"):
        cmd = peec.step(arm, base, forecast, ref)
    assert peec.diagnostics.forecast_rejections == 1 and "rejected a base forecast" in caplog.text
    assert np.all(np.isfinite(cmd.joint_velocity))
    far = StaticForecast(forecast.positions * 0 + 5.0, forecast.rotations)
    peec.step(arm, base, far, ref)
    assert peec.diagnostics.forecast_rejections == 2


def test_compiled_resolution_equals_joint_resolver(sawyer):
    resolver = JointResolver(sawyer, DT, velocity_limit=np.full(7, 0.5))
    rng = np.random.default_rng(9)
    for _ in range(20):
        q = sawyer.random_configuration(rng, margin=0.0)
        q[0] = sawyer.upper[0] - 1e-3  # one joint at its limit: the box must hold 0
        jac = sawyer.jacobian(q)
        target = rng.normal(size=6) * 0.2
        pinv, lo, hi, dq, inside = _peec_kernels.resolve_first_action(
            jac, target, q, sawyer.lower, sawyer.upper, resolver.velocity_limit, DT
        )
        np.testing.assert_allclose(pinv, resolver.pseudoinverse(q, jac), atol=1e-10)
        lo_r, hi_r = resolver.bounds(q)
        np.testing.assert_allclose(lo, lo_r, atol=1e-12)
        np.testing.assert_allclose(hi, hi_r, atol=1e-12)
        assert inside == bool(np.all(pinv @ target >= lo_r) and np.all(pinv @ target <= hi_r))
