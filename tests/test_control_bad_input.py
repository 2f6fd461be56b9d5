"""Nothing non-finite comes out of a controller (``swell.control.validation``).

A property test feeds NaN, inf, huge and out-of-range values into every field of every input of
every controller and checks that the command is finite and within the controller's limits, and
that when an input was bad the command says so (the safe command, ``"hold: ..."``, for the arm
state, base measurement and reference; a rejected forecast for the forecast) and the
diagnostics count it. Plain tests pin the PEEC cases a user found, the gravity compensation of
the torque-level safe command and the last-resort guard on a non-finite result.
"""

from __future__ import annotations

import inspect
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swell.control import (
    EJTM,
    PEEC,
    PID,
    PJTM,
    WLN,
    AccelerationReference,
    ArmState,
    BaseMotionMeasurement,
    Diagnostics,
    JointResolver,
    PIDFeedforward,
    StaticForecast,
    WLNExternal,
)
from swell.control import peec as peec_module
from swell.control import wln as wln_module
from swell.control.acceleration import TorqueTerms, torque_terms
from swell.errors import InvalidArgumentError
from swell.robots import ExternalWrench, load
from swell.robots.dynamics import BaseState
from swell.robots.wrench import wrench_joint_torque

DT = 0.01
L = 3
ROBOT = load("sawyer")  # module level: hypothesis tests cannot take function-scoped fixtures
PAYLOAD = ExternalWrench.payload(2.0)
CAP = np.full(ROBOT.nv, 0.3)


def _controllers():
    robot = ROBOT
    return {
        "pid": PID(robot, JointResolver(robot, DT, velocity_limit=CAP)),
        "pid_feedforward": PIDFeedforward(robot, JointResolver(robot, DT, velocity_limit=CAP)),
        "peec_constrained": PEEC(robot, JointResolver(robot, DT, velocity_limit=CAP), L, 1.0, 0.1),
        "peec_unconstrained": PEEC(
            robot, JointResolver(robot, DT, velocity_limit=CAP), L, constrained=False
        ),
        "wln": WLN(robot, DT, effort_limit=np.full(robot.nv, 20.0)),
        "wln_external": WLNExternal(robot, DT, PAYLOAD),
        "pjtm": PJTM(robot, DT, horizon=L),
        "ejtm": EJTM(robot, DT, PAYLOAD, horizon=L),
    }


CONTROLLERS = _controllers()
# the reference rows each controller uses: t..t+L for PEEC, t for the others
ROWS = {name: (L + 1 if name.startswith("peec") else 1) for name in CONTROLLERS}
TORQUE = {"wln", "wln_external", "pjtm", "ejtm"}
USES_FORECAST_POSITIONS = {"peec_constrained", "peec_unconstrained"}
USES_FORECAST_ROTATIONS = USES_FORECAST_POSITIONS | {"pjtm", "ejtm"}


def _scene(rows: int):
    """A valid tick: a tilted, moving base, the arm moving slowly, the reference 2 cm off the
    end-effector, a forecast of small tilts. Returned as plain arrays (to corrupt)."""
    q = ROBOT.home.copy()
    R = pin.rpy.rpyToMatrix(0.05, -0.03, 0.1)
    p = np.array([0.1, -0.05, 0.02])
    T_world_ee = pin.SE3(R, p) * ROBOT.fk(q)
    return {
        "q": q,
        "dq": np.full(ROBOT.nv, 0.02),
        "base_p": p,
        "base_R": R,
        "twist": np.array([0.01, 0.0, 0.02, 0.01, -0.01, 0.0]),
        "base_acc": np.array([0.0, 0.05, 0.0, 0.0, 0.02, 0.01]),
        "forecast_p": np.tile(p, (L, 1)) + 0.001 * np.arange(L)[:, None],
        "forecast_R": np.array(
            [pin.rpy.rpyToMatrix(0.05 + 0.01 * i, -0.03, 0.1) for i in range(L)]
        ),
        "ref_p": np.tile(T_world_ee.translation + [0.02, 0.0, 0.0], (rows, 1)),
        "ref_R": np.tile(T_world_ee.rotation, (rows, 1, 1)),
        "ref_twist": np.array([0.01, 0.0, 0.0, 0.0, 0.0, 0.0]),
        "ref_acc": np.zeros(6),
    }


