"""Every controller keeps its telemetry in one typed ``Diagnostics``, fills it in ``step`` and
clears it in ``reset``, and says which limits its commands respect."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from control_scenes import tick
from swell.control import (
    EJTM,
    PEEC,
    PID,
    PJTM,
    WLN,
    BaseMeasurement,
    Controller,
    Diagnostics,
    JointResolver,
    PIDFeedforward,
    Reference,
    StaticForecast,
    WLNExternal,
)
from swell.robots import ExternalWrench

DT = 0.01
PAYLOAD = ExternalWrench.payload(2.0)


def _torque_controllers(robot):
    limit = np.full(robot.nv, 1.0)  # low: every tick clips
    return {
        "wln": WLN(robot, DT, effort_limit=limit),
        "pjtm": PJTM(robot, DT, horizon=3, effort_limit=limit),
        "wln_external": WLNExternal(robot, DT, PAYLOAD, effort_limit=limit),
        "ejtm": EJTM(robot, DT, PAYLOAD, horizon=3, effort_limit=limit),
    }


@pytest.mark.parametrize("name", ["wln", "pjtm", "wln_external", "ejtm"])
def test_torque_controllers_fill_and_clear_their_diagnostics(sawyer, name):
    ctrl = _torque_controllers(sawyer)[name]
    assert isinstance(ctrl, Controller) and isinstance(ctrl.diagnostics, Diagnostics)
    np.testing.assert_array_equal(ctrl.velocity_limit, sawyer.velocity_limit)
    np.testing.assert_array_equal(ctrl.effort_limit, np.full(7, 1.0))
    arm, base, ref = tick(sawyer, sawyer.home, np.full(7, 0.1), offset=(0.02, 0.0, 0.0))
    L = 3
    tilt = np.array([pin.rpy.rpyToMatrix(0.05 * (i + 1), 0.0, 0.0) for i in range(L)])
    good = StaticForecast(np.zeros((L, 3)), tilt)
    broken = StaticForecast(np.zeros((L, 3)), np.full((L, 3, 3), np.nan))
    still = BaseMeasurement(base.T_world_base)  # no twist, no acceleration
    ctrl.step(arm, base, good, ref)
    cmd = ctrl.step(arm, still, broken, Reference(ref.positions, ref.rotations))
    d = ctrl.diagnostics
    assert d.torque_clips == 2 and cmd.saturated
    assert d.incomplete_base_states == 1
    assert np.abs(d.torque_demand).max() > 1.0 >= np.abs(cmd.joint_torque).max()
    np.testing.assert_allclose(cmd.joint_velocity, arm.dq + DT * d.joint_acceleration)
    if name in ("pjtm", "ejtm"):
        assert d.forecast_rejections == 1
        np.testing.assert_array_equal(d.gravity_change, np.zeros(3))  # the rejected tick
    else:
        assert d.forecast_rejections == 0 and d.gravity_change is None
    assert d.qp_solves == d.qp_failures == d.damped_steps == 0
    ctrl.reset()
    assert ctrl.diagnostics == Diagnostics()


def test_damped_steps_are_counted(sawyer):
    from swell.control import Damping

    ctrl = WLN(sawyer, DT, damping=Damping(threshold=10.0))
    arm, base, ref = tick(sawyer, sawyer.home)
    ctrl.step(arm, base, None, ref)
    ctrl.step(arm, base, None, ref)
    assert ctrl.diagnostics.damped_steps == 2


def test_peec_counts_qp_solves_failures_and_rejected_forecasts(sawyer, monkeypatch):
    import daqp

    cap = np.full(7, 0.05)
    peec = PEEC(sawyer, JointResolver(sawyer, DT, velocity_limit=cap), 5, 1.0, 0.1)
    assert isinstance(peec, Controller)
    np.testing.assert_array_equal(peec.velocity_limit, cap)
    np.testing.assert_array_equal(peec.effort_limit, sawyer.effort_limit)
    q = sawyer.home
    T = sawyer.fk(q)
    L = 5
    far = T.translation + np.array([0.3, 0.0, 0.0])
    ref = Reference(np.tile(far, (L + 1, 1)), np.tile(T.rotation, (L + 1, 1, 1)))
    base = BaseMeasurement(pin.SE3.Identity(), np.zeros(6))
    forecast = StaticForecast(np.zeros((L, 3)), np.tile(np.eye(3), (L, 1, 1)))
    arm, _, _ = tick(sawyer, q)
    peec.step(arm, base, forecast, ref)  # the cap binds: one QP
    assert peec.diagnostics.qp_solves == 1 and peec.diagnostics.qp_failures == 0
    monkeypatch.setattr(daqp, "solve", lambda *a, **k: (None, None, -1, {}))  # DAQP fails
    peec.step(arm, base, forecast, ref)
    broken = StaticForecast(np.full((L, 3), np.nan), forecast.rotations)
    peec.step(arm, base, broken, ref)
    d = peec.diagnostics
    assert (d.qp_solves, d.qp_failures, d.forecast_rejections) == (3, 2, 1)
    assert d.torque_clips == 0 and d.joint_acceleration is None
    peec.reset()
    assert peec.diagnostics == Diagnostics()


@pytest.mark.parametrize("cls", [PID, PIDFeedforward])
def test_pid_reports_its_limits_and_default_diagnostics(sawyer, cls):
    cap = np.full(7, 0.3)
    pid = cls(sawyer, JointResolver(sawyer, DT, velocity_limit=cap))
    assert isinstance(pid, Controller)
    np.testing.assert_array_equal(pid.velocity_limit, cap)
    np.testing.assert_array_equal(pid.effort_limit, sawyer.effort_limit)
    arm, base, ref = tick(sawyer, sawyer.home, offset=(0.05, 0.0, 0.0))
    cmd = pid.step(arm, BaseMeasurement(base.T_world_base, np.zeros(6)), None, ref)
    assert np.all(np.abs(cmd.joint_velocity) <= cap + 1e-12)
    assert pid.diagnostics == Diagnostics()
