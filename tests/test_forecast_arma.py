"""ARMA forecaster: AutoReg equivalence, Kalman filter by hand, MA terms, bad input."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from swell.errors import InvalidArgumentError, NotReadyError
from swell.forecast import ARMA, MultiARMA
from swell.forecast.arma import min_window


def _ar_process(coefs, n, seed=0, noise=1.0):
    rng = np.random.default_rng(seed)
    p = len(coefs)
    y = np.zeros(n + 200)
    e = noise * rng.standard_normal(n + 200)
    for t in range(p, n + 200):
        y[t] = np.dot(coefs, y[t - p : t][::-1]) + e[t]
    return y[200:]


def _wave(n, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.02
    return (
        np.sin(2 * np.pi * t / 1.2)
        + 0.3 * np.sin(2 * np.pi * t / 3.1 + 1)
        + 0.05 * (rng.standard_normal(n))
    )


@pytest.mark.parametrize(
    ("p", "window", "maker"),
    [(3, 60, lambda n: _ar_process([0.5, -0.3, 0.2], n)), (5, 100, _wave), (40, 250, _wave)],
)
def test_matches_statsmodels_autoreg_over_sliding_windows(p, window, maker):
    from statsmodels.tsa.ar_model import AutoReg

    y = maker(3 * window + 400)
    m = ARMA(p, 0, window=window, kalman=False)
    checked = 0
    for t, v in enumerate(y):
        m.update(v)
        # check right after the first fit, mid-way (incremental updates) and just before and
        # after a rebuild of the normal equations
        if m.ready and (t - window + 1) % 37 in (0, 1):
            w = y[t - window + 1 : t + 1]
            np.testing.assert_array_equal(m.window_values(), w)
            r = AutoReg(w, lags=p, trend="n").fit()
            np.testing.assert_allclose(m.coefficients, r.params, rtol=0, atol=1e-8)
            mean, var = m.forecast(25)
            np.testing.assert_allclose(mean, r.forecast(25), rtol=0, atol=1e-8)
            assert np.isclose(m.sigma2, r.sigma2, rtol=1e-6)
            checked += 1
    assert checked > 10


def test_forecast_variance_matches_psi_weights_without_kalman():
    from statsmodels.tsa.ar_model import AutoReg

    y = _ar_process([0.6, -0.2], 400, seed=3)
    m = ARMA(2, 0, window=300, kalman=False)
    for v in y:
        m.update(v)
    r = AutoReg(m.window_values(), lags=2, trend="n").fit()
    pred = r.get_prediction(start=300, end=309)
    _, var = m.forecast(10)
    np.testing.assert_allclose(var, pred.var_pred_mean, rtol=1e-6)


def test_kalman_filter_matches_hand_worked_ar1():
    """One Kalman step of ARMA(1,0) with a fixed sensor variance, worked by hand (App. A)."""
    y = _ar_process([0.8], 40, seed=5)
    R = 0.3
    m = ARMA(1, 0, window=20, sensor_var=R)
    for v in y[:20]:
        m.update(v)
    # after the first fit: state = last sample, P = R
    w = y[:20]
    a0 = float(w[:-1] @ w[1:] / (w[:-1] @ w[:-1]))
    s20 = float(np.mean((w[1:] - a0 * w[:-1]) ** 2))
    assert m.coefficients[0] == pytest.approx(a0, abs=1e-12)
    assert m.sigma2 == pytest.approx(s20, rel=1e-10)
    assert m.state[0, 0] == pytest.approx(w[-1])
    assert m.state_covariance[0, 0, 0] == pytest.approx(R)
    # one new sample: predict with the old fit, correct, then refit on the slid window
    z = y[20]
    x_pred = a0 * w[-1]
    P_pred = a0 * a0 * R + s20
    K = P_pred / (P_pred + R)
    x_new = x_pred + K * (z - x_pred)
    P_new = (1 - K) * P_pred
    m.update(z)
    assert m.state[0, 0] == pytest.approx(x_new, abs=1e-12)
    assert m.state_covariance[0, 0, 0] == pytest.approx(P_new, abs=1e-12)
    w2 = y[1:21]
    a1 = float(w2[:-1] @ w2[1:] / (w2[:-1] @ w2[:-1]))
    s21 = float(np.mean((w2[1:] - a1 * w2[:-1]) ** 2))
    mean, var = m.forecast(4)
    h = np.arange(1, 5)
    np.testing.assert_allclose(mean, a1**h * x_new, atol=1e-12)
    psi2 = np.cumsum(a1 ** (2 * (h - 1)))
    np.testing.assert_allclose(var, a1 ** (2 * h) * P_new + s21 * psi2, rtol=1e-10)


def test_multichannel_equals_independent_scalars():
    ys = np.stack([_wave(400, seed=s) for s in range(3)])
    multi = MultiARMA(4, 0, window=80, channels=3)
    singles = [ARMA(4, 0, window=80) for _ in range(3)]
    for t in range(ys.shape[1]):
        multi.update(ys[:, t])
        for s, v in zip(singles, ys[:, t], strict=True):
            s.update(v)
    mm, mv = multi.forecast(12)
    for c, s in enumerate(singles):
        sm, sv = s.forecast(12)
        np.testing.assert_allclose(mm[c], sm, atol=1e-10)
        np.testing.assert_allclose(mv[c], sv, rtol=1e-8)


def test_long_horizon_doubling_matches_short_solve():
    y = _wave(600)
    m = ARMA(5, 0, window=100)
    for v in y:
        m.update(v)
    m32, v32 = m.forecast(32)  # triangular-solve path
    m40, v40 = m.forecast(40)  # doubling path
    np.testing.assert_allclose(m40[:32], m32, atol=1e-10)
    np.testing.assert_allclose(v40[:32], v32, rtol=1e-8)


def test_arma11_hannan_rissanen_recovers_coefficients():
    rng = np.random.default_rng(11)
    n = 3000
    e = rng.standard_normal(n)
    y = np.zeros(n)
    for t in range(1, n):
        y[t] = 0.7 * y[t - 1] + e[t] + 0.4 * e[t - 1]
    m = ARMA(1, 1, window=2000, kalman=False)
    for v in y:
        m.update(v)
    assert m.coefficients[0] == pytest.approx(0.7, abs=0.06)
    assert m.ma_coefficients[0] == pytest.approx(0.4, abs=0.08)
    mean, var = m.forecast(5)
    assert np.all(np.isfinite(mean)) and np.all(np.diff(var) > 0)


def test_warmup_forecast_is_last_value_with_growing_variance():
    m = ARMA(5, 0, window=100)
    with pytest.raises(NotReadyError, match="before any update"):
        m.forecast(3)
    for v in (1.0, 1.5, 1.2):
        m.update(v)
    assert not m.ready
    mean, var = m.forecast(4)
    np.testing.assert_array_equal(mean, 1.2)
    assert np.all(np.diff(var) > 0) and np.all(np.isfinite(var))


def test_warmup_variance_does_not_depend_on_the_callers_buffer():
    """A caller that refills one buffer for every sample (as the pose forecaster does) gets
    the warm-up variance of fresh arrays: the forecaster keeps its own copy of the last
    sample (an alias of the caller's buffer made every increment zero)."""
    rng = np.random.default_rng(4)
    samples = np.cumsum(rng.normal(scale=0.1, size=(40, 3)), axis=0)
    fresh, reused = MultiARMA(2, window=80, channels=3), MultiARMA(2, window=80, channels=3)
    buffer = np.empty(3)
    for sample in samples:
        fresh.update(sample.copy())
        buffer[:] = sample
        reused.update(buffer)
    for a, b in zip(fresh.forecast(5), reused.forecast(5), strict=True):
        np.testing.assert_array_equal(a, b)
    increments = np.diff(samples, axis=0)
    np.testing.assert_allclose(
        reused.forecast(1)[1][:, 0], (increments**2).sum(axis=0) / (len(samples) - 1)
    )


def test_nan_samples_raise_by_default_and_are_predicted_on_request():
    y = _wave(300)
    m = ARMA(5, 0, window=100)
    for v in y[:150]:
        m.update(v)
    with pytest.raises(ValueError, match="tick 150"):
        m.update(float("nan"))
    m2 = ARMA(5, 0, window=100, nan_policy="predict")
    for v in y[:150]:
        m2.update(v)
    _, v_before = m2.forecast(5)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m2.update(float("nan"))
        m2.update(float("nan"))
    mean, var = m2.forecast(5)
    assert np.all(np.isfinite(mean)) and np.all(np.isfinite(var))
    assert var[0] > v_before[0]  # two missing samples: less certain
    assert m2.n_missing == 2
    with pytest.raises(ValueError, match="nan_policy"):
        ARMA(2, 0, window=50, nan_policy="ignore")


def test_window_too_short_and_bad_orders():
    with pytest.raises(InvalidArgumentError, match="too short for ARMA"):
        ARMA(40, 0, window=60)
    with pytest.raises(ValueError, match="too short"):
        ARMA(3, 2, window=5)  # shorter than p + q
    assert min_window(40, 0) == 81
    with pytest.raises(InvalidArgumentError, match="order p") as err:
        ARMA(0, 0, window=50)
    assert err.value.name == "p"


def test_constant_and_noise_free_signals_give_finite_forecasts():
    m = ARMA(5, 0, window=50)
    for _ in range(80):
        m.update(2.5)
    mean, var = m.forecast(20)
    np.testing.assert_allclose(mean, 2.5, atol=1e-6)
    assert np.all(np.isfinite(var))
    # smooth, noise-free motion makes AR(40) rank deficient: the condition cap keeps it stable
    t = np.arange(2000) * 0.02
    y = np.sin(2 * np.pi * t / 1.2) + 0.5 * np.sin(2 * np.pi * t / 2.9)
    m = ARMA(40, 0, window=250)
    for v in y:
        m.update(v)
        if m.ready:
            mean, var = m.forecast(250)
    assert np.all(np.isfinite(mean)) and np.max(np.abs(mean)) < 10
