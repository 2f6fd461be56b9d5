"""Least-squares fitting of ARMA(p, q) on a moving window (thesis Eq. 3.4).

The fitting half of :class:`swell.forecast.arma.MultiARMA`; the state space, the Kalman filter
and the forecasts are in :mod:`swell.forecast.arma` (model and sign conventions there).

Fitting
    On every tick the coefficients are re-estimated by least squares on the last ``window``
    samples (Eq. 3.4). For q = 0 the normal equations ``X^T X alpha = X^T y`` are kept up to date
    by rank-2 updates as the window slides (one row in, one row out) and rebuilt from scratch
    every ``window`` ticks so round-off cannot accumulate; with ``kalman=False`` the coefficients
    and point forecasts equal ``statsmodels`` ``AutoReg(window_values, lags=p, trend="n")``.
    For q > 0 the MA terms come from the two-stage Hannan-Rissanen method: a long AR(m) fit gives
    residual estimates, then y is regressed on p lags of itself and q lags of those residuals
    (:mod:`swell.forecast.arma_hr`, whose normal matrices slide with the window like the q = 0
    one and are rebuilt with the caps below). The innovation variance is
    ``sigma2 = RSS / n_rows`` (the AutoReg / maximum-likelihood convention).

Numerics
    Smooth, noise-free signals sampled fast make a high-order AR fit rank deficient (condition
    numbers of 1e17 for AR(40) on 250 samples of generated sea motion at 50 Hz); the plain
    least-squares solution (AutoReg's too) then has roots far outside the unit circle and its
    forecasts explode within a second. At every rebuild of the normal matrix (every ``window``
    ticks, and whenever a forecast is not finite) swell computes its eigenvalues and adds the
    ridge ``max(lambda_max / max_condition - lambda_min, 0)`` plus ``1e-14 * trace/p``, which
    caps the condition number at ``max_condition`` and leaves well-posed windows untouched:
    below that condition number the coefficients agree with AutoReg to round-off. The ridge is
    kept between rebuilds.
"""

from __future__ import annotations

import math

import numpy as np

from swell.errors import InvalidArgumentError

__all__ = ["MovingWindowFit", "check_order", "long_ar_order", "min_window", "solve_mat"]


def check_order(p: int, q: int) -> tuple[int, int]:
    """Validate ARMA orders: p >= 1 and q >= 0, integers."""
    for name, v, lo in (("p", p, 1), ("q", q, 0)):
        if isinstance(v, bool) or int(v) != v or v < lo:
            raise InvalidArgumentError(
                f"ARMA order {name} must be an integer >= {lo}, got {v!r}", name=name
            )
    return int(p), int(q)


def long_ar_order(p: int, q: int) -> int:
    return 0 if q == 0 else max(2 * (p + q), 10)


def min_window(p: int, q: int = 0) -> int:
    """Smallest moving window that leaves an over-determined least-squares fit for ARMA(p, q).

    For q = 0: ``2p + 1`` (at least p + 1 regression rows for p unknowns). For q > 0 the
    Hannan-Rissanen long AR of order ``m = max(2(p+q), 10)`` must also be over-determined:
    ``max(2m + 1, m + q + p + q + 1)``.
    """
    p, q = check_order(p, q)
    if q == 0:
        return 2 * p + 1
    m = long_ar_order(p, q)
    return max(2 * m + 1, m + q + p + q + 1)


try:  # the LAPACK gufuncs behind np.linalg.solve, without its per-call Python overhead
    from numpy.linalg import _umath_linalg as _ul

    _ul.solve1(np.eye(2)[None], np.ones((1, 2)))
    _ul.solve(np.eye(2)[None], np.ones((1, 2, 2)))
    _solve_vec = _ul.solve1
    solve_mat = _ul.solve
