"""The pose forecaster forecasts what it did before its tick was fused into compiled kernels.

``tests/data/pose_forecast_reference.npz`` holds 250 ticks of ``PoseForecaster("arma:5,0",
window=100)`` forecasts (10 leads) recorded with the code before the fused kernels, by
``tests/data/make_pose_forecast_reference.py``, on motion whose yaw wraps through +/-pi. The same
poses are fed to a fresh forecaster here; every forecast must agree to 1e-12 relative, except
the variance of the warm-up's forecasts (ticks before ``WINDOW - 1``): the recording holds the
values of a bug since fixed (``MultiARMA`` kept an alias of its caller's buffer, so the warm-up's
random-walk variance sat at its floor, about 1e-8 of its value), and
``tests/test_forecast_arma.py`` checks the warm-up variance against its formula.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from swell.errors import InvalidArgumentError
from swell.forecast import _ar_kernels
from swell.forecast.pose import PoseForecaster

DATA = Path(__file__).resolve().parent / "data"
sys.path.insert(0, str(DATA))
from make_pose_forecast_reference import FIRST, STEPS, WINDOW  # noqa: E402

RTOL = 1e-12


@pytest.fixture(scope="module")
def recording():
    with np.load(DATA / "pose_forecast_reference.npz") as data:
        return {k: data[k] for k in data.files}


def _agree(got: np.ndarray, kept: np.ndarray, what: str) -> None:
    scale = np.maximum(np.abs(kept), 1e-300)
    worst = float(np.max(np.abs(got - kept) / scale))
    assert worst <= RTOL, f"{what}: largest relative difference {worst:.3g}"


def test_replayed_forecasts_agree_with_the_recording(recording):
    assert _ar_kernels.ENABLED  # the compiled path, as recorded (the numpy one differs at 1e-9)
    forecaster = PoseForecaster("arma:5,0", window=WINDOW)
    positions, quaternions = recording["input_positions"], recording["input_quaternions"]
    kept = []
    for i in range(len(positions)):
        forecaster.update(positions[i], quaternions[i])
        fc = forecaster.forecast(STEPS)
        if i >= FIRST:
            kept.append(fc)
    assert len(kept) == len(recording["positions"])
    for k, fc in enumerate(kept):
        # each forecast owns its arrays: later ticks must not have overwritten earlier ones
        _agree(fc.positions, recording["positions"][k], f"positions at tick {FIRST + k}")
        _agree(fc.rotations, recording["rotations"][k], f"rotations at tick {FIRST + k}")
        if FIRST + k >= WINDOW - 1:  # fitted: the warm-up's variance is the fixed bug's
            _agree(fc.variance, recording["variance"][k], f"variance at tick {FIRST + k}")
        else:
            assert np.all(fc.variance > recording["variance"][k])  # above the bug's floor
            assert np.all(np.diff(fc.variance, axis=0) > 0)  # a random walk's: growing


def test_a_bad_quaternion_after_the_warm_up_raises_and_changes_nothing(recording):
    positions, quaternions = recording["input_positions"], recording["input_quaternions"]
    clean = PoseForecaster("arma:5,0", window=WINDOW)
    faulty = PoseForecaster("arma:5,0", window=WINDOW)
    for i in range(200):
        if i == 150:
            with pytest.raises(InvalidArgumentError, match="norm"):
                faulty.update(positions[i], 0.1 * quaternions[i])
        clean.update(positions[i], quaternions[i])
        faulty.update(positions[i], quaternions[i])
    assert faulty.n_samples == clean.n_samples == 200
    a, b = clean.forecast(STEPS), faulty.forecast(STEPS)
    for what in ("positions", "rotations", "variance"):
        np.testing.assert_array_equal(getattr(a, what), getattr(b, what), err_msg=what)


def test_a_missing_position_after_the_warm_up_is_predicted(recording):
    positions, quaternions = recording["input_positions"], recording["input_quaternions"]
    f = PoseForecaster("arma:5,0", window=WINDOW, nan_policy="predict")
    for i in range(200):
        p = positions[i].copy()
        if i == 151:
            p[1] = np.nan
        f.update(p, quaternions[i])
    assert f._multi.n_missing == 1
    assert f.n_samples == 200
    fc = f.forecast(STEPS)
    assert np.isfinite(fc.positions).all() and np.isfinite(fc.variance).all()
    np.testing.assert_allclose(fc.positions[0], positions[199], atol=0.05)
