"""Metrics (Eqs. 2.1-2.5), analysis (3.5-3.9), calibration, rolling-origin evaluation, CLI."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from conftest import needs_data
from swell.forecast import ARMA, Calibrated
from swell.forecast import metrics as M
from swell.forecast.analysis import acf, autocorrelation_matrix, pacf, stationarity
from swell.forecast.calibration import LeadCalibrator
from swell.forecast.evaluate import rolling_origin


def _ar2(n, seed=0):
    rng = np.random.default_rng(seed)
    e = rng.standard_normal(n + 100)
    y = np.zeros(n + 100)
    for t in range(2, n + 100):
        y[t] = 1.2 * y[t - 1] - 0.5 * y[t - 2] + e[t]
    return y[100:]


def test_theil_u_is_zero_for_perfect_and_one_for_last_value():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(3, 200))
    o = rng.normal(size=(3, 200))
    np.testing.assert_array_equal(M.theil_u(a, a, o), 0.0)
    np.testing.assert_allclose(M.theil_u(a, o, o), 1.0)
    assert M.theil_u(a, a + 0.1, o)[0] > 0


def test_theil_u_of_last_value_model_in_the_evaluation_is_one():
    y = _ar2(1500)
    res = rolling_origin({"y": y}, 0.1, ["last"], [0.1, 0.5, 1.0], cal_min_count=20)
    np.testing.assert_allclose(res.theil[0, 0], 1.0, atol=1e-12)


def test_metrics_basic_values_and_errors():
    a = np.array([1.0, 2.0, 3.0])
    f = np.array([1.0, 2.0, 5.0])
    assert M.rmse(a, f) == pytest.approx(np.sqrt(4 / 3))
    assert M.standard_error(a, f, np.full(3, 4.0)) == pytest.approx(np.sqrt(1 / 3))
    assert M.coverage(a, f, np.full(3, 0.25)) == pytest.approx(2 / 3)
    ll = M.gaussian_log_likelihood(a - f)
    assert M.aic(ll, 2) == pytest.approx(-2 * ll + 4)
    assert M.bic(ll, 2, 3) == pytest.approx(-2 * ll + 4 * np.log(3))
    with pytest.raises(ValueError, match="non-finite"):
        M.rmse(a, [1.0, np.nan, 2.0])
    with pytest.raises(ValueError, match="positive"):
        M.standard_error(a, f, np.zeros(3))


def test_sigma_se_near_one_for_ar_process_with_true_model():
    y = _ar2(6000, seed=4)
    res = rolling_origin(
        {"y": y},
        1.0,
        ["arma:2,0"],
        [1, 3, 10],
        windows={"arma:2,0": 1000},
        model_options={"arma:2,0": {"kalman": False}},
        stride=2,
    )
    se = res.se_raw[0, 0]
    assert np.all((se > 0.9) & (se < 1.1)), se
    cov = res.cov_raw[0, 0]
    assert np.all((cov > 0.93) & (cov < 0.97)), cov


class _Overconfident:
    """ARMA whose variance is understated 25-fold (sigma_SE ~ 5)."""

    def __init__(self):
        self.inner = ARMA(2, 0, window=500, kalman=False)

    def update(self, y):
        self.inner.update(y)

    def forecast(self, steps):
        m, v = self.inner.forecast(steps)
        return m, v / 25.0

    @property
    def ready(self):
        return self.inner.ready

    def reset(self):
        self.inner.reset()


def test_calibration_brings_an_overconfident_forecaster_into_the_band():
    y = _ar2(8000, seed=7)
    cal = Calibrated(_Overconfident(), memory=500, max_steps=10)
    L = 5
    raw, calv, means, outcomes = [], [], [], []
    for t in range(len(y) - L):
        cal.update(y[t])
        if cal.ready:
            m, v = cal.forecast(L)
            _, vr = cal.inner.forecast(L)
            if t >= 4000:  # held out: the calibration only saw errors before each origin
                means.append(m)
                calv.append(v)
                raw.append(vr)
                outcomes.append(y[t + 1 : t + 1 + L])
    a, f = np.array(outcomes).T, np.array(means).T
    se_raw = M.standard_error(a, f, np.array(raw).T)
    se = M.standard_error(a, f, np.array(calv).T)
    cov = M.coverage(a, f, np.array(calv).T)
    assert np.all(se_raw > 3)
    assert np.all((se > 0.7) & (se < 1.5)), se
    assert np.all((cov > 0.90) & (cov < 0.98)), cov


def test_lead_calibrator_memory_spans_lead_lengths():
    """Rule 1: lead h stores one error in every ceil(h / per_lead); memory spans lead lengths."""
    cal = LeadCalibrator(3, memory=10, min_count=5, lead_lengths=np.array([1.0, 50.0, 200.0]))
    np.testing.assert_array_equal(cal.stride, [1, 1, 4])
    for i in range(40):
        cal.observe(np.arange(3), np.full(3, float(i)))
    np.testing.assert_array_equal(cal.counts, [40, 40, 40])
    # the long lead kept errors 0, 4, ..., 36: its ring spans all 40, the short ones the last 10
    assert sorted(cal._ring[2]) == list(range(0, 40, 4))
    assert sorted(cal._ring[0]) == list(range(30, 40))
    no_decimation = LeadCalibrator(
        1, memory=10, min_count=5, lead_lengths=np.array([200.0]), per_lead=None
    )
    assert no_decimation.stride[0] == 1


def test_lead_calibrator_waits_one_lead_length_and_widens_small_samples():
    """Rule 2: a lead uses its own factor once it has seen h errors; until then the nearest
    shorter calibrated lead's. Rule 3: the quantile level is coverage (1 + d h / n)."""
    cal = LeadCalibrator(
        2, memory=500, min_count=10, lead_lengths=np.array([1.0, 100.0]), decorrelation=0.25
    )
    for _ in range(60):
        cal.observe(np.array([0, 1]), np.array([1.0, 9.0]))
    assert cal.ready.tolist() == [True, False]
    f = cal.factors()
    assert f[1] == f[0]  # not yet calibrated: borrows lead 0's factor, not its own 9 / z^2
    for _ in range(40):
        cal.observe(np.array([0, 1]), np.array([1.0, 9.0]))
    assert cal.ready.tolist() == [True, True]
    assert cal.factors()[1] == pytest.approx(9.0 / 1.959963984540054**2)
    # level: n = 100 errors seen at stride 2 -> 50 slots spanning 100, h = 100
    np.testing.assert_allclose(cal.levels(), [0.95 * (1 + 0.25 / 100), min(1.0, 0.95 * 1.25)])
    plain = LeadCalibrator(1, memory=500, decorrelation=0.0)
    assert plain.levels()[0] == 0.95
    with pytest.raises(ValueError, match="decorrelation"):
        LeadCalibrator(1, decorrelation=-1.0)
    with pytest.raises(ValueError, match="per_lead"):
        LeadCalibrator(1, per_lead=0.0)
    with pytest.raises(ValueError, match="lead_lengths"):
        LeadCalibrator(2, lead_lengths=np.array([1.0]))