except Exception:  # pragma: no cover - numpy internals moved

    def _solve_vec(G: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.linalg.solve(G, b[..., None])[..., 0]

    def solve_mat(G: np.ndarray, B: np.ndarray) -> np.ndarray:
        return np.linalg.solve(G, B)


def _solve_spd(G: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Batched solve ``G c = b``; a window whose matrix is singular falls back to a ridge.

    The ridge is ``1e-10 * trace / k`` (plus 1e-300): a constant window then forecasts the
    constant and an all-zero window forecasts zero.
    """
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        c = _solve_vec(G, b)
        if math.isfinite(c.sum()):
            return c
        k = G.shape[-1]
        ridge = 1e-10 * np.trace(G, axis1=-2, axis2=-1) / k + 1e-300
        c = _solve_vec(G + ridge[:, None, None] * np.eye(k), b)
    c[~np.isfinite(c).all(axis=1)] = 0.0
    return c


def _cap_ridge(G: np.ndarray, max_condition: float) -> np.ndarray:
    """Ridge per matrix that caps the condition number of ``G`` at ``max_condition``."""
    ev = np.linalg.eigvalsh(G)
    return np.maximum(ev[:, -1] / max_condition - ev[:, 0], 0.0) + 1e-300


def _lstsq(
    X: np.ndarray, y: np.ndarray, ridge: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Batched least squares ``X c ~ y`` via the normal equations (plus an optional ridge per
    channel). Returns (coef, residuals, normal matrix)."""
    X = np.ascontiguousarray(X)  # matmul on strided views falls back to a slow loop
    Xt = X.transpose(0, 2, 1)
    G = Xt @ X
    b = (Xt @ y[..., None])[..., 0]
    Gr = G if ridge is None else G + ridge[:, None, None] * np.eye(G.shape[-1])
    c = _solve_spd(Gr, b)
    resid = y - (X @ c[..., None])[..., 0]
    return c, resid, G


_RIDGE = 1e-14  # relative ridge kept on the AR normal matrix (see MovingWindowFit._rebuild_normal)


class MovingWindowFit:
    """The fitting steps of :class:`~swell.forecast.arma.MultiARMA` (a mixin: it works on the
    forecaster's ring buffer ``_buf``, normal matrix ``_M`` and companion matrix ``_A``, and sets
    ``_alpha``, ``_beta``, ``_sigma2`` and the sensor variance ``_R``; all but ``_beta`` are
    views of one state buffer, :mod:`swell.forecast.arma_compiled`, written in place)."""

    def _window_start(self) -> int:
        return self._count % self._Wr + 1

    def window_values(self) -> np.ndarray:
        """The samples in the current window, oldest first, shape ``(channels, <= window)``."""
        W = self.window
        if self._count >= W:
            s = self._window_start()
            return self._buf[:, s : s + W].copy()
        return self._buf[:, : self._count].copy()

    # ------------------------------------------------------------------ fitting
    def _rebuild_normal(self) -> None:
        """Rebuild the augmented normal matrix from the window (round-off cannot accumulate)."""
        W, p = self.window, self.p
        s = self._window_start()
        Z = np.ascontiguousarray(self._lagz[:, s : s + W - p, :])  # (C, W-p, p+1)
        self._M[:] = Z.transpose(0, 2, 1) @ Z
        yy = self._M[:, p, p]
        diag = np.einsum("cii->ci", self._G)
        ev = np.linalg.eigvalsh(self._G)  # ascending, per channel
        ridge = _RIDGE * diag.sum(axis=1) / p + 1e-300
        ridge += np.maximum(ev[:, -1] / self.max_condition - ev[:, 0], 0.0)
        self._ridge = ridge
        diag += ridge[:, None]
        self._s2_floor[:] = 1e-14 * yy / (W - p) + 1e-300
        self._since_rebuild = 0

    def _fit_ar(self) -> None:
        p = self.p
        crev = _solve_vec(self._G, self._b)  # coefficients for ascending-time regressors
        if not math.isfinite(crev.sum()):
            crev = _solve_spd(np.ascontiguousarray(self._G), np.ascontiguousarray(self._b))
        rss = self._M[:, p, p] - (self._b[:, None, :] @ crev[:, :, None])[:, 0, 0]
        np.maximum(rss * (1.0 / (self.window - p)), self._s2_floor, out=self._sigma2)
        self._alpha[:] = crev[:, ::-1]
        self._A[:, 0, :p] = self._alpha

    def _refit(self) -> None:
        if self.q == 0:
            if self._since_rebuild >= self.window:
                self._rebuild_normal()
            self._fit_ar()
        else:
            self._fit_hannan_rissanen()
        self._since_refit = 0
        if not self.kalman:
            self._R[:] = 0.0
        elif self._sensor_var_fixed is not None:
            self._R[:] = self._sensor_var_fixed
        else:
            np.multiply(0.1, self._sigma2, out=self._R)
