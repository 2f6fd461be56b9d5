"""PEEC's fast path (``swell.control._peec_fast``) against its general path.

The fast tick (one ``computeFrameJacobian``, the compiled ``peec_tick``, DAQP called directly)
must give, bit for bit, the command of ``PEEC._step_general`` (numpy, Pinocchio and the kernels
one piece at a time, qpsolvers' problem) on the ticks it takes, and hand every other tick to the
general path without touching the controller's state.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
import qpsolvers

from swell.control import (
    PEEC,
    ArmState,
    BaseMeasurement,
    JointResolver,
    Reference,
    StaticForecast,
    _peec_kernels,
    _peec_tick,
)
from swell.control._peec_fast import solve_daqp
from swell.control.peec import horizon_errors
from swell.control.redundancy import joint_velocity_bounds, scale_to_limits
from swell.robots import load

DT = 0.01
L = 10


@pytest.fixture(scope="module")
def sawyer():
    return load("sawyer")


def _scene(robot, rng, spread):
    q = robot.random_configuration(rng, margin=0.1)
    dq = rng.normal(size=robot.nv) * 0.3
    T_world_base = pin.SE3(pin.exp3(rng.normal(size=3) * 0.1), rng.normal(size=3) * 0.05)
    T_world_ee = T_world_base * robot.fk(q)
    steps = np.arange(L + 1)[:, None] / L
    positions = T_world_ee.translation + spread * rng.normal(size=3) * steps
    rot_step = pin.exp3(rng.normal(size=3) * spread / L)
    rotations = np.array(
        [T_world_ee.rotation @ np.linalg.matrix_power(rot_step, k) for k in range(L + 1)]
    )
    fc_pos = T_world_base.translation + 0.01 * rng.normal(size=(L, 3))
    fc_rot = np.array(
        [T_world_base.rotation @ pin.exp3(0.01 * rng.normal(size=3)) for _ in range(L)]
    )
    twist = rng.normal(size=6) * 0.1 if rng.random() < 0.5 else None
    return (
        ArmState(q, dq),
        BaseMeasurement(T_world_base, twist),
        StaticForecast(fc_pos, fc_rot),
        Reference(positions, rotations, rng.normal(size=6) * 0.1),
    )


def _pair(robot, constrained, limit):
    def make():
        resolver = JointResolver(robot.copy(), DT, velocity_limit=limit)
        return PEEC(resolver.robot, resolver, L, 1.0, 0.1 if constrained else 1e-3, constrained)

    return make(), make()


def _same(a, b):
    np.testing.assert_array_equal(a.joint_velocity, b.joint_velocity)
    np.testing.assert_array_equal(a.ee_twist_base, b.ee_twist_base)
    assert (a.saturated, a.scale, a.fallback, a.status) == (
        b.saturated,
        b.scale,
        b.fallback,
        b.status,
    )


@pytest.mark.parametrize("constrained", [True, False])
def test_fast_ticks_equal_the_general_path_bit_for_bit(sawyer, constrained):
    rng = np.random.default_rng(3)
    fast, general = _pair(sawyer, constrained, np.full(7, 0.3))
    taken = 0
    for _ in range(150):
        inputs = _scene(sawyer, rng, spread=float(rng.choice([0.01, 0.1, 0.4])))
        command = fast._fast.step(*inputs)
        expected = general._step_general(*inputs)
        if command is None:
            continue
        taken += 1
        _same(command, expected)
    assert taken > 120
    assert fast.diagnostics == general.diagnostics
    if constrained:
        assert fast.diagnostics.qp_solves > 30  # the QP ran on many of them


def test_the_fast_path_hands_over_what_it_does_not_do(sawyer):
    """A bad input, a rejected forecast, a tick near a singularity, a weighting, a list: the
    fast path returns None and leaves the counters alone; ``step`` then gives the general
    path's command."""
    rng = np.random.default_rng(5)
    arm, base, forecast, reference = _scene(sawyer, rng, 0.05)
    singular = sawyer.home.copy()
    singular[3] = 0.0  # Sawyer's elbow straight: J J^T loses rank
    singular[5] = 0.0
    far = StaticForecast(forecast.positions + 5, forecast.rotations)
    nan = StaticForecast(forecast.positions * np.nan, forecast.rotations)
    short = dataclasses.replace(reference, positions=reference.positions[:3])
    cases = {
        "nan q": (ArmState(np.full(7, np.nan), arm.dq), base, forecast, reference),
        "far forecast": (arm, base, far, reference),
        "nan forecast": (arm, base, nan, reference),
        "list q": (ArmState(list(arm.q), arm.dq), base, forecast, reference),
        "short reference": (arm, base, forecast, short),
    }
    for what, inputs in cases.items():
        fast, general = _pair(sawyer, True, np.full(7, 0.3))
        assert fast._fast.step(*inputs) is None, what
        assert fast.diagnostics == general.diagnostics, what
        try:
            expected = general.step(*inputs)
        except ValueError as exc:  # the general path's error for a wrong shape
            with pytest.raises(type(exc)):
                fast.step(*inputs)
            continue
        _same(fast.step(*inputs), expected)
    fast, _ = _pair(sawyer, True, np.full(7, 0.3))
    manipulability = sawyer.manipulability(singular)
    fast.resolver.damping = dataclasses.replace(fast.resolver.damping, threshold=2 * manipulability)
    fast._fast = type(fast._fast)(fast)
    assert fast._fast.step(ArmState(singular, arm.dq), base, forecast, reference) is None
    fast.resolver.weighting = object()
    assert fast._fast.step(*_scene(sawyer, rng, 0.05)) is None