def test_calibration_holds_at_leads_much_longer_than_one_step():
    """A lightly damped oscillator forecast by the last value: at 20 and 60 steps the errors of
    neighbouring origins overlap almost entirely (the case the lead-length rules are for) and
    the model's random-walk variance is badly off (sigma_SE 3.5 at 20 steps)."""
    from swell.forecast.naive import LastValue

    rng = np.random.default_rng(11)
    n, L, leads = 20000, 60, [0, 19, 59]
    e = rng.standard_normal(n)
    y = np.zeros(n)
    for t in range(2, n):
        y[t] = 1.96 * y[t - 1] - 0.97 * y[t - 2] + e[t]
    cal = Calibrated(LastValue(window=250), memory=500, max_steps=L, refresh_every=5)
    means, var_cal, var_raw, outcomes = [], [], [], []
    for t in range(n - L):
        cal.update(y[t])
        if cal.ready:
            m, v = cal.forecast(L)
            if t >= 8000:  # held out
                means.append(m[leads])
                var_cal.append(v[leads])
                var_raw.append(cal.inner.forecast(L)[1][leads])
                outcomes.append(y[t + 1 : t + 1 + L][leads])
    a, f = np.array(outcomes).T, np.array(means).T
    se_raw = M.standard_error(a, f, np.array(var_raw).T)
    se = M.standard_error(a, f, np.array(var_cal).T)
    cov = M.coverage(a, f, np.array(var_cal).T)
    assert se_raw[1] > 3
    assert np.all((se > 0.7) & (se < 1.5)), se
    assert np.all((cov > 0.90) & (cov < 0.98)), cov
    assert np.all(cal.calibrator.ready[:L])


