"""The torque-level command kernel (``swell.control._torque_kernels``) against its numpy form."""

from __future__ import annotations

import numpy as np
import pytest

from swell.control import _torque_kernels as K
from swell.robots import load


@pytest.fixture(scope="module")
def sawyer():
    return load("sawyer")


def _case(sawyer, rng, external: bool):
    import pinocchio as pin

    q = sawyer.random_configuration(rng)
    mass = pin.crba(sawyer.model, sawyer.data, q).copy()
    n = sawyer.nv
    return (
        mass,
        rng.normal(size=n) * 5,
        rng.normal(size=n),
        rng.normal(size=n) * 10,
        rng.normal(size=n) if external else np.empty(0),
        rng.normal(size=n),
        0.01,
        sawyer.effort_limit,
    )


@pytest.mark.parametrize("external", [False, True])
def test_the_kernel_equals_numpy_bit_for_bit(sawyer, external):
    rng = np.random.default_rng(2)
    flagged = 0
    for _ in range(300):
        args = list(_case(sawyer, rng, external))
        if rng.random() < 0.3:
            args[1] = args[1] * 20  # torques beyond the limits
        got, expected = K.command_terms(*args), K.command_numpy(*args)
        for a, b in zip(got[:3], expected[:3], strict=True):
            np.testing.assert_array_equal(a, b)
        assert got[3] == expected[3]
        flagged += got[3] != 0
    assert 30 < flagged < 300


def test_the_flags_say_what_is_wrong(sawyer):
    rng = np.random.default_rng(4)
    mass, ddq, bias, gravity, external, dq, dt, limit = _case(sawyer, rng, False)
    bad = ddq.copy()
    bad[2] = np.nan
    assert K.command_terms(mass, bad, bias, gravity, external, dq, dt, limit)[3] == K.QDD_NONFINITE
    inf_bias = bias.copy()
    inf_bias[0] = np.inf  # beyond a finite limit: clipped to it, so the result is finite
    flags = K.command_terms(mass, ddq, inf_bias, gravity, external, dq, dt, limit)[3]
    assert flags & K.OVER_LIMIT and not flags & K.RESULT_NONFINITE
    nan_bias = bias.copy()
    nan_bias[0] = np.nan
    flags = K.command_terms(mass, ddq, nan_bias, gravity, external, dq, dt, limit)[3]
    assert flags & K.RESULT_NONFINITE
    for flags_of in (K.command_terms, K.command_numpy):
        no_limit = np.full(sawyer.nv, np.inf)
        assert flags_of(mass, ddq, inf_bias, gravity, external, dq, dt, no_limit)[3] == (
            K.RESULT_NONFINITE
        )
