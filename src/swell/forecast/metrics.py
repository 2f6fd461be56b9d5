"""Forecast accuracy metrics (thesis Section 2.4, Eqs. 2.1-2.5) and interval coverage.

Conventions: ``actual[..., i]`` is the outcome ``y(t+h)`` for origin i, ``forecast`` the
forecast ``y_hat(t+h|t)``, ``origin`` the value ``y(t|t)`` at the origin, ``var`` the forecast
variance ``sigma^2(t+h|t)``. Reductions are over the last axis (origins); leading axes (leads,
DOFs, models) are kept. The thesis writes ``y_hat(t+i|t+i)`` for the outcome (the state
estimate at t+i); with measured data that is the measurement.
"""

from __future__ import annotations

import math

import numpy as np

from swell.errors import InvalidArgumentError

__all__ = [
    "rmse",
    "aic",
    "bic",
    "theil_u",
    "standard_error",
    "nees",
    "coverage",
    "gaussian_log_likelihood",
    "Z95",
]

Z95 = 1.959963984540054  # two-sided 95% quantile of the standard normal


def _arr(*xs):
    out = [np.asarray(x, dtype=float) for x in xs]
    shape = np.broadcast_shapes(*(x.shape for x in out))
    if shape == () or shape[-1] == 0:
        raise InvalidArgumentError("metrics need at least one origin (non-empty last axis)")
    for x in out:
        if not np.isfinite(x).all():
            raise InvalidArgumentError("metrics got non-finite values (NaN or inf) in their input")
    return out


def rmse(actual: np.ndarray, forecast: np.ndarray) -> np.ndarray:
    """Root mean squared error over origins (Eq. 2.1)."""
    a, f = _arr(actual, forecast)
    return np.sqrt(np.mean((a - f) ** 2, axis=-1))


def gaussian_log_likelihood(residuals: np.ndarray, sigma2: float | None = None) -> float:
    """Maximised Gaussian log-likelihood of residuals (``sigma2`` defaults to its MLE)."""
    (r,) = _arr(residuals)
    r = r.ravel()
    n = r.size
    s2 = float(np.mean(r * r)) if sigma2 is None else float(sigma2)
    if s2 <= 0:
        raise InvalidArgumentError(
            "residual variance must be positive for a log-likelihood", name="residuals"
        )
    return -0.5 * n * (math.log(2 * math.pi * s2)) - 0.5 * float(r @ r) / s2


def aic(log_likelihood: float, k: int) -> float:
    """Akaike information criterion ``-2 ln L + 2k`` (Eq. 2.2)."""
    return -2.0 * float(log_likelihood) + 2.0 * k


def bic(log_likelihood: float, k: int, n: int) -> float:
    """Bayes information criterion as the thesis writes it, ``-2 ln L + 2 ln(n) k`` (Eq. 2.3).

    Note: Schwarz's BIC is usually written with ``ln(n) k``; the thesis's Eq. 2.3 doubles the
    penalty. swell follows the thesis; divide the penalty by two for the common form.
    """
    if n < 1:
        raise InvalidArgumentError(f"n must be >= 1, got {n!r}", name="n")
    return -2.0 * float(log_likelihood) + 2.0 * math.log(n) * k


def theil_u(actual: np.ndarray, forecast: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """Theil's inequality coefficient U (the square root of Eq. 2.4).

    ``U = sqrt( sum (y(t+h) - y_hat(t+h|t))^2 / sum (y(t+h) - y(t|t))^2 )``: 0 for a perfect
    forecast, 1 for the last-value predictor, above 1 worse than it. Where the signal did not
    change at all over the lead (zero denominator) U is NaN, or 0 if the forecast was exact.
    """
    a, f, o = _arr(actual, forecast, origin)
    num = np.sum((a - f) ** 2, axis=-1)
    den = np.sum((a - o) ** 2, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.sqrt(num / den)
    return np.where(den > 0, u, np.where(num == 0, 0.0, np.nan))


def nees(actual: np.ndarray, forecast: np.ndarray, var: np.ndarray) -> np.ndarray:
    """Mean normalised estimation error squared over origins (Eq. 2.5, sigma_SE^2)."""
    a, f, v = _arr(actual, forecast, var)
    if np.any(v <= 0):
        raise InvalidArgumentError(
            "forecast variances must be positive for the standard error", name="var"
        )
    return np.mean((a - f) ** 2 / v, axis=-1)


def standard_error(actual: np.ndarray, forecast: np.ndarray, var: np.ndarray) -> np.ndarray:
    """sigma_SE, the square root of Eq. 2.5: ~1 for honest uncertainty, > 1.96 overconfident."""
    return np.sqrt(nees(actual, forecast, var))


def coverage(
    actual: np.ndarray, forecast: np.ndarray, var: np.ndarray, z: float = Z95
) -> np.ndarray:
    """Fraction of outcomes inside ``forecast +/- z sigma`` (default the 95% interval)."""
    a, f, v = _arr(actual, forecast, var)
    if np.any(v < 0):
        raise InvalidArgumentError("forecast variances must be non-negative", name="var")
    return np.mean(np.abs(a - f) <= z * np.sqrt(v), axis=-1)
