"""The compiled AR tick (swell.forecast._ar_kernels) equals the numpy code it replaces."""

from __future__ import annotations

import numpy as np
import pytest

from swell.forecast import _ar_kernels
from swell.forecast.arma import MultiARMA
from swell.spatial import rpy_to_rotation


def _signal(n: int, channels: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.01
    base = np.sin(2 * np.pi * t / 1.2)[:, None] * rng.uniform(0.5, 2, channels)
    return base + 0.01 * rng.standard_normal((n, channels))


@pytest.mark.parametrize(
    "options",
    [{"kalman": True}, {"kalman": False}, {"kalman": True, "sensor_var": 1e-4}],
    ids=["kalman", "no_kalman", "fixed_sensor_var"],
)
@pytest.mark.parametrize("p, channels", [(5, 6), (3, 2)], ids=["6x5_unrolled", "generic"])
def test_compiled_tick_equals_numpy_tick(options, p, channels, monkeypatch):
    y = _signal(700, channels, seed=1)
    compiled = MultiARMA(p, 0, window=100, channels=channels, **options)
    reference = MultiARMA(p, 0, window=100, channels=channels, **options)
    for k, sample in enumerate(y):
        compiled.update(sample)
        with monkeypatch.context() as m:
            m.setattr(_ar_kernels, "ENABLED", False)
            reference.update(sample)
        if k > 100 and k % 37 == 0:
            np.testing.assert_allclose(compiled.coefficients, reference.coefficients, atol=1e-9)
            np.testing.assert_allclose(compiled.state, reference.state, atol=1e-10)
            np.testing.assert_allclose(
                compiled.state_covariance, reference.state_covariance, rtol=1e-8, atol=1e-14
            )
            mean_c, var_c = compiled.forecast(10)
            with monkeypatch.context() as m:
                m.setattr(_ar_kernels, "ENABLED", False)
                mean_r, var_r = reference.forecast(10)
            np.testing.assert_allclose(mean_c, mean_r, atol=1e-10)
            np.testing.assert_allclose(var_c, var_r, rtol=1e-8, atol=1e-14)
    assert compiled.n_fallbacks == reference.n_fallbacks == 0


def test_compiled_euler_rotations_equal_spatial_rpy_to_rotation():
    """The pose forecaster's compiled kernel is swell.spatial.rpy_to_rotation, to round-off
    (test_spatial.py checks that one against pinocchio.rpy)."""
    rpy = np.random.default_rng(3).uniform(-3, 3, size=(20, 3))
    np.testing.assert_allclose(_ar_kernels.euler_rotations(rpy), rpy_to_rotation(rpy), atol=1e-15)
