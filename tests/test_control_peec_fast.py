"""PEEC's fast path (``swell.control._peec_fast``) against its general path.

The fast tick (one ``computeFrameJacobian``, the compiled ``peec_tick_native`` with DAQP's C
entry inside) must give the command of ``PEEC._step_general`` (numpy, Pinocchio, LAPACK and the
kernels one piece at a time, qpsolvers' problem) on the ticks it takes, to ``TOLERANCE``, with the
same flags, status and counters, and hand every other tick to the general path without touching
the controller's state. (Not bit for bit: the fast kernel forms J J^T, J^+ and the matrix-vector
products in its own loops, from the Cholesky factor it computes anyway for the manipulability,
where the general path calls BLAS and LAPACK's LU; they differ in the last bits, about 1e-15.)
"""

from __future__ import annotations

import dataclasses
import logging

import numba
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
    _daqp_native,
    _peec_kernels,
    _peec_tick,
)
from swell.control._peec_fast import _CLOSED, PeecFastPath, call_compiling, solve_daqp
from swell.control.peec import horizon_errors
from swell.control.redundancy import joint_velocity_bounds, scale_to_limits
from swell.robots import load

DT = 0.01
L = 10
TOLERANCE = 1e-12  # absolute, on joint speeds and twists of order 0.1 to 10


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
    np.testing.assert_allclose(a.joint_velocity, b.joint_velocity, rtol=0, atol=TOLERANCE)
    if a.ee_twist_base is None or b.ee_twist_base is None:  # the safe command has none
        assert a.ee_twist_base is b.ee_twist_base is None
    else:
        np.testing.assert_allclose(a.ee_twist_base, b.ee_twist_base, rtol=0, atol=TOLERANCE)
    assert abs(a.scale - b.scale) <= TOLERANCE
    assert (a.saturated, a.fallback, a.status) == (b.saturated, b.fallback, b.status)