def test_the_kernel_agrees_with_the_numpy_pieces(sawyer):
    """``peec_tick``'s box against ``joint_velocity_bounds``, its errors and first action
    against ``horizon_errors`` and ``first_action_unconstrained``; its scaling against
    ``scale_to_limits``; the QP that ``solve_daqp`` solves against qpsolvers."""
    rng = np.random.default_rng(11)
    peec, _ = _pair(sawyer, True, np.full(7, 0.3))
    fast = peec._fast
    checked = 0
    for _ in range(40):
        arm, base, forecast, reference = _scene(sawyer, rng, 0.3)
        command = fast.step(arm, base, forecast, reference)
        if command is None:
            continue
        checked += 1
        T, jac = sawyer.pose_and_jacobian(arm.q)
        lo, hi = joint_velocity_bounds(arm.q, sawyer.lower, sawyer.upper, np.full(7, 0.3), DT)
        box_lo, box_hi = fast.work[_peec_tick.ROW_LO, :7], fast.work[_peec_tick.ROW_HI, :7]
        np.testing.assert_allclose(box_lo, np.minimum(lo, 0.0), atol=1e-12)
        np.testing.assert_allclose(box_hi, np.maximum(hi, 0.0), atol=1e-12)
        errors = fast.errors
        np.testing.assert_allclose(errors, horizon_errors(T, forecast, reference, L), atol=1e-10)
        np.testing.assert_allclose(
            fast.work[_peec_tick.ROW_TARGET, :6],
            peec.first_action_unconstrained(errors, jac @ arm.dq),
            atol=1e-12,
        )
        dq = rng.normal(size=7)
        scaled = dq.copy()
        factor = _peec_kernels.scale_into_box(scaled, box_lo, box_hi)
        expected, expected_factor = scale_to_limits(dq, box_lo, box_hi)
        np.testing.assert_array_equal(scaled, expected)
        assert factor == expected_factor
    assert checked > 30
    P, f = np.diag([1.0, 2, 3, 4, 5, 6]), rng.normal(size=6)
    A, b = rng.normal(size=(14, 6)), rng.random(14) * 0.1
    x = solve_daqp(P, f, A, b, np.full(14, -1e30), np.zeros(14, dtype=np.intc))
    np.testing.assert_array_equal(x, qpsolvers.solve_qp(P, f, A, b, solver="daqp"))
