"""EJTM's compiled kernel (``_ejtm_kernel.ejtm_tick``) against its numpy form and Eq. 6.4."""

from __future__ import annotations

import numpy as np
import pytest

from swell.control._ejtm_kernel import ejtm_tick, ejtm_tick_numpy
from swell.control._torque_kernels import OVER_LIMIT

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