@pytest.mark.parametrize("constrained", [True, False])
def test_fast_ticks_equal_the_general_path(sawyer, constrained):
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
    ``scale_to_limits``; J qd, J^+ and the Cholesky factor of J J^T against numpy; the QP that
    ``solve_daqp`` solves against qpsolvers."""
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
        np.testing.assert_allclose(fast.work[_peec_tick.ROW_TWIST, :6], jac @ arm.dq, atol=1e-14)
        np.testing.assert_allclose(fast.qp_A[:7], np.linalg.pinv(jac), rtol=0, atol=1e-12)
        C = fast.work[_peec_tick.ROW_C : _peec_tick.ROW_C + 6, :6]
        np.testing.assert_allclose(np.tril(C) @ np.tril(C).T, jac @ jac.T, atol=1e-14)
        assert np.prod(np.diag(C)) == pytest.approx(sawyer.manipulability(arm.q), rel=1e-12)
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


def test_without_the_native_binding_daqp_solve_gives_the_same_commands(sawyer):
    """The path for another daqp version (``_peec_tick.peec_tick``, then ``daqp.solve`` in
    Python) against the native one: the same commands (J^+ x by numpy there, to TOLERANCE) and
    counters."""
    rng = np.random.default_rng(13)
    native, plain = _pair(sawyer, True, np.full(7, 0.3))
    plain._fast = PeecFastPath(plain, native=False)
    assert not plain._fast.native
    taken = 0
    for _ in range(80):
        inputs = _scene(sawyer, rng, spread=float(rng.choice([0.01, 0.1, 0.4])))
        a, b = native._fast.step(*inputs), plain._fast.step(*inputs)
        assert (a is None) == (b is None)
        if a is not None:
            taken += 1
            _same(a, b)
    assert taken > 60
    assert native.diagnostics == plain.diagnostics
    assert native.diagnostics.qp_solves > 15


@pytest.mark.skipif(not _daqp_native.AVAILABLE, reason=_daqp_native.REASON)
def test_a_native_qp_failure_takes_the_documented_fallback(sawyer, caplog):
    """DAQP stopped by its iteration limit inside the kernel: the scaled unconstrained qd,
    counted, logged once, as when ``daqp.solve`` fails (``PEEC._step_general``)."""
    rng = np.random.default_rng(17)
    fast, _ = _pair(sawyer, True, np.full(7, 0.3))
    settings = _daqp_native.Settings.from_buffer(
        fast._fast.block.view(np.uint8), 8 * _daqp_native.SETTINGS
    )
    settings.iter_limit = 0
    failed = 0
    with caplog.at_level(logging.WARNING, logger="swell.control.peec"):
        for _ in range(40):
            inputs = _scene(sawyer, rng, spread=0.4)
            solves = fast.diagnostics.qp_solves
            command = fast._fast.step(*inputs)
            if command is None or fast.diagnostics.qp_solves == solves:
                continue
            failed += 1
            assert command.fallback and command.status.startswith("qp_failed")
            work, qd = fast._fast.work, command.joint_velocity
            assert np.all(work[_peec_tick.ROW_LO, :7] - 1e-12 <= qd)
            assert np.all(qd <= work[_peec_tick.ROW_HI, :7] + 1e-12)
    assert failed > 5
    assert fast.diagnostics.qp_failures == fast.diagnostics.qp_solves == failed
    assert sum("QP failed" in r.message for r in caplog.records) == 1


def test_matrix_view_is_numpys_reshape():
    """``_peec_tick.matrix_view`` (the kernel's reshape of a slice of ``state``) views the
    same memory as ``reshape`` does, with its shape and strides."""
    view = numba.njit(lambda flat, r, c: _peec_tick.matrix_view(flat[3:], r, c))
    state = np.arange(80.0)
    for rows, cols in ((2, 7), (10, 6), (7, 3), (1, 1)):
        matrix = view(state, rows, cols)
        expected = state[3 : 3 + rows * cols].reshape(rows, cols)
        np.testing.assert_array_equal(matrix, expected)
        assert matrix.strides == expected.strides
        assert np.shares_memory(matrix, state)
        matrix[-1, -1] = -1.0
        assert state[3 + rows * cols - 1] == -1.0


@pytest.mark.skipif(not _daqp_native.AVAILABLE, reason=_daqp_native.REASON)
def test_the_bare_kernel_is_the_kernel_without_twist_and_accelerations(sawyer):
    """``peec_tick_native_bare`` (a tick without base twist, base acceleration and reference
    acceleration) leaves in ``state`` what ``peec_tick_native`` leaves given empty ones, bit
    for bit, on ticks with and without the QP."""
    rng = np.random.default_rng(5)
    peec, _ = _pair(sawyer, True, np.full(7, 0.3))
    fast, none = peec._fast, np.empty(0)
    end = _peec_tick.offsets.py_func(7, L)[-1]
    codes = set()
    for _ in range(30):
        arm, base, forecast, reference = _scene(sawyer, rng, float(rng.choice([0.01, 0.4])))
        fast.step(arm, base, forecast, reference)  # binds the state to the robot's data
        jac = pin.computeFrameJacobian(
            sawyer.model, peec.robot.data, arm.q, sawyer.ee_frame_id, pin.LOCAL_WORLD_ALIGNED
        )
        T = base.T_world_base.homogeneous
        inputs = (reference.positions, reference.rotations, reference.twist_world)
        fc = (forecast.positions, forecast.rotations, jac)
        bare = (arm.q, arm.dq, T, *inputs, *fc, fast.state)
        code = call_compiling(_peec_tick.peec_tick_native_bare, bare)
        after_bare = fast.state[:end].copy()  # DAQP's block after it holds solve times
        full = call_compiling(
            _peec_tick.peec_tick_native,
            (arm.q, arm.dq, T, none, none, *inputs[:2], inputs[2], none, *fc, fast.state),
        )
        assert code == full
        np.testing.assert_array_equal(fast.state[:end], after_bare)
        codes.add(code)
    assert {_peec_tick.TICK_DONE, _peec_tick.TICK_QP_DONE} <= codes


def test_a_list_reaches_the_general_path_without_a_compilation(sawyer):
    """The tick's kernels are closed to compilation after their first call
    (``call_compiling``): an input numba could try to compile for (a list) goes to the
    general path at once, with its command, and adds no compiled version."""
    rng = np.random.default_rng(8)
    peec, general = _pair(sawyer, True, np.full(7, 0.3))
    arm, base, forecast, reference = _scene(sawyer, rng, 0.1)
    base = BaseMeasurement(base.T_world_base, None)  # the bare kernel's tick
    assert peec._fast.step(arm, base, forecast, reference) is not None
    native = _daqp_native.AVAILABLE
    kernel = _peec_tick.peec_tick_native_bare if native else _peec_tick.peec_tick
    assert kernel in _CLOSED
    compiled = list(kernel.signatures)
    for bad in (
        (ArmState(arm.q, list(arm.dq)), base, forecast, reference),
        (arm, base, StaticForecast(forecast.positions.tolist(), forecast.rotations), reference),
    ):
        assert peec._fast.step(*bad) is None
        _same(peec.step(*bad), general.step(*bad))
    assert list(kernel.signatures) == compiled


def test_gains_and_data_replaced_between_ticks_reach_the_fast_path(sawyer):
    """The fast path reads its constants once per configuration (``PeecFastPath._refresh``):
    new gains or a new Pinocchio ``Data`` assigned between ticks are what the next tick uses."""
    from swell.control.horizon_gains import HorizonGains

    rng = np.random.default_rng(11)
    fast, general = _pair(sawyer, True, np.full(7, 0.3))
    inputs = _scene(sawyer, rng, 0.1)
    before = fast._fast.step(*inputs)
    assert before is not None
    for peec in (fast, general):
        peec.gains = HorizonGains.build(L, DT, peec.G, 30.0 * peec.Q)
        peec._P = np.diag(peec.gains.S)
        peec.robot.data = peec.robot.model.createData()
    after = fast._fast.step(*inputs)
    assert after is not None
    _same(after, general._step_general(*inputs))
    assert np.abs(after.ee_twist_base - before.ee_twist_base).max() > 1e-6