def test_evaluation_reports_calibrated_figures_on_held_out_origins():
    y = _ar2(3000, seed=9)
    res = rolling_origin(
        {"a": y, "b": -0.5 * y + 0.1 * _ar2(3000, seed=1)},
        0.1,
        ["arma:4,0", "last"],
        [0.1, 0.3],
        cal_memory=300,
    )
    assert res.theil.shape == (2, 2, 2)
    assert res.n_origins > 1000
    assert np.all((res.cov_cal > 0.9) & (res.cov_cal < 0.98)), res.cov_cal
    assert np.all((res.se_cal > 0.7) & (res.se_cal < 1.5)), res.se_cal
    assert np.all(res.theil[0] < 1.0)


def test_evaluation_bad_input():
    y = _ar2(1000)
    with pytest.raises(ValueError, match="constant"):
        rolling_origin({"z": np.zeros(1000)}, 0.1, ["last"], [0.1])
    bad = y.copy()
    bad[17] = np.nan
    with pytest.raises(ValueError, match="index 17"):
        rolling_origin({"y": bad}, 0.1, ["last"], [0.1])
    with pytest.raises(ValueError, match="unknown model spec"):
        rolling_origin({"y": y}, 0.1, ["arima:2"], [0.1])
    with pytest.raises(ValueError, match="too short"):
        rolling_origin({"y": y[:300]}, 0.1, ["arma:40,0"], [5.0])


def test_analysis_acf_pacf_and_stationarity():
    rng = np.random.default_rng(3)
    n = 2000
    e = rng.standard_normal(n)
    y = np.zeros(n)
    for t in range(1, n):
        y[t] = 0.8 * y[t - 1] + e[t]
    rho = acf(y, 5)
    np.testing.assert_allclose(rho, 0.8 ** np.arange(1, 6), atol=0.05)
    tau = pacf(y, 5)
    assert tau[0] == pytest.approx(0.8, abs=0.03) and np.all(np.abs(tau[1:]) < 0.05)
    P = autocorrelation_matrix(y, 10)
    assert P.shape == (11, 11) and P[0, 0] == 1.0
    assert stationarity(y, 20).stationary
    walk = np.cumsum(e)
    assert not stationarity(walk, 20).stationary
    with pytest.raises(ValueError, match="constant"):
        acf(np.ones(100), 3)


def test_cli_evaluate_on_generated_motion(tmp_path):
    from typer.testing import CliRunner

    from swell.cli import app

    out = tmp_path / "ev"
    r = CliRunner().invoke(
        app,
        [
            "forecast",
            "evaluate",
            "--preset",
            "antarctic_auv",
            "--duration",
            "40",
            "--rate",
            "20",
            "--models",
            "arma:5,0 last",
            "--models",
            "arma:5,0+cal",
            "--leads",
            "0.1 0.5",
            "--dofs",
            "z,roll",
            "--out",
            str(out),
            "--cal-memory",
            "200",
        ],
    )
    assert r.exit_code == 0, r.output
    for name in (
        "theil.csv",
        "standard_error.csv",
        "coverage95.csv",
        "tables.md",
        "theil_heatmap.png",
        "fan_arma_5_0.png",
    ):
        assert (out / name).exists(), name
    with (out / "theil.csv").open() as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["model", "dof", "0.1", "0.5"]
    assert "### Calibration check" in (out / "tables.md").read_text()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["calibration_check"]["cal"]["cells"] == 3 * 2 * 2
    assert len(rows) == 1 + 3 * 2
    with (out / "standard_error.csv").open() as fh:
        models = {row[0] for row in list(csv.reader(fh))[1:]}
    assert "arma:5,0+cal" in models and "last+cal" in models
    bad = CliRunner().invoke(
        app, ["forecast", "evaluate", "--preset", "spir", "--models", "banana", "--out", str(out)]
    )
    assert bad.exit_code != 0 and "unknown model spec" in bad.output


@needs_data
def test_real_tank_roll_forecasts_beat_last_value(shared_data):
    from swell.forecast.evaluate import evaluate_trajectory
    from swell.motion import read

    tr = read(shared_data / "tank_platform_pose.csv", "tank-pose-csv")
    tr = tr.slice(tr.t[0] + 100, tr.t[0] + 250)
    res = evaluate_trajectory(tr, ["arma:10,0", "last"], [0.2, 1.0], dofs=["roll", "pitch"])
    assert np.all(res.theil[0, :, 0] < 0.9)
    assert np.all(np.isfinite(res.se_cal))