def _inputs(s):
    arm = ArmState(s["q"], s["dq"])
    base = BaseMotionMeasurement(pin.SE3(s["base_R"], s["base_p"]), s["twist"], s["base_acc"])
    forecast = StaticForecast(s["forecast_p"], s["forecast_R"])
    reference = AccelerationReference(s["ref_p"], s["ref_R"], s["ref_twist"], s["ref_acc"])
    return arm, base, forecast, reference


BAD_VALUES = [np.nan, np.inf, -np.inf, 1e300, -1e300, 1e12, -1e12]
FORECAST_FIELDS = ("forecast_p", "forecast_R")


@st.composite
def corruptions(draw, rows: int):
    """1-3 (field, flat index, bad value) triples; for q also just past the tolerance, for a
    rotation element a finite value that breaks orthonormality."""
    shapes = {k: np.shape(v) for k, v in _scene(rows).items()}
    out = []
    for _ in range(draw(st.integers(1, 3))):
        field = draw(st.sampled_from(sorted(shapes)))
        index = draw(st.integers(0, int(np.prod(shapes[field])) - 1))
        extra = []
        if field == "q":
            extra = ["past_upper", "past_lower"]
        elif field.endswith("_R"):
            extra = ["skew"]
        value = draw(st.sampled_from(BAD_VALUES + extra))
        out.append((field, index, value))
    return out


def _corrupt(s, triples):
    for field, index, value in triples:
        arr = s[field]
        where = np.unravel_index(index, arr.shape)
        if value == "past_upper":
            value = ROBOT.upper[index] + 0.2
        elif value == "past_lower":
            value = ROBOT.lower[index] - 0.2
        elif value == "skew":
            value = arr[where] + 0.5
        arr[where] = value
    return s


def _assert_finite_and_within_limits(name, ctrl, cmd):
    assert np.isfinite(cmd.joint_velocity).all(), cmd
    if name in TORQUE:
        assert cmd.joint_torque is not None and np.isfinite(cmd.joint_torque).all(), cmd
        assert np.isfinite(cmd.joint_acceleration).all(), cmd
        assert np.all(np.abs(cmd.joint_torque) <= ctrl.effort_limit * (1 + 1e-12)), cmd
    else:
        assert np.all(np.abs(cmd.joint_velocity) <= ctrl.velocity_limit * (1 + 1e-9)), cmd


def _check_controller(name, triples):
    ctrl = CONTROLLERS[name]
    ctrl.reset()
    rows = ROWS[name]
    good = ctrl.step(*_inputs(_scene(rows)))  # a valid tick first: the last valid state
    assert not good.status.startswith("hold") and ctrl.diagnostics.safe_commands == 0
    cmd = ctrl.step(*_inputs(_corrupt(_scene(rows), triples)))
    _assert_finite_and_within_limits(name, ctrl, cmd)
    d = ctrl.diagnostics
    fields = {field for field, _, _ in triples}
    held = bool(fields - set(FORECAST_FIELDS))
    used = (USES_FORECAST_POSITIONS if "forecast_p" in fields else set()) | (
        USES_FORECAST_ROTATIONS if "forecast_R" in fields else set()
    )
    if held:
        assert cmd.status.startswith("hold: ") and cmd.fallback, (triples, cmd.status)
        assert (d.invalid_inputs, d.safe_commands) == (1, 1), (triples, d)
        if name in TORQUE:
            np.testing.assert_array_equal(cmd.joint_acceleration, np.zeros(ROBOT.nv))
        else:
            np.testing.assert_array_equal(cmd.joint_velocity, np.zeros(ROBOT.nv))
    else:
        assert (d.invalid_inputs, d.safe_commands) == (0, 0), (triples, d)
        if name in used:
            assert "forecast_rejected" in cmd.status and cmd.fallback, (triples, cmd.status)
            assert d.forecast_rejections == 1
        else:  # a controller that does not read the corrupted field is not disturbed by it
            assert "forecast_rejected" not in cmd.status and d.forecast_rejections == 0


def _property(name):
    @settings(max_examples=40, deadline=None)
    @given(triples=corruptions(ROWS[name]))
    def run(triples):
        _check_controller(name, triples)

    return run


