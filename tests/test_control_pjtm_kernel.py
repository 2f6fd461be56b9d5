"""PJTM's compiled kernel (``_pjtm_kernel.pjtm_tick``) against its numpy form and Eq. 5.14."""

from __future__ import annotations

import numpy as np
import pytest

from swell.control._pjtm_kernel import pjtm_tick, pjtm_tick_numpy


def _args(seed: int, first: bool, scale: float = 1.0, limit: float = 1e3):
    rng = np.random.default_rng(seed)
    jac, jac_dot = scale * rng.normal(size=(6, 7)), rng.normal(size=(6, 7))
    root = rng.normal(size=(7, 7))
    mass = root @ root.T + 0.5 * np.eye(7)
    C = rng.normal(size=(7, 7))
    R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    vectors = [rng.normal(size=k) for k in (6, 6, 7, 7, 7, 7, 7)]
    accel, drift, bias, gravity, delta_tau_g, dq, dq_r = vectors
    return (
        accel, R, drift, jac, jac_dot, np.linalg.inv(mass), mass, C + C.T, bias, gravity,
        delta_tau_g, dq, dq_r, first, 0.5, 1e-3, 0.1, 0.01, np.full(7, limit),
    )  # fmt: skip


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("first", [True, False])
@pytest.mark.parametrize(("scale", "limit"), [(1.0, 1e3), (1e-3, 1e3), (1.0, 0.5)])
def test_kernel_agrees_with_numpy(seed, first, scale, limit):
    """Undamped and damped (a near-singular J), first tick and later, clipping."""
    args = _args(seed, first, scale, limit)
    got, want = pjtm_tick(*args), pjtm_tick_numpy(*args)
    assert got[1] == pytest.approx(want[1], rel=1e-12, abs=1e-300)
    for a, b in zip(got[:5], want[:5], strict=True):
        if np.ndim(a):
            np.testing.assert_allclose(a, b, rtol=1e-11, atol=1e-11)
    np.testing.assert_array_equal(got[5], want[5])
    assert got[6] == want[6]
    if scale < 0.01:
        assert got[1] > 0
    if limit < 1:
        assert got[5].any()


def test_kernel_meets_the_task():
    """J qdd + Jdot qd = xdd (Eq. 5.14's constraint) for an undamped tick: J qdd = u."""
    args = list(_args(9, False))
    args[15] = 0.0  # no damping
    ddq = pjtm_tick(*args)[0]
    accel, R, drift, jac = args[0], args[1], args[2], args[3]
    task = (accel.reshape(2, 3) @ R).reshape(6) - drift
    np.testing.assert_allclose(jac @ ddq, task, atol=1e-9)
