"""EJTM's compiled kernels (``_ejtm_kernel.ejtm_tick``, ``ejtm_step``) against their numpy forms
and Eq. 6.4."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from swell.control._ejtm_kernel import (
    ejtm_step,
    ejtm_step_numpy,
    ejtm_tick,
    ejtm_tick_numpy,
    pack_limits,
    pack_settings,
)
from swell.control._pd_kernel import pd_acceleration
from swell.control._terms_kernels import world_pose_and_motion
from swell.control._torque_kernels import OVER_LIMIT
from swell.control._wln_kernel import PD_OUTSIDE

LOWER, UPPER = np.full(7, -1.0), np.full(7, 1.0)


def _args(seed, *, first=False, scale=1.0, virtual=False, limits=True, planned=True,
          ramp=0.5, anchor=0.0, limit=1e3, local=False):  # fmt: skip
    rng = np.random.default_rng(seed)
    jac, jac_dot = scale * rng.normal(size=(6, 7)), rng.normal(size=(6, 7))
    root = rng.normal(size=(7, 7))
    mass = root @ root.T + 0.5 * np.eye(7)
    C = rng.normal(size=(7, 7))
    R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    accel, drift, wrench = rng.normal(size=(3, 6))
    bias, gravity, delta_tau_g, weight, dq, previous = rng.normal(size=(6, 7))
    wrench_jac = rng.normal(size=(6, 7))
    rotation = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    positions = rng.uniform(-0.95, 0.95, size=7)  # some near a limit, some mid-range
    return (
        accel, R, drift, jac, jac_dot, np.linalg.inv(mass), mass, C, bias, gravity, delta_tau_g,
        wrench_jac, 30.0 * wrench, rotation, 1e-3 * weight**2, local, dq, positions, LOWER,
        UPPER, virtual, limits, planned, ramp, 0.8, 1.0, 0.2, anchor, previous, first, 1e-3, 0.1,
        0.01, np.full(7, limit),
    )  # fmt: skip


THRESHOLD = 30  # the index of the damping threshold w_0 in ``_args``

CASES = {
    "default": {},
    "first tick": {"first": True},
    "damped": {"scale": 1e-3},
    "virtual joints": {"virtual": True},
    "no joint limits": {"limits": False},
    "measured direction, switch": {"planned": False, "ramp": 0.0},
    "printed anchor": {"anchor": 1.0},
    "blended anchor": {"anchor": 0.4},
    "clipped": {"limit": 0.5},
    "local wrench": {"local": True},
}


def _run(kernel, args):
    """(lambda^2, flags, qdd, tau, dq + dt qdd, qd_r, D) of ``kernel`` on ``args``."""
    out = np.full((5, 7), np.nan)
    lam2, flags = kernel(*args, out)
    return (lam2, flags, *out)


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("case", list(CASES))
def test_kernel_agrees_with_numpy(seed, case):
    """Every branch: penalty on and off, virtual joints, the anchors, damping, clipping."""
    args = _args(seed, **CASES[case])
    got, want = _run(ejtm_tick, args), _run(ejtm_tick_numpy, args)
    assert got[0] == pytest.approx(want[0], rel=1e-12, abs=1e-300)
    assert got[1] == want[1]
    for a, b in zip(got[2:], want[2:], strict=True):
        assert np.all(np.isfinite(a))
        np.testing.assert_allclose(a, b, rtol=1e-11, atol=1e-11)


def test_the_cases_exercise_the_branches():
    """The joint-limit penalty is active in the default case and off without limits; the damped
    case damps; the clipped case clips (so the agreement above covers those paths)."""
    assert _run(ejtm_tick, _args(0))[6].any()
    assert not _run(ejtm_tick, _args(0, limits=False))[6].any()
    assert _run(ejtm_tick, _args(0, scale=1e-3))[0] > 0
    assert _run(ejtm_tick, _args(0, limit=0.5))[1] & OVER_LIMIT
    assert not _run(ejtm_tick, _args(0))[1] & OVER_LIMIT


def test_kernel_meets_the_task():
    """J qdd + Jdot qd = xdd (Eq. 6.4's constraint) for an undamped tick: J qdd = u."""
    args = list(_args(9))
    args[THRESHOLD] = 0.0  # no damping
    ddq = _run(ejtm_tick, args)[2]
    accel, R, drift, jac = args[0], args[1], args[2], args[3]
    task = (accel.reshape(2, 3) @ R).reshape(6) - drift
    np.testing.assert_allclose(jac @ ddq, task, atol=1e-9)


def _step_args(seed, *, orientation=0.3, acc=True, **case):
    """``ejtm_step``'s arguments for ``_args(seed, **case)``'s tick, with a pose and reference
    (a reference rotation ``orientation`` rad from the end-effector's) in place of a_des."""
    (_, R, _, jac, jac_dot, mass_inv, mass, C, bias, gravity, delta_tau_g, wrench_jac, wrench,
     rotation, weight, local, dq, positions, lower, upper, virtual, limits, planned, ramp, alpha,
     beta, gamma, anchor, previous, first, threshold, max_damping, dt,
     effort) = _args(seed, **case)  # fmt: skip
    rng = np.random.default_rng(100 + seed)
    T_base_ee = np.eye(4)
    T_base_ee[:3, :3] = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    T_base_ee[:3, :3] *= np.sign(np.linalg.det(T_base_ee[:3, :3]))
    T_base_ee[:3, 3] = rng.normal(size=3)
    velocity, acceleration, p = rng.normal(size=6), rng.normal(size=6), rng.normal(size=3)
    axis = rng.normal(size=3)
    turn = pin.exp3(orientation * axis / np.linalg.norm(axis))
    ref_rotations = (turn @ R @ T_base_ee[:3, :3])[None]
    ref_positions = rng.normal(size=(1, 3))
    ref_twist = rng.normal(size=6)
    ref_acc = rng.normal(size=6) if acc else np.empty(0)
    gains = np.abs(rng.normal(size=12)) * 10.0
    packed_limits = pack_limits(weight, lower, upper, effort)
    settings = pack_settings(wrench, local, virtual, limits, planned, ramp, alpha, beta, anchor,
                             threshold, max_damping, dt)  # fmt: skip
    return (T_base_ee, velocity, acceleration, p, np.full(40, np.nan), ref_positions,
            ref_rotations, ref_twist, ref_acc, gains, R, jac, jac_dot, mass_inv, mass, C, bias,
            gravity, delta_tau_g, wrench_jac, rotation, dq, positions, previous, first, gamma,
            packed_limits, settings)  # fmt: skip


@pytest.mark.parametrize("seed", range(2))
@pytest.mark.parametrize("case", list(CASES))
def test_step_is_the_tick_after_the_pose_and_the_pd_law(seed, case):
    """``ejtm_step`` = ``ejtm_tick`` on the compiled pose and a_des, bit for bit, and agrees with
    ``ejtm_step_numpy`` (its numpy form) to 1e-11, in every branch of ``CASES``."""
    args = _step_args(seed, **CASES[case])
    got = _run(ejtm_step, args)
    pose_motion = args[4]
    want_pose = np.full(40, np.nan)
    a_des = np.empty(6)
    world_pose_and_motion(args[10], args[3], args[0], args[1], args[2], want_pose)
    np.testing.assert_array_equal(pose_motion, want_pose)
    assert pd_acceleration(want_pose[:16].reshape(4, 4), args[5][0], args[6][0], args[7],
                           args[8], want_pose[16:22], args[9][:6], args[9][6:], a_des)  # fmt: skip
    tick_args = list(_args(seed, **CASES[case]))
    tick_args[0], tick_args[2] = a_des, want_pose[34:40]
    tick = _run(ejtm_tick, tick_args)
    assert got[:2] == tick[:2]
    for a, b in zip(got[2:], tick[2:], strict=True):
        np.testing.assert_array_equal(a, b)
    numpy_args = list(args)
    numpy_args[4] = np.full(40, np.nan)
    want = _run(ejtm_step_numpy, numpy_args)
    np.testing.assert_allclose(numpy_args[4], pose_motion, rtol=1e-13, atol=1e-13)
    assert got[0] == pytest.approx(want[0], rel=1e-12, abs=1e-300)
    assert got[1] == want[1]
    for a, b in zip(got[2:], want[2:], strict=True):
        assert np.all(np.isfinite(a))
        np.testing.assert_allclose(a, b, rtol=1e-11, atol=1e-11)


def test_step_without_a_reference_acceleration():
    args = _step_args(0, acc=False)
    got = _run(ejtm_step, args)
    numpy_args = list(args)
    numpy_args[4] = np.empty(40)
    want = _run(ejtm_step_numpy, numpy_args)
    for a, b in zip(got[2:], want[2:], strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-11, atol=1e-11)


def test_step_reports_an_orientation_error_beyond_its_log3():
    """Beyond 120 degrees the step computes nothing but the pose and says so (PD_OUTSIDE)."""
    args = _step_args(0, orientation=2.5)
    lam2, flags, *rows = _run(ejtm_step, args)
    assert flags == PD_OUTSIDE
    assert np.all(np.isnan(rows))
    assert np.all(np.isfinite(args[4]))
