"""Time-series analysis before choosing a model (thesis Section 3.2.2, Eqs. 3.5-3.9).

Autocovariance (3.5), the autocovariance and autocorrelation matrices (3.6, 3.7) and their
positive-definiteness as the thesis's stationarity check, the autocorrelation vector (3.8) and
the partial autocorrelations (3.9) - the latter two through statsmodels - plus an ADF/KPSS
summary (statsmodels) for a second opinion on stationarity.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from swell._extras import require
from swell.errors import InvalidArgumentError

__all__ = [
    "autocovariance",
    "autocovariance_matrix",
    "autocorrelation_matrix",
    "acf",
    "pacf",
    "is_positive_definite",
    "StationarityReport",
    "stationarity",
]


def _series(y: np.ndarray, nlags: int | None = None) -> np.ndarray:
    y = np.asarray(y, dtype=float)
    if y.ndim != 1:
        raise InvalidArgumentError(f"expected a 1-D series, got shape {y.shape}", name="y")
    if not np.isfinite(y).all():
        bad = int(np.flatnonzero(~np.isfinite(y))[0])
        raise InvalidArgumentError(
            f"series contains non-finite values (first at index {bad})", name="y"
        )
    if y.size < 3:
        raise InvalidArgumentError(f"series too short ({y.size} samples)", name="y")
    if np.ptp(y) == 0:
        raise InvalidArgumentError("series is constant: its autocorrelation is undefined", name="y")
    if nlags is not None and not 1 <= nlags < y.size:
        raise InvalidArgumentError(f"nlags must be in [1, {y.size - 1}], got {nlags}", name="nlags")
    return y


def autocovariance(y: np.ndarray, nlags: int) -> np.ndarray:
    """gamma_0..gamma_nlags with the thesis's ``(n-1)^-1`` normalisation (Eq. 3.5)."""
    y = _series(y, nlags)
    d = y - y.mean()
    n = y.size
    return np.array([d[i:] @ d[: n - i] for i in range(nlags + 1)]) / (n - 1)


def autocovariance_matrix(y: np.ndarray, nlags: int) -> np.ndarray:
    """Toeplitz matrix ``Sigma_gamma`` of Eq. 3.6, ``(nlags+1, nlags+1)``."""
    from scipy.linalg import toeplitz

    return toeplitz(autocovariance(y, nlags))


def autocorrelation_matrix(y: np.ndarray, nlags: int) -> np.ndarray:
    """``P = Sigma_gamma / sigma^2`` of Eq. 3.7."""
    S = autocovariance_matrix(y, nlags)
    return S / S[0, 0]


def acf(y: np.ndarray, nlags: int) -> np.ndarray:
    """Autocorrelation vector rho_1..rho_nlags (Eq. 3.8), via statsmodels."""
    require("statsmodels", extra="analysis", feature="swell.forecast.analysis.acf")
    from statsmodels.tsa.stattools import acf as sm_acf

    return sm_acf(_series(y, nlags), nlags=nlags, fft=True)[1:]


def pacf(y: np.ndarray, nlags: int) -> np.ndarray:
    """Partial autocorrelations tau_1..tau_nlags (Eq. 3.9, Yule-Walker), via statsmodels."""
    require("statsmodels", extra="analysis", feature="swell.forecast.analysis.pacf")
    from statsmodels.tsa.stattools import pacf as sm_pacf

    y = _series(y, nlags)
    if nlags >= y.size // 2:
        raise InvalidArgumentError(f"pacf needs nlags < n/2 = {y.size // 2}", name="nlags")
    return sm_pacf(y, nlags=nlags, method="yw")[1:]


def is_positive_definite(M: np.ndarray) -> bool:
    """True if the symmetric matrix ``M`` is (numerically) positive definite (Cholesky)."""
    try:
        np.linalg.cholesky(np.asarray(M, dtype=float))
    except np.linalg.LinAlgError:
        return False
    w = np.linalg.eigvalsh(M)
    return bool(w.min() > 1e-10 * max(w.max(), 1e-300))


@dataclass
class StationarityReport:
    """Stationarity evidence for one series."""

    nlags: int
    autocovariance_pd: bool  # Sigma_gamma positive definite (Eq. 3.6)
    autocorrelation_pd: bool  # P positive definite (Eq. 3.7)
    adf_stat: float
    adf_pvalue: float  # small: reject a unit root (evidence for stationarity)
    kpss_stat: float
    kpss_pvalue: float  # small: reject stationarity
    n_significant_pacf: int  # |tau_i| > 1.96 / sqrt(n)

    @property
    def stationary(self) -> bool:
        """The thesis's criterion (both matrices PD) and ADF and KPSS agreeing at 5%."""
        return (
            self.autocovariance_pd
            and self.autocorrelation_pd
            and self.adf_pvalue < 0.05
            and self.kpss_pvalue > 0.05
        )

    def summary(self) -> str:
        return (
            f"Sigma_gamma PD: {self.autocovariance_pd}, P PD: {self.autocorrelation_pd}, "
            f"ADF p={self.adf_pvalue:.3g}, KPSS p={self.kpss_pvalue:.3g}, "
            f"significant PACF lags: {self.n_significant_pacf}/{self.nlags} -> "
            f"{'stationary' if self.stationary else 'not shown stationary'}"
        )


def stationarity(y: np.ndarray, nlags: int = 50) -> StationarityReport:
    """Positive-definiteness check of Eqs. 3.6-3.7 plus ADF and KPSS tests (statsmodels)."""
    require("statsmodels", extra="analysis", feature="swell.forecast.analysis.stationarity")
    from statsmodels.tools.sm_exceptions import InterpolationWarning
    from statsmodels.tsa.stattools import adfuller, kpss

    y = _series(y, nlags)
    S = autocovariance_matrix(y, nlags)
    with warnings.catch_warnings():
        # statsmodels >= 0.15 warns that these will return result objects; we index tuples
        warnings.simplefilter("ignore", FutureWarning)
        warnings.simplefilter("ignore", InterpolationWarning)
        adf = adfuller(y, maxlag=min(nlags, y.size // 4), autolag="AIC")
        kp = kpss(y, regression="c", nlags="auto")
    tau = pacf(y, min(nlags, y.size // 2 - 1))
    return StationarityReport(
        nlags=nlags,
        autocovariance_pd=is_positive_definite(S),
        autocorrelation_pd=is_positive_definite(S / S[0, 0]),
        adf_stat=float(adf[0]),
        adf_pvalue=float(adf[1]),
        kpss_stat=float(kp[0]),
        kpss_pvalue=float(kp[1]),
        n_significant_pacf=int(np.sum(np.abs(tau) > 1.96 / np.sqrt(y.size))),
    )
