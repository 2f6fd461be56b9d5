"""The Hannan-Rissanen fit with sliding normal matrices equals the fit built from the window."""

from __future__ import annotations

import numpy as np
import pytest

from swell.forecast.arma import MultiARMA


def _arma_signal(n: int, channels: int, seed: int) -> np.ndarray:
    """ARMA(2, 1) noise per channel plus a slow sine: well-conditioned windows."""
    rng = np.random.default_rng(seed)
    e = rng.standard_normal((n, channels))
    y = np.zeros((n, channels))
    for t in range(2, n):
        y[t] = 1.2 * y[t - 1] - 0.5 * y[t - 2] + e[t] + 0.4 * e[t - 1]
    return y + np.sin(0.01 * np.arange(n))[:, None]


@pytest.mark.parametrize("refit_every", [1, 3])
def test_sliding_fit_equals_the_fit_from_the_window(refit_every):
    y = _arma_signal(400, 2, seed=4)
    y[250, 1] = np.nan  # a missing sample: its prediction enters both windows
    kw = dict(window=80, channels=2, refit_every=refit_every, nan_policy="predict")
    sliding, rebuilt = MultiARMA(4, 2, **kw), MultiARMA(4, 2, **kw)
    rebuilt.hr_sliding = False
    checked = 0
    for k, sample in enumerate(y):
        sliding.update(sample)
        rebuilt.update(sample)
        if k >= 80 and k % 7 == 0:
            np.testing.assert_allclose(sliding.coefficients, rebuilt.coefficients, atol=1e-9)
            np.testing.assert_allclose(sliding.ma_coefficients, rebuilt.ma_coefficients, atol=1e-9)
            np.testing.assert_allclose(sliding.sigma2, rebuilt.sigma2, rtol=1e-9)
            mean_s, var_s = sliding.forecast(20)
            mean_r, var_r = rebuilt.forecast(20)
            np.testing.assert_allclose(mean_s, mean_r, rtol=1e-9, atol=1e-9)
            np.testing.assert_allclose(var_s, var_r, rtol=1e-9)
            checked += 1
    assert checked > 40


def test_slid_matrices_equal_the_matrices_built_from_the_window():
    y = _arma_signal(300, 1, seed=5)
    f = MultiARMA(3, 1, window=60)
    for k, sample in enumerate(y):
        f.update(sample)
        if k in (61, 100, 117, 299):  # between rebuilds (every 60 ticks) and just after one
            slid_m1, slid_m = f._M1.copy(), f._M.copy()
            f._rebuild_hr()
            np.testing.assert_allclose(slid_m1, f._M1, rtol=1e-11, atol=1e-9)
            np.testing.assert_allclose(slid_m, f._M, rtol=1e-11, atol=1e-9)