test_pid_bad_input = _property("pid")
test_pid_feedforward_bad_input = _property("pid_feedforward")
test_peec_constrained_bad_input = _property("peec_constrained")
test_peec_unconstrained_bad_input = _property("peec_unconstrained")
test_wln_bad_input = _property("wln")
test_wln_external_bad_input = _property("wln_external")
test_pjtm_bad_input = _property("pjtm")
test_ejtm_bad_input = _property("ejtm")


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_valid_input_is_not_flagged(name):
    ctrl = CONTROLLERS[name]
    ctrl.reset()
    for _ in range(3):
        cmd = ctrl.step(*_inputs(_scene(ROWS[name])))
        assert not cmd.status.startswith("hold") and "forecast_rejected" not in cmd.status
    d = ctrl.diagnostics
    assert (d.invalid_inputs, d.safe_commands, d.forecast_rejections) == (0, 0, 0)


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_wrong_shapes_still_raise(name):
    ctrl = CONTROLLERS[name]
    ctrl.reset()
    arm, base, forecast, ref = _inputs(_scene(ROWS[name]))
    with pytest.raises(InvalidArgumentError, match="arm.q"):
        ctrl.step(ArmState(arm.q[:3], arm.dq), base, forecast, ref)
    with pytest.raises(InvalidArgumentError, match="base.twist_world"):
        bad_base = BaseMotionMeasurement(base.T_world_base, np.zeros(5), base.acceleration_world)
        ctrl.step(arm, bad_base, forecast, ref)
    with pytest.raises(InvalidArgumentError, match="reference.rotations"):
        bad_ref = AccelerationReference(ref.positions, ref.rotations[:, :2], ref.twist_world)
        ctrl.step(arm, base, forecast, bad_ref)
    with pytest.raises(InvalidArgumentError, match="T_world_base"):
        ctrl.step(arm, BaseMotionMeasurement(np.eye(4), base.twist_world), forecast, ref)
    assert ctrl.diagnostics.safe_commands == 0


# ---------------------------------------------------------------- the PEEC cases a user found
@pytest.mark.parametrize("constrained", [False, True])
@pytest.mark.parametrize(
    ("field", "status"),
    [
        ("base_p", "hold: non-finite base pose"),
        ("base_R", "hold: non-finite base pose"),
        ("ref_p", "hold: reference pose 2: non-finite position"),
        ("ref_R", "hold: reference pose 2: non-finite rotation"),
    ],
)
def test_peec_holds_on_a_nan_base_pose_or_reference(constrained, field, status):
    peec = PEEC(ROBOT, JointResolver(ROBOT, DT, velocity_limit=CAP), L, constrained=constrained)
    s = _scene(L + 1)
    (s[field][2] if field.startswith("ref") else s[field]).flat[0] = np.nan
    cmd = peec.step(*_inputs(s))
    np.testing.assert_array_equal(cmd.joint_velocity, np.zeros(ROBOT.nv))
    assert cmd.status == status and cmd.fallback and not cmd.saturated
    d = peec.diagnostics
    assert (d.invalid_inputs, d.safe_commands, d.qp_solves, d.qp_failures) == (1, 1, 0, 0)


def test_peec_says_when_it_rejected_a_forecast():
    peec = PEEC(ROBOT, JointResolver(ROBOT, DT), L, constrained=False)
    s = _scene(L + 1)
    s["forecast_p"][1, 2] = np.nan
    cmd = peec.step(*_inputs(s))
    assert cmd.status.startswith("forecast_rejected: forecast pose 1: non-finite position")
    assert cmd.fallback and np.isfinite(cmd.joint_velocity).all()
    assert peec.diagnostics.forecast_rejections == 1 and peec.diagnostics.safe_commands == 0
    far = _scene(L + 1)
    far["forecast_p"] += 5.0
    cmd = peec.step(*_inputs(far))
    assert cmd.status == "forecast_rejected: too far from the measured base pose" and cmd.fallback
    # the held forecast gives what a forecast of the measured pose gives (that tick runs PEEC's
    # fast path, whose J^+ agrees with the general path's to about 1e-15, not bit for bit)
    held = _scene(L + 1)
    held["forecast_p"][:] = held["base_p"]
    held["forecast_R"][:] = held["base_R"]
    expected = peec.step(*_inputs(held))
    np.testing.assert_allclose(cmd.joint_velocity, expected.joint_velocity, rtol=0, atol=1e-12)
    assert expected.status == "ok" and not expected.fallback


