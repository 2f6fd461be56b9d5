"""ARMA(p, q) forecasting on a moving window with Kalman correction (thesis Section 3.2).

Model (Eq. 3.4), with the thesis's sign convention::

    y_hat(t) = sum_i alpha_i y(t-i) - sum_j beta_j eps(t-j),   eps = y_hat - y

Writing the innovation as ``e = y - y_hat = -eps`` this is the usual
``y(t) = sum_i alpha_i y(t-i) + sum_j beta_j e(t-j) + e(t)``, so ``beta`` here equals the MA
coefficient ``theta`` of statsmodels' convention.

Fitting
    On every tick the coefficients are re-estimated by least squares on the last ``window``
    samples (Eq. 3.4). For q = 0 the normal equations ``X^T X alpha = X^T y`` are kept up to date
    by rank-2 updates as the window slides (one row in, one row out) and rebuilt from scratch
    every ``window`` ticks so round-off cannot accumulate; with ``kalman=False`` the coefficients
    and point forecasts equal ``statsmodels`` ``AutoReg(window_values, lags=p, trend="n")``.
    For q > 0 the MA terms come from the two-stage Hannan-Rissanen method: a long AR(m) fit gives
    residual estimates, then y is regressed on p lags of itself and q lags of those residuals.
    The innovation variance is ``sigma2 = RSS / n_rows`` (the AutoReg / maximum-likelihood
    convention).

State space and forecasts
    The thesis stacks the forecast trajectory ``[y(t|t) ... y(t+L|t)]`` into the state of
    Eq. 3.10 and propagates its covariance with Eq. 3.11. swell keeps the equivalent *companion*
    state ``x(t) = [y(t) ... y(t-p+1), e(t) ... e(t-q+1)]`` (dimension p + q instead of L + 1),
    so a Kalman step costs O((p+q)^2) whatever the horizon. The horizon is produced on demand:
    with ``r_h = C A^h`` (C the observation row of Eq. 3.12),
    ``y(t+h|t) = r_h x(t)`` and
    ``var(t+h|t) = r_h P(t) r_h^T + sigma2 * sum_{j<h} psi_j^2``, ``psi_j = r_j b``,
    which is exactly the mean and the diagonal of the Eq. 3.10-3.11 recursion.

Kalman correction (Eq. 3.12, Appendix A eqs. 1-6)
    On each new sample ``z`` the state is predicted (``x <- A x``, ``P <- A P A^T + sigma2 b b^T``)
    and corrected with gain ``K = P C^T (C P C^T + R)^-1``; this corrects the current state and,
    through the cross-covariances, every forecast. ``R`` is the sensor noise variance
    (``sensor_var``; by default ``0.1 * sigma2``). ``kalman=False`` is the same filter with
    ``R = 0``: the state is then exactly the last p samples and the last q innovations, and the
    forecast variance reduces to the classical ``sigma2 * sum psi_j^2``.

Missing samples follow ``nan_policy`` (see :mod:`swell.forecast.base`): under ``"predict"`` the
filter skips the correction (its variance grows) and the one-step prediction enters the window.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from swell.forecast import _ar_kernels
from swell.forecast.base import check_nan_policy, check_steps, logger

__all__ = ["ARMA", "MultiARMA", "min_window"]


def _check_order(p: int, q: int) -> tuple[int, int]:
    for name, v, lo in (("p", p, 1), ("q", q, 0)):
        if isinstance(v, bool) or int(v) != v or v < lo:
            raise ValueError(f"ARMA order {name} must be an integer >= {lo}, got {v!r}")
    return int(p), int(q)


def _long_ar_order(p: int, q: int) -> int:
    return 0 if q == 0 else max(2 * (p + q), 10)


def min_window(p: int, q: int = 0) -> int:
    """Smallest moving window that leaves an over-determined least-squares fit for ARMA(p, q).

    For q = 0: ``2p + 1`` (at least p + 1 regression rows for p unknowns). For q > 0 the
    Hannan-Rissanen long AR of order ``m = max(2(p+q), 10)`` must also be over-determined:
    ``max(2m + 1, m + q + p + q + 1)``.
    """
    p, q = _check_order(p, q)
    if q == 0:
        return 2 * p + 1
    m = _long_ar_order(p, q)
    return max(2 * m + 1, m + q + p + q + 1)


try:  # the LAPACK gufuncs behind np.linalg.solve, without its per-call Python overhead
    from numpy.linalg import _umath_linalg as _ul

    _ul.solve1(np.eye(2)[None], np.ones((1, 2)))
    _ul.solve(np.eye(2)[None], np.ones((1, 2, 2)))
    _solve_vec = _ul.solve1
    _solve_mat = _ul.solve
except Exception:  # pragma: no cover - numpy internals moved

    def _solve_vec(G: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.linalg.solve(G, b[..., None])[..., 0]

    def _solve_mat(G: np.ndarray, B: np.ndarray) -> np.ndarray:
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


_RIDGE = 1e-14  # relative ridge kept on the AR normal matrix (see MultiARMA._rebuild_normal)
_SMALL_HORIZON = 32  # up to this many leads the horizon rows come from one triangular solve


class MultiARMA:
    """ARMA(p, q) forecaster for ``channels`` independent signals, vectorized across channels.

    Every channel has its own coefficients, fitted on its own moving window; all channels are
    fitted and filtered with batched numpy operations, so six DOFs cost little more than one.
    ``update`` takes a ``(channels,)`` sample and ``forecast`` returns ``(channels, steps)``
    arrays. See the module docstring for the method (Eqs. 3.4, 3.10-3.12, Appendix A).

    Parameters
    ----------
    p, q:
        AR and MA orders (Eq. 3.4).
    window:
        Moving window length l; at least :func:`min_window` ``(p, q)``.
    channels:
        Number of independent signals.
    kalman:
        Apply the Kalman correction of Appendix A (``True``) or trust samples exactly (``False``).
    sensor_var:
        Sensor noise variance R for the Kalman filter, scalar or per channel; ``None`` uses
        ``0.1 * sigma2`` of each channel's current fit. Ignored when ``kalman=False``.
    refit_every:
        Refit the coefficients every this many ticks (1 = every tick, as in the thesis).
    nan_policy:
        ``"raise"`` or ``"predict"``; see :mod:`swell.forecast.base`.
    max_condition:
        Largest condition number allowed for the q = 0 normal matrix; see Numerics.

    If a fit is so explosive that its forecast overflows even after the condition caps are
    rebuilt, that tick's forecast falls back to the last value with a random-walk variance; the
    fallback is logged on ``swell.forecast`` and counted in ``n_fallbacks``. A forecast is never
    NaN or inf.

    Before ``window`` samples have arrived the forecaster is not ``ready`` and ``forecast``
    returns the last value with a random-walk variance ``h * d2`` (``d2`` the mean squared
    increment so far): finite, growing with the lead, never NaN.

    Numerics: smooth, noise-free signals sampled fast make a high-order AR fit rank deficient
    (condition numbers of 1e17 for AR(40) on 250 samples of generated sea motion at 50 Hz); the
    plain least-squares solution (AutoReg's too) then has roots far outside the unit circle and
    its forecasts explode within a second. At every rebuild of the normal matrix (every
    ``window`` ticks, and whenever a forecast is not finite) swell computes its eigenvalues and
    adds the ridge ``max(lambda_max / max_condition - lambda_min, 0)`` plus ``1e-14 * trace/p``,
    which caps the condition number at ``max_condition`` and leaves well-posed windows
    untouched: below that condition number the coefficients agree with AutoReg to round-off.
    The ridge is kept between rebuilds.
    """

    def __init__(
        self,
        p: int,
        q: int = 0,
        window: int = 250,
        channels: int = 1,
        kalman: bool = True,
        sensor_var: float | np.ndarray | None = None,
        refit_every: int = 1,
        nan_policy: str = "raise",
        max_condition: float = 1e10,
    ) -> None:
        p, q = _check_order(p, q)
        need = min_window(p, q)
        if isinstance(window, bool) or int(window) != window or window < need:
            raise ValueError(
                f"window={window!r} is too short for ARMA({p},{q}): need at least {need} samples "
                f"(p + q = {p + q} unknowns plus enough rows for an over-determined fit)"
            )
        if int(channels) != channels or channels < 1:
            raise ValueError(f"channels must be a positive integer, got {channels!r}")
        if int(refit_every) != refit_every or refit_every < 1:
            raise ValueError(f"refit_every must be a positive integer, got {refit_every!r}")
        self.p, self.q = p, q
        self.window = int(window)
        self.channels = int(channels)
        self.kalman = bool(kalman)
        self.refit_every = int(refit_every)
        self.nan_policy = check_nan_policy(nan_policy)
        if not max_condition > 1:
            raise ValueError(f"max_condition must be > 1, got {max_condition!r}")
        self.max_condition = float(max_condition)
        if sensor_var is not None:
            sv = np.broadcast_to(np.asarray(sensor_var, dtype=float), (self.channels,)).copy()
            if not np.all(np.isfinite(sv)) or np.any(sv < 0):
                raise ValueError(f"sensor_var must be finite and >= 0, got {sensor_var!r}")
            self._sensor_var_fixed: np.ndarray | None = sv
        else:
            self._sensor_var_fixed = None
        self._m = _long_ar_order(p, q)
        n = p + q
        self._n = n
        C = self.channels
        W = self.window
        self._Wr = W + 1  # ring period: the window plus the sample that just left it
        # constant parts of the companion form
        self._A = np.zeros((C, n, n))
        for i in range(1, p):
            self._A[:, i, i - 1] = 1.0
        for j in range(1, q):
            self._A[:, p + j, p + j - 1] = 1.0
        self._At = self._A.transpose(0, 2, 1)
        b = np.zeros(n)
        b[0] = 1.0
        if q:
            b[p] = 1.0
        self._bbT = np.outer(b, b)
        self._buf = np.zeros((C, 2 * self._Wr))
        # rows [y(t-p) .. y(t-1), y(t)]: regressors (ascending time) and target of Eq. 3.4
        self._lagz = sliding_window_view(self._buf, p + 1, axis=1)
        self._idx = np.zeros(2, dtype=np.intp)
        self._sgn = np.array([1.0, -1.0])[:, None]
        self._ones_n = np.ones(n)
        self._horizon_cache: dict[int, tuple] = {}
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget every sample and the fit."""
        C, n, p = self.channels, self._n, self.p
        self._buf[:] = 0.0
        self._count = 0
        self._since_refit = 0
        self._since_rebuild = 0
        self._alpha = np.zeros((C, p))
        self._beta = np.zeros((C, self.q))
        self._sigma2 = np.ones(C)
        self._M = np.zeros((C, p + 1, p + 1))  # augmented normal matrix [[X'X, X'y], [y'X, y'y]]
        self._G = self._M[:, :p, :p]
        self._b = self._M[:, :p, p]
        self._s2_floor = np.zeros(C)
        # Kalman state, stored as S = [P | x] so that one product propagates both
        self._S = np.zeros((C, n, n + 1))
        self._R = np.zeros(C)
        self._last = np.zeros(C)
        self._sum_d2 = np.zeros(C)
        self._hr_resid: np.ndarray | None = None
        self._hr_ridge: tuple[np.ndarray, np.ndarray] | None = None
        self.n_missing = 0
        self.n_fallbacks = 0

    @property
    def ready(self) -> bool:
        """True once ``window`` samples have arrived and the first fit exists."""
        return self._count >= self.window

    @property
    def n_samples(self) -> int:
        return self._count

    @property
    def coefficients(self) -> np.ndarray:
        """AR coefficients alpha_1..alpha_p in lag order, shape ``(channels, p)`` (Eq. 3.4)."""
        return self._alpha.copy()

    @property
    def ma_coefficients(self) -> np.ndarray:
        """MA coefficients beta_1..beta_q in lag order, shape ``(channels, q)`` (Eq. 3.4)."""
        return self._beta.copy()

    @property
    def sigma2(self) -> np.ndarray:
        """Innovation variance of the current fit per channel (RSS / rows)."""
        return self._sigma2.copy()

    @property
    def state(self) -> np.ndarray:
        """Companion state ``[y(t) .. y(t-p+1), e(t) .. e(t-q+1)]``, ``(channels, p+q)``."""
        return self._S[:, :, self._n].copy()

    @property
    def state_covariance(self) -> np.ndarray:
        """Covariance P of the companion state, ``(channels, p+q, p+q)``."""
        return self._S[:, :, : self._n].copy()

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
        self._s2_floor = 1e-14 * yy / (W - p) + 1e-300
        self._since_rebuild = 0

    def _fit_ar(self) -> None:
        p = self.p
        crev = _solve_vec(self._G, self._b)  # coefficients for ascending-time regressors
        if not math.isfinite(crev.sum()):
            crev = _solve_spd(np.ascontiguousarray(self._G), np.ascontiguousarray(self._b))
        rss = self._M[:, p, p] - (self._b[:, None, :] @ crev[:, :, None])[:, 0, 0]
        self._sigma2 = np.maximum(rss * (1.0 / (self.window - p)), self._s2_floor)
        self._alpha = crev[:, ::-1]
        self._A[:, 0, :p] = self._alpha

    def _fit_hannan_rissanen(self) -> None:
        W, p, q, m = self.window, self.p, self.q, self._m
        s = self._window_start()
        w = self._buf[:, s : s + W]
        # stage 1: long AR(m)
        lag_m = sliding_window_view(w, m, axis=1)[:, : W - m, :]  # rows t = m..W-1
        refresh = self._hr_ridge is None or self._since_rebuild >= W
        _, e1, G1 = _lstsq(
            lag_m, w[:, m:], None if refresh else self._hr_ridge[0]
        )  # residual estimates for t = m..W-1
        # stage 2: rows t = m+q..W-1; regressors y(t-p..t-1) and e(t-q..t-1), ascending time
        t0 = m + q
        rows = W - t0
        Xy = sliding_window_view(w, p, axis=1)[:, t0 - p : t0 - p + rows, :]
        Xe = sliding_window_view(e1, q, axis=1)[:, :rows, :]
        X = np.concatenate([Xy, Xe], axis=2)
        yv = w[:, t0:]
        if refresh:  # condition caps, recomputed every `window` ticks like the q = 0 ridge
            r1 = _cap_ridge(G1, self.max_condition)
            _, e1, _ = _lstsq(lag_m, w[:, m:], r1)
            Xy = sliding_window_view(w, p, axis=1)[:, t0 - p : t0 - p + rows, :]
            Xe = sliding_window_view(e1, q, axis=1)[:, :rows, :]
            X = np.concatenate([Xy, Xe], axis=2)
            G2 = X.transpose(0, 2, 1) @ X
            self._hr_ridge = (r1, _cap_ridge(G2, self.max_condition))
            self._since_rebuild = 0
        c, r, _ = _lstsq(X, yv, self._hr_ridge[1])
        yy = np.einsum("cn,cn->c", yv, yv)
        self._alpha = c[:, :p][:, ::-1].copy()
        self._beta = c[:, p:][:, ::-1].copy()
        self._sigma2 = np.maximum(np.einsum("cn,cn->c", r, r) / rows, 1e-14 * yy / rows + 1e-300)
        self._A[:, 0, :p] = self._alpha
        self._A[:, 0, p:] = self._beta
        self._hr_resid = r

    def _refit(self) -> None:
        if self.q == 0:
            if self._since_rebuild >= self.window:
                self._rebuild_normal()
            self._fit_ar()
        else:
            self._fit_hannan_rissanen()
        self._since_refit = 0
        if not self.kalman:
            self._R = np.zeros(self.channels)
        elif self._sensor_var_fixed is not None:
            self._R = self._sensor_var_fixed
        else:
            self._R = 0.1 * self._sigma2

    def _first_fit(self) -> None:
        """Fit on the first full window and set the state from it."""
        self._since_rebuild = self.window  # forces a rebuild of the normal matrix
        self._refit()
        W, p, q, n = self.window, self.p, self.q, self._n
        s = self._window_start()
        w = self._buf[:, s : s + W]
        S = np.zeros_like(self._S)
        S[:, :p, n] = w[:, W - p :][:, ::-1]
        idx = np.arange(p)
        S[:, idx, idx] = self._R[:, None]
        if q:
            S[:, p:, n] = self._hr_resid[:, -q:][:, ::-1]
            idx = np.arange(p, p + q)
            S[:, idx, idx] = self._sigma2[:, None]
        self._S[:] = S

    # ------------------------------------------------------------------ update
    def _push(self, z: np.ndarray) -> None:
        Wr = self._Wr
        i = self._count % Wr
        if self._count < self.window:  # increments are only needed for the warm-up forecast
            if self._count:
                d = z - self._last
                self._sum_d2 += d * d
        self._last = z
        self._buf[:, i] = z
        self._buf[:, i + Wr] = z
        self._count += 1

    def _missing(self, z: np.ndarray) -> np.ndarray:
        finite = np.isfinite(z)
        bad = np.flatnonzero(~finite).tolist()
        if self.nan_policy == "raise":
            raise ValueError(
                f"ARMA.update: non-finite sample at tick {self._count} in channel(s) {bad}; "
                "pass nan_policy='predict' to treat it as a missing observation"
            )
        logger.warning(
            "ARMA: non-finite sample at tick %d channel(s) %s treated as missing", self._count, bad
        )
        self.n_missing += 1
        return finite

    def update(self, y: np.ndarray) -> None:
        """Feed one sample per channel, shape ``(channels,)``."""
        z = np.asarray(y, dtype=float)
        if z.shape != (self.channels,):
            z = z.reshape(self.channels)
        finite = None
        if not math.isfinite(z.sum()):
            finite = self._missing(z)
        if self._count < self.window:  # warm-up: fill the window
            if finite is not None:
                z = np.where(finite, z, self._last)
            self._push(z)
            if self._count == self.window:
                self._first_fit()
            return
        if (
            _ar_kernels.AVAILABLE
            and self.q == 0
            and finite is None
            and self.refit_every == 1
            and self._since_rebuild + 1 < self.window
        ):
            self._update_compiled(z)
            return
        n = self._n
        S = self._S
        # Kalman predict (App. A eqs. 1-2 plus the innovation noise of Eq. 3.11)
        T = self._A @ S  # [A P | A x]
        np.matmul(T[:, :, :n], self._At, out=S[:, :, :n])
        S[:, :, n] = T[:, :, n]
        if self.q:
            S[:, :, :n] += self._sigma2[:, None, None] * self._bbT
        else:
            S[:, 0, 0] += self._sigma2
        # correction with observation row C = [1 0 ... 0] (Eq. 3.12; App. A eqs. 4-6)
        K = S[:, :, 0] / (S[:, 0, 0] + self._R)[:, None]
        if finite is not None:
            K[~finite] = 0.0
            z = np.where(finite, z, S[:, 0, n])
        row = S[:, 0, :].copy()
        row[:, n] -= z
        S -= K[:, :, None] * row[:, None, :]
        # slide the window: one row in, one row out of the normal equations (Eq. 3.4)
        self._push(z)
        if self.q == 0:
            s = self._count % self._Wr  # start of the row that just left
            idx = self._idx
            idx[0] = s + self.window - self.p
            idx[1] = s
            Z = self._lagz[:, idx, :]  # (C, 2, p+1): new row, old row
            self._M += (Z * self._sgn).transpose(0, 2, 1) @ Z
        self._since_rebuild += 1
        self._since_refit += 1
        if self._since_refit >= self.refit_every:
            self._refit()

    def _update_compiled(self, z: np.ndarray) -> None:
        """The same tick as the numpy code of ``update`` for q = 0, in one compiled call
        (``swell.forecast._ar_kernels``)."""
        if not self._alpha.flags.c_contiguous:
            self._alpha = np.ascontiguousarray(self._alpha)
        if not self.kalman:
            mode = _ar_kernels.R_ZERO
            if self._R is self._sensor_var_fixed:
                self._R = np.zeros(self.channels)
        elif self._sensor_var_fixed is not None:
            mode = _ar_kernels.R_FIXED
        else:
            mode = _ar_kernels.R_PROPORTIONAL
            if self._R is self._sigma2:
                self._R = self._R.copy()
        ok = _ar_kernels.ar_update(
            self._S,
            self._A,
            self._M,
            self._buf,
            z,
            self._sigma2,
            self._R,
            self._alpha,
            self._s2_floor,
            self._count,
            self._Wr,
            self.window,
            mode,
        )
        self._last = z.copy()
        self._count += 1
        self._since_rebuild += 1
        self._since_refit = 0
        if not ok:  # the compiled Cholesky refit failed: the numpy refit has the fallbacks
            self._refit()

    def prime(self, values: np.ndarray) -> None:
        """Reset and load a history ``(channels, N)`` in one go (last ``window`` samples kept).

        Equivalent to a fresh forecaster that has seen only those samples (with the Kalman state
        initialised as at its first fit); used to re-express a history without replaying
        ``update`` sample by sample.
        """
        v = np.asarray(values, dtype=float)
        if v.ndim == 1:
            v = v[None, :]
        if v.shape[0] != self.channels:
            raise ValueError(f"prime expects ({self.channels}, N) values, got {v.shape}")
        if not np.isfinite(v).all():
            raise ValueError("prime: history contains non-finite values")
        self.reset()
        v = v[:, -self.window :]
        N = v.shape[1]
        if N > 1:
            d = np.diff(v, axis=1)
            self._sum_d2 = (d * d).sum(axis=1)
        if N:
            self._last = v[:, -1].copy()
        self._buf[:, :N] = v
        self._buf[:, self._Wr : self._Wr + N] = v
        self._count = N
        if N == self.window:
            self._first_fit()

    # ------------------------------------------------------------------ forecast
    def _horizon_plan(self, steps: int) -> tuple:
        plan = self._horizon_cache.get(steps)
        if plan is not None:
            return plan
        C, n, p = self.channels, self._n, self.p
        if self.q == 0 and steps <= _SMALL_HORIZON:
            # (I - Lambda) Rf = M: r_h = sum_i alpha_i r_{h-i}, r_{-k} = e_k (Eq. 3.10 rows)
            rr, cc, ia, mr, mc, ma = [], [], [], [], [], []
            for h in range(1, steps + 1):
                for i in range(1, p + 1):
                    if h - i >= 1:
                        rr.append(h - 1)
                        cc.append(h - i - 1)
                        ia.append(i - 1)
                    else:
                        mr.append(h - 1)
                        mc.append(i - h)
                        ma.append(i - 1)
            B = np.broadcast_to(np.eye(steps), (C, steps, steps)).copy()
            Mx = np.zeros((C, steps, n))
            tri = np.triu(np.ones((steps, steps)))
            plan = ("solve", B, Mx, *(np.array(a, dtype=np.intp) for a in (rr, cc, ia)))
            plan = (*plan, *(np.array(a, dtype=np.intp) for a in (mr, mc, ma)), tri)
        else:
            plan = ("double", np.zeros((C, steps + 1, n)), np.triu(np.ones((steps, steps))))
        self._horizon_cache[steps] = plan
        return plan

    def _horizon_rows(self, steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rows ``r_h = C A^h`` for h = 1..steps ``(channels, steps, p+q)``, the psi weights
        ``psi_0..psi_{steps-1}`` ``(channels, steps)`` and the cumulative-sum matrix.

        Short AR horizons solve the banded triangular system of the AR recursion in one batched
        call; long ones double (``[r_{k+1} .. r_{2k}] = [r_1 .. r_k] A^k``), O(log L) products.
        """
        plan = self._horizon_plan(steps)
        if plan[0] == "solve":
            _, B, Mx, rr, cc, ia, mr, mc, ma, tri = plan
            a = self._alpha
            B[:, rr, cc] = -a[:, ia]
            Mx[:, mr, mc] = a[:, ma]
            Rf = _solve_mat(B, Mx)
            psi = np.empty((self.channels, steps))
            psi[:, 0] = 1.0
            psi[:, 1:] = Rf[:, :-1, 0]
            return Rf, psi, tri
        _, Rm, tri = plan
        A = self._A
        Rm[:, 0, :] = 0.0
        Rm[:, 0, 0] = 1.0
        Rm[:, 1, :] = A[:, 0, :]
        k, Ak = 1, A
        while k < steps:
            m = min(k, steps - k)
            np.matmul(Rm[:, 1 : 1 + m, :], Ak, out=Rm[:, 1 + k : 1 + k + m, :])
            k += m
            if k < steps:  # here m == k_old, so A^k_new = (A^k_old)^2
                Ak = Ak @ Ak
        psi = Rm[:, :steps, 0]
        if self.q:
            psi = psi + Rm[:, :steps, self.p]
        return Rm[:, 1:, :], psi, tri

    def forecast(self, steps: int) -> tuple[np.ndarray, np.ndarray]:
        """Mean and variance for leads 1..steps, each ``(channels, steps)`` (Eqs. 3.10-3.11)."""
        if steps.__class__ is not int or steps < 1:
            steps = check_steps(steps)
        if self._count < self.window:
            if self._count == 0:
                raise RuntimeError("ARMA.forecast called before any update()")
            d2 = self._sum_d2 / max(self._count - 1, 1)
            d2 = np.maximum(d2, 1e-12 * np.maximum(1.0, self._last**2))
            mean = np.repeat(self._last[:, None], steps, axis=1)
            var = d2[:, None] * np.arange(1, steps + 1, dtype=float)
            return mean, var
        mean, var = self._forecast_model(steps)
        if not math.isfinite(mean[:, -1] @ var[:, -1]):
            mean, var = self._recover(steps)
        return mean, var

    def _recover(self, steps: int) -> tuple[np.ndarray, np.ndarray]:
        """A forecast overflowed: rebuild the condition caps and refit; if the fit is still
        explosive, fall back (logged, counted in ``n_fallbacks``) to the last-value forecast with
        the random-walk variance of the window's increments for this tick."""
        self._since_rebuild = self.window
        self._refit()
        mean, var = self._forecast_model(steps)
        if math.isfinite(mean[:, -1] @ var[:, -1]):
            return mean, var
        self.n_fallbacks += 1
        logger.warning(
            "ARMA(%d,%d): explosive fit at tick %d (forecast overflows); returning the last-value "
            "forecast for this tick",
            self.p,
            self.q,
            self._count,
        )
        w = self.window_values()
        d2 = np.maximum(np.mean(np.diff(w, axis=1) ** 2, axis=1), 1e-300)
        mean = np.repeat(w[:, -1:], steps, axis=1)
        var = d2[:, None] * np.arange(1, steps + 1, dtype=float)
        return mean, var

    def _forecast_model(self, steps: int) -> tuple[np.ndarray, np.ndarray]:
        n = self._n
        # the compiled recursion costs O(steps n^2); long horizons of high orders double instead
        if _ar_kernels.AVAILABLE and self.q == 0 and steps * n * n <= 5_000:
            return _ar_kernels.ar_forecast(self._S, self._A, self._sigma2, steps)
        Rf, psi, tri = self._horizon_rows(steps)
        Q = Rf @ self._S  # [r_h P | r_h x]
        mean = Q[:, :, n]
        var = ((Q[:, :, :n] * Rf) @ self._ones_n) + ((psi * psi) @ tri) * self._sigma2[:, None]
        np.maximum(var, 0.0, out=var)
        return mean, var


class ARMA(MultiARMA):
    """Scalar ARMA(p, q) forecaster: ``update(y: float)``, ``forecast(steps) -> (mean, var)``.

    See :class:`MultiARMA` and the module docstring for the method (Eqs. 3.4, 3.10-3.12,
    Appendix A). ``coefficients`` are alpha_1..alpha_p in lag order, shape ``(p,)``.
    """

    def __init__(
        self,
        p: int,
        q: int = 0,
        window: int = 250,
        kalman: bool = True,
        sensor_var: float | None = None,
        refit_every: int = 1,
        nan_policy: str = "raise",
        max_condition: float = 1e10,
    ) -> None:
        super().__init__(
            p,
            q,
            window=window,
            channels=1,
            kalman=kalman,
            sensor_var=sensor_var,
            refit_every=refit_every,
            nan_policy=nan_policy,
            max_condition=max_condition,
        )
        self._z1 = np.empty(1)

    def __repr__(self) -> str:
        return f"ARMA({self.p},{self.q}, window={self.window}, kalman={self.kalman})"

    def update(self, y: float) -> None:  # type: ignore[override]
        """Feed the newest sample."""
        self._z1[0] = y
        super().update(self._z1)

    def forecast(self, steps: int) -> tuple[np.ndarray, np.ndarray]:
        """Mean and variance for leads 1..steps, each shape ``(steps,)``."""
        mean, var = super().forecast(steps)
        return mean[0], var[0]

    def _update_compiled(self, z: np.ndarray) -> None:
        """The same tick as the numpy code of ``update`` for q = 0, in one compiled call
        (``swell.forecast._ar_kernels``)."""
        if not self._alpha.flags.c_contiguous:
            self._alpha = np.ascontiguousarray(self._alpha)
        if not self.kalman:
            mode = _ar_kernels.R_ZERO
            if self._R is self._sensor_var_fixed:
                self._R = np.zeros(self.channels)
        elif self._sensor_var_fixed is not None:
            mode = _ar_kernels.R_FIXED
        else:
            mode = _ar_kernels.R_PROPORTIONAL
            if self._R is self._sigma2:
                self._R = self._R.copy()
        ok = _ar_kernels.ar_update(
            self._S,
            self._A,
            self._M,
            self._buf,
            z,
            self._sigma2,
            self._R,
            self._alpha,
            self._s2_floor,
            self._count,
            self._Wr,
            self.window,
            mode,
        )
        self._last = z.copy()
        self._count += 1
        self._since_rebuild += 1
        self._since_refit = 0
        if not ok:  # the compiled Cholesky refit failed: the numpy refit has the fallbacks
            self._refit()

    def prime(self, values: np.ndarray) -> None:
        super().prime(np.asarray(values, dtype=float).reshape(1, -1))

    @property
    def coefficients(self) -> np.ndarray:
        """AR coefficients alpha_1..alpha_p in lag order, shape ``(p,)`` (Eq. 3.4)."""
        return self._alpha[0].copy()

    @property
    def ma_coefficients(self) -> np.ndarray:
        """MA coefficients beta_1..beta_q in lag order, shape ``(q,)`` (Eq. 3.4)."""
        return self._beta[0].copy()

    @property
    def sigma2(self) -> float:  # type: ignore[override]
        """Innovation variance of the current fit."""
        return float(self._sigma2[0])

    def window_values(self) -> np.ndarray:
        return super().window_values()[0]
