"""Base-motion forecasting (thesis Chapter 3): ARMA + Kalman filter, Fourier series + EKF,
Gaussian-process regression, the last-value baseline, 6-DOF pose forecasting, online
uncertainty calibration, metrics (Eqs. 2.1-2.5) and rolling-origin evaluation.

Every scalar forecaster follows :class:`ScalarForecaster`: ``update(y)`` once per tick,
``forecast(steps) -> (mean, var)`` for leads 1..steps, ``ready``, ``reset()``; asked to forecast
before any sample it raises :class:`~swell.errors.NotReadyError`.

Submodules for the rest: :mod:`~swell.forecast.evaluate` (rolling-origin evaluation),
:mod:`~swell.forecast.metrics`, :mod:`~swell.forecast.analysis` (ACF/PACF, stationarity),
:mod:`~swell.forecast.calibration` (``LeadCalibrator``, the per-lead factors of ``Calibrated``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from swell.forecast.arma import ARMA, MultiARMA
from swell.forecast.base import ScalarForecaster
from swell.forecast.calibration import Calibrated
from swell.forecast.fourier import FourierEKF
from swell.forecast.naive import LastValue
from swell.forecast.pose import PoseForecast, PoseForecaster
from swell.forecast.specs import ModelSpec, make_forecaster, parse_spec

if TYPE_CHECKING:
    from swell.forecast.gp import GaussianProcess

__all__ = [
    "ARMA",
    "MultiARMA",
    "FourierEKF",
    "GaussianProcess",
    "LastValue",
    "Calibrated",
    "PoseForecaster",
    "PoseForecast",
    "ScalarForecaster",
    "ModelSpec",
    "make_forecaster",
    "parse_spec",
]


def __getattr__(name: str):
    # GaussianProcess imports scikit-learn; load it on first use to keep `import swell` light.
    if name == "GaussianProcess":
        from swell.forecast.gp import GaussianProcess

        return GaussianProcess
    raise AttributeError(f"module 'swell.forecast' has no attribute {name!r}")