def test_a_non_finite_result_gives_the_safe_command(monkeypatch):
    """The last guard: a result that came out non-finite on valid input (here gains made NaN,
    which the fast path hands to the general one, and a kernel of the general path made to
    return NaN) is answered with the safe command, counted as such but not as an invalid
    input."""
    peec = PEEC(ROBOT, JointResolver(ROBOT, DT), L, constrained=False)
    gains = peec.gains
    monkeypatch.setattr(peec, "gains", replace(gains, k0=np.full(6, np.nan)))
    cmd = peec.step(*_inputs(_scene(L + 1)))
    np.testing.assert_array_equal(cmd.joint_velocity, np.zeros(ROBOT.nv))
    assert cmd.status == "hold: non-finite result" and cmd.fallback
    monkeypatch.setattr(peec, "gains", gains)
    real = peec_module._peec_kernels.horizon_step

    def broken(*args):
        errors, target, deviation, trace = real(*args)
        return errors, np.full(6, np.nan), deviation, trace

    monkeypatch.setattr(peec_module._peec_kernels, "horizon_step", broken)
    monkeypatch.setattr(peec._fast, "step", lambda *args: None)  # the general path only
    cmd = peec.step(*_inputs(_scene(L + 1)))
    np.testing.assert_array_equal(cmd.joint_velocity, np.zeros(ROBOT.nv))
    assert cmd.status == "hold: non-finite result" and cmd.fallback
    d = peec.diagnostics
    assert (d.invalid_inputs, d.safe_commands) == (0, 2)


def test_a_non_finite_torque_gives_the_safe_command_and_nan_acceleration_still_raises(
    monkeypatch,
):
    """Torque level: a non-finite qdd raises FloatingPointError (the loop ends the run as
    diverged, ``swell.control.base``); a torque that comes out non-finite otherwise (here the
    gravity term made NaN) gives the safe command."""
    wln = WLN(ROBOT, DT)
    inputs = _inputs(_scene(1))
    real = wln_module._terms_tuple  # the terms as TorqueTerms' arguments
    names = list(inspect.signature(TorqueTerms).parameters)

    def nan_gravity(*args):
        terms = real(*args)
        terms[names.index("gravity")][:] = np.nan
        return terms

    monkeypatch.setattr(wln_module, "_terms_tuple", nan_gravity)
    cmd = wln.step(*inputs)
    assert cmd.status == "hold: non-finite result" and cmd.fallback
    assert np.isfinite(cmd.joint_torque).all() and np.isfinite(cmd.joint_velocity).all()
    d = wln.diagnostics
    assert (d.invalid_inputs, d.safe_commands) == (0, 1)

    def nan_bias(*args):  # tau_c + tau_b NaN: qdd (Eq. 5.12) comes out NaN
        terms = real(*args)
        terms[names.index("bias")][:] = np.nan
        return terms

    monkeypatch.setattr(wln_module, "_terms_tuple", nan_bias)
    with pytest.raises(FloatingPointError):
        wln.step(*inputs)


@pytest.mark.parametrize("name", ["wln", "wln_external", "ejtm"])
def test_the_torque_safe_command_is_gravity_compensation_at_the_last_valid_state(name):
    """tau = tau_g + tau_b at qd = 0 (+ J^T R w with a wrench) for the last valid q and base,
    clipped to the effort limit; the arm held (qdd = 0)."""
    ctrl = _controllers()[name]
    s = _scene(1)
    ctrl.step(*_inputs(s))
    bad = _scene(1)
    bad["q"][4] = np.nan
    bad["base_R"] = np.full((3, 3), np.nan)
    cmd = ctrl.step(*_inputs(bad))
    assert cmd.status == "hold: non-finite joint position arm.q[4]" and cmd.fallback
    base = BaseState(s["base_R"], s["twist"], s["base_acc"])
    terms = torque_terms(ROBOT, s["q"], np.zeros(ROBOT.nv), base, s["base_p"])
    expected = terms.gravity + terms.bias
    if name != "wln":
        expected = expected + wrench_joint_torque(ROBOT, s["q"], PAYLOAD, s["base_R"])
    expected = np.clip(expected, -ctrl.effort_limit, ctrl.effort_limit)
    np.testing.assert_allclose(cmd.joint_torque, expected, rtol=1e-12, atol=1e-12)
    assert np.any(np.abs(expected) > 1.0)  # gravity is really held
    np.testing.assert_array_equal(cmd.joint_acceleration, np.zeros(ROBOT.nv))
    np.testing.assert_array_equal(ctrl.diagnostics.torque_demand, cmd.joint_torque)


