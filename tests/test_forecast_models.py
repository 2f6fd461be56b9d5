"""Fourier EKF, Gaussian process, last value, specs and pose forecasting."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from swell.errors import InvalidArgumentError
from swell.forecast import (
    FourierEKF,
    GaussianProcess,
    LastValue,
    PoseForecaster,
    make_forecaster,
    parse_spec,
)
from swell.spatial import rpy_to_rotation


def test_fourier_ekf_tracks_a_slowly_changing_frequency():
    dt = 0.02
    n = 4000  # 80 s
    t = np.arange(n) * dt
    f = 0.7 + 0.25 * t / t[-1]  # 0.70 -> 0.95 Hz
    phase = 2 * np.pi * np.cumsum(f) * dt
    rng = np.random.default_rng(0)
    y = np.sin(phase) + 0.3 * np.sin(2 * phase + 0.5) + 0.02 * rng.standard_normal(n)
    m = FourierEKF(2, window=400, dt=dt, q_omega=5e-4)
    omegas = []
    for k, v in enumerate(y):
        m.update(v)
        if m.ready and k % 200 == 0:
            omegas.append((k, m.omega))
    k_end, w_end = omegas[-1]
    true_end = 2 * np.pi * f[k_end]
    assert abs(w_end - true_end) / true_end < 0.03
    # the initial (BLU) frequency was far from the final one: it really tracked
    assert abs(omegas[0][1] - true_end) / true_end > 0.1
    mean, var = m.forecast(50)
    assert mean.shape == var.shape == (50,)
    assert np.all(var > 0)


def test_fourier_forecast_variance_grows_and_is_finite():
    dt = 0.02
    t = np.arange(1000) * dt
    y = 1.0 + np.sin(2 * np.pi * t / 1.2)
    m = FourierEKF(3, window=400, dt=dt)
    for v in y:
        m.update(v)
    mean, var = m.forecast(250)
    tt = t[-1] + dt * np.arange(1, 251)
    assert np.max(np.abs(mean - (1.0 + np.sin(2 * np.pi * tt / 1.2)))) < 0.05
    assert var[-1] > var[0] > 0


def test_fourier_rejects_constant_window_and_bad_args():
    m = FourierEKF(2, window=20, dt=0.1)
    with pytest.raises(ValueError, match="constant"):
        for _ in range(20):
            m.update(3.0)
    with pytest.raises(ValueError, match="harmonics"):
        FourierEKF(0)
    with pytest.raises(ValueError, match="too short"):
        FourierEKF(10, window=30)


def test_gp_recovers_the_period_of_a_periodic_signal():
    dt = 0.05
    T = 1.3
    n = 300
    rng = np.random.default_rng(2)
    t = np.arange(n) * dt
    y = np.sin(2 * np.pi * t / T) + 0.4 * np.cos(4 * np.pi * t / T) + 0.05 * rng.standard_normal(n)
    gp = GaussianProcess("prq", window=60, dt=dt, fit_window=160, restarts=0, max_iter=40)
    for v in y[:240]:
        gp.update(v)
    assert gp.ready
    assert gp.period == pytest.approx(T, rel=0.05)
    mean, var = gp.forecast(20)
    truth = y[240:260]
    assert (
        np.sqrt(
            np.mean(
                (
                    mean
                    - np.sin(2 * np.pi * t[240:260] / T)
                    - 0.4 * np.cos(4 * np.pi * t[240:260] / T)
                )
                ** 2
            )
        )
        < 0.2
    )
    assert np.all(var > 0) and truth.shape == mean.shape


def test_gp_matern_forecast_is_a_linear_map_and_never_nan():
    dt = 0.02
    y = np.sin(np.arange(400) * dt * 5.0)
    gp = GaussianProcess(
        "matern", window=50, dt=dt, fit_window=150, restarts=0, nan_policy="predict"
    )
    for v in y[:200]:
        gp.update(v)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gp.update(float("nan"))
    mean, var = gp.forecast(10)
    assert np.all(np.isfinite(mean)) and np.all(var > 0)
    with pytest.raises(InvalidArgumentError, match="unknown GP kernel"):
        GaussianProcess("rbf")


def test_last_value():
    m = LastValue()
    for v in (0.0, 1.0, 0.0, 1.0):
        m.update(v)
    mean, var = m.forecast(3)
    np.testing.assert_array_equal(mean, 1.0)
    np.testing.assert_allclose(var / var[0], [1, 2, 3])


def test_specs_and_unknown_specs():
    assert parse_spec("arma:40,1").args == (40, 1)
    assert parse_spec("ARMA: 5").args == (5, 0)
    assert parse_spec("fourier:10").label == "Fourier (m=10)"
    assert parse_spec("gp:prq+cal").calibrated
    for bad in ("arima:1,1", "arma:x", "arma:1,2,3", "fourier:", "gp:rbf", "last:3", "arma:0"):
        with pytest.raises(ValueError, match="unknown model spec"):
            parse_spec(bad)
    with pytest.raises(ValueError, match="dt"):
        make_forecaster("fourier:5")
    f = make_forecaster("arma:5,0+cal", window=100)
    assert type(f).__name__ == "Calibrated"


def _pose_stream(n, dt=0.02, yaw0=3.0, yaw_rate=0.3):
    from scipy.spatial.transform import Rotation

    t = np.arange(n) * dt
    pos = np.stack(
        [
            0.1 * np.sin(2 * np.pi * t / 1.2),
            0.05 * np.cos(2 * np.pi * t / 2.0),
            0.2 * np.sin(2 * np.pi * t / 1.5),
        ],
        axis=1,
    )
    rpy = np.stack(
        [
            0.1 * np.sin(2 * np.pi * t / 1.3),
            0.05 * np.sin(2 * np.pi * t / 1.7),
            yaw0 + yaw_rate * t,
        ],
        axis=1,
    )
    q = Rotation.from_matrix(rpy_to_rotation(rpy)).as_quat()
    return t, pos, rpy, q


@pytest.mark.parametrize("orientation", ["euler", "rotvec"])
def test_pose_forecaster_tracks_a_pose_through_the_yaw_wrap(orientation):
    t, pos, rpy, q = _pose_stream(700)
    pf = PoseForecaster("arma:5,0", orientation=orientation, window=100)
    for k in range(600):
        pf.update(pos[k], q[k])
    assert pf.ready
    fc = pf.forecast(10)
    assert fc.positions.shape == (10, 3)
    assert fc.rotations.shape == (10, 3, 3)
    assert fc.variance.shape == (10, 6)
    assert np.all(np.isfinite(fc.variance)) and np.all(fc.variance > 0)
    Rt = rpy_to_rotation(rpy[600:610])
    # rotation error of the forecast, and orthonormality of the result
    for R, Rtrue in zip(fc.rotations, Rt, strict=True):
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-9)
        ang = math.acos(np.clip((np.trace(R.T @ Rtrue) - 1) / 2, -1, 1))
        assert ang < 0.01
    np.testing.assert_allclose(fc.positions, pos[600:610], atol=2e-3)
    poses = fc.poses()
    assert len(poses) == 10
    np.testing.assert_allclose(poses[3].rotation, fc.rotations[3])
    if orientation == "rotvec":
        assert pf.n_reanchors >= 1  # yaw moved ~3.6 rad, past the re-anchor angle


def test_pose_forecaster_with_scalar_factory_and_bad_input():
    t, pos, rpy, q = _pose_stream(300)
    pf = PoseForecaster(lambda: LastValue(), orientation="euler")
    for k in range(300):
        pf.update(pos[k], q[k])
    fc = pf.forecast(5)
    np.testing.assert_allclose(fc.positions, np.repeat(pos[299][None], 5, axis=0))
    with pytest.raises(InvalidArgumentError, match="non-finite quaternion"):
        pf.update(pos[0], [np.nan, 0, 0, 1])
    with pytest.raises(ValueError, match="norm"):
        pf.update(pos[0], [0, 0, 0, 0])
    with pytest.raises(ValueError, match="orientation"):
        PoseForecaster("arma:5,0", orientation="quat")


def test_pose_forecaster_euler_angles_are_spatial_quaternion_to_rpy():
    """The per-tick scalar quaternion -> roll, pitch, yaw of PoseForecaster is the closed form of
    swell.spatial.quaternion_to_rpy (before unwrapping)."""
    from scipy.spatial.transform import Rotation

    from swell.spatial import quaternion_to_rpy

    q = Rotation.random(50, random_state=2).as_quat()
    pf = PoseForecaster("last", orientation="euler")
    angles = np.array([pf._orientation_dofs(tuple(qi)) for qi in q])  # pf._n == 0: no unwrap
    np.testing.assert_allclose(angles, quaternion_to_rpy(q), atol=1e-9)
