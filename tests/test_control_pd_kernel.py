"""The PD law's kernel (``_pd_kernel.pd_acceleration``, Eq. 5.20) against its numpy form."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from swell.control._pd_kernel import pd_acceleration, pd_acceleration_numpy

_NONE = np.empty(0)


@pytest.mark.parametrize("angle", [0.0, 1e-9, 1e-6, 3e-5, 1e-3, 0.3, 1.5, 2.0])
@pytest.mark.parametrize("with_acc", [False, True])
def test_kernel_agrees_with_numpy(angle, with_acc):
    rng = np.random.default_rng(int(angle * 1e9) % 1000 + with_acc)
    R = pin.exp3(rng.normal(size=3))
    axis = rng.normal(size=3)
    ref_R = pin.exp3(angle * axis / np.linalg.norm(axis)) @ R
    T = pin.SE3(R, rng.normal(size=3)).homogeneous
    args = (
        T,
        rng.normal(size=3),
        ref_R,
        rng.normal(size=6),
        rng.normal(size=6) if with_acc else _NONE,
        rng.normal(size=6),
        np.array([30.0, 30, 30, 20, 20, 20]),
        np.array([12.0, 12, 12, 10, 10, 10]),
    )
    out = np.empty(6)
    assert pd_acceleration(*args, out)
    np.testing.assert_allclose(out, pd_acceleration_numpy(*args), rtol=1e-13, atol=1e-13)


def test_kernel_declines_errors_near_pi():
    """Beyond 120 degrees the kernel leaves a_des to the numpy form (``pin.log3``)."""
    T = np.eye(4)
    ref_R = pin.exp3(np.array([0.0, 0.0, 2.5]))
    args = (T, np.zeros(3), ref_R, np.zeros(6), _NONE, np.zeros(6), np.ones(6), np.ones(6))
    assert not pd_acceleration(*args, np.empty(6))
    np.testing.assert_allclose(pd_acceleration_numpy(*args)[3:], [0.0, 0.0, 2.5], atol=1e-12)