def test_the_torque_safe_command_without_any_valid_tick():
    """No valid tick since reset: a finite q is clipped into the limits and the base taken as
    upright and still; a non-finite q leaves nothing to hold against: zero torque."""
    wln = WLN(ROBOT, DT)
    s = _scene(1)
    s["q"][0] = ROBOT.upper[0] + 1.0  # beyond the tolerance: invalid, but finite
    s["base_p"][1] = np.inf
    cmd = wln.step(*_inputs(s))
    assert cmd.status.startswith("hold: joint position arm.q[0] beyond its limits")
    q = np.clip(s["q"], ROBOT.lower, ROBOT.upper)
    terms = torque_terms(ROBOT, q, np.zeros(ROBOT.nv), BaseState())
    np.testing.assert_allclose(
        cmd.joint_torque, np.clip(terms.gravity, -wln.effort_limit, wln.effort_limit), atol=1e-9
    )
    wln.reset()
    s["q"][0] = np.nan
    cmd = wln.step(*_inputs(s))
    np.testing.assert_array_equal(cmd.joint_torque, np.zeros(ROBOT.nv))
    assert wln.diagnostics == Diagnostics(
        invalid_inputs=1,
        safe_commands=1,
        torque_demand=wln.diagnostics.torque_demand,
        joint_acceleration=wln.diagnostics.joint_acceleration,
    )


def test_a_joint_just_past_its_limit_is_still_controlled():
    """Within ``JOINT_LIMIT_TOLERANCE`` of a limit (a joint resting on its end stop) q is valid."""
    from swell.control.validation import JOINT_LIMIT_TOLERANCE

    for name in ("pid", "peec_constrained", "wln"):
        ctrl = CONTROLLERS[name]
        ctrl.reset()
        s = _scene(ROWS[name])
        s["q"][3] = ROBOT.upper[3] + 0.5 * JOINT_LIMIT_TOLERANCE
        cmd = ctrl.step(*_inputs(s))
        assert not cmd.status.startswith("hold"), (name, cmd.status)
        _assert_finite_and_within_limits(name, ctrl, cmd)


class _Glitching:
    """A controller whose arm-state reading is NaN on the ticks in ``bad`` (a sensor glitch)."""

    def __init__(self, inner, bad):
        self.inner, self.bad, self.k = inner, set(bad), 0
        self.horizon, self.dt = inner.horizon, inner.dt
        self.velocity_limit, self.effort_limit = inner.velocity_limit, inner.effort_limit
        self.diagnostics = inner.diagnostics

    def reset(self):
        self.inner.reset()
        self.k = 0

    def step(self, arm, base, forecast, reference):
        if self.k in self.bad:
            arm = ArmState(np.full_like(arm.q, np.nan), arm.dq)
        self.k += 1
        return self.inner.step(arm, base, forecast, reference)


def test_the_loop_survives_a_glitch_and_the_metrics_report_it():
    """A closed loop through two NaN ticks keeps running; the metrics count them (and add the
    keys only when non-zero, so a clean run's metrics are unchanged)."""
    from swell.motion import generate
    from swell.sim import LoopConfig, run_closed_loop, run_metrics, straight_line

    down = np.diag([1.0, -1.0, -1.0])
    sea = generate("antarctic_auv", duration=4.0, rate=100, seed=3)
    line = straight_line([0.6, -0.1, 0.3], [0.6, 0.1, 0.3], down, 0.5, 1.0)
    config = LoopConfig(dt=DT, duration=1.0, warmup=0.5)
    pid = PID(ROBOT, JointResolver(ROBOT, DT))
    log = run_closed_loop(ROBOT, _Glitching(pid, {10, 11}), sea, line, config, None)
    metrics = run_metrics(log)
    assert not log.diverged and log.n == config.steps
    assert metrics["invalid_input_ticks"] == metrics["safe_command_ticks"] == 2
    assert log.fallback[10] and log.fallback[11] and not log.fallback[12]
    np.testing.assert_array_equal(log.dq_command[10], np.zeros(ROBOT.nv))
    clean = run_metrics(run_closed_loop(ROBOT, pid, sea, line, config, None))
    assert "invalid_input_ticks" not in clean and "safe_command_ticks" not in clean
