"""ARMA(p, q) forecasting on a moving window with Kalman correction (thesis Section 3.2).

Model (Eq. 3.4), with the thesis's sign convention::

    y_hat(t) = sum_i alpha_i y(t-i) - sum_j beta_j eps(t-j),   eps = y_hat - y

Writing the innovation as ``e = y - y_hat = -eps`` this is the usual
``y(t) = sum_i alpha_i y(t-i) + sum_j beta_j e(t-j) + e(t)``, so ``beta`` here equals the MA
coefficient ``theta`` of statsmodels' convention.

Fitting
    Least squares on the last ``window`` samples on every tick (Eq. 3.4), Hannan-Rissanen for
    q > 0, conditioning caps: see :mod:`swell.forecast.arma_fit`.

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

from swell.errors import InvalidArgumentError, NotReadyError
from swell.forecast import _ar_kernels
from swell.forecast.arma_compiled import CompiledTick, allocate_state
from swell.forecast.arma_fit import MovingWindowFit, check_order, long_ar_order, min_window
from swell.forecast.arma_horizon import CompanionHorizon
from swell.forecast.arma_hr import HannanRissanenFit
from swell.forecast.base import check_nan_policy, check_positive_int, check_steps, logger

__all__ = ["ARMA", "MultiARMA", "min_window"]


class MultiARMA(MovingWindowFit, HannanRissanenFit, CompanionHorizon, CompiledTick):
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

    Numerics (the ridge that caps the condition number of the fit at ``max_condition``): see
    :mod:`swell.forecast.arma_fit`.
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
        p, q = check_order(p, q)
        need = min_window(p, q)
        if isinstance(window, bool) or int(window) != window or window < need:
            raise InvalidArgumentError(
                f"window={window!r} is too short for ARMA({p},{q}): need at least {need} samples "
                f"(p + q = {p + q} unknowns plus enough rows for an over-determined fit)",
                name="window",
            )
        check_positive_int(channels, "channels")
        check_positive_int(refit_every, "refit_every")
        self.p, self.q = p, q
        self.window = int(window)
        self.channels = int(channels)
        self._kalman = bool(kalman)
        self.refit_every = int(refit_every)
        self.nan_policy = check_nan_policy(nan_policy)
        if not max_condition > 1:
            raise InvalidArgumentError(
                f"max_condition must be > 1, got {max_condition!r}", name="max_condition"
            )
        self.max_condition = float(max_condition)
        if sensor_var is not None:
            sv = np.broadcast_to(np.asarray(sensor_var, dtype=float), (self.channels,)).copy()
            if not np.all(np.isfinite(sv)) or np.any(sv < 0):
                raise InvalidArgumentError(
                    f"sensor_var must be finite and >= 0, got {sensor_var!r}", name="sensor_var"
                )
            self._sensor_var_fixed: np.ndarray | None = sv
        else:
            self._sensor_var_fixed = None
        self._m = long_ar_order(p, q)
        n = p + q
        self._n = n
        C = self.channels
        W = self.window
        self._Wr = W + 1  # ring period: the window plus the sample that just left it
        if not self._kalman:
            r_mode = _ar_kernels.R_ZERO
        elif self._sensor_var_fixed is not None:
            r_mode = _ar_kernels.R_FIXED
        else:
            r_mode = _ar_kernels.R_PROPORTIONAL
        # S, A, M, buf, sigma2, R, alpha, s2_floor: views of one buffer (arma_compiled)
        self._state, self._dims, views = allocate_state(C, p, q, self._Wr, W, r_mode)
        self._S, self._A, self._M, self._buf, self._sigma2, self._R = views[:6]
        self._alpha, self._s2_floor = views[6:]
        self._G = self._M[:, :p, :p]
        self._b = self._M[:, :p, p]
        # constant parts of the companion form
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
        # rows [y(t-p) .. y(t-1), y(t)]: regressors (ascending time) and target of Eq. 3.4
        self._lagz = sliding_window_view(self._buf, p + 1, axis=1)
        if q:  # Hannan-Rissanen stage 1: rows [y(t-m) .. y(t)] and their normal matrix
            self._lagm = sliding_window_view(self._buf, self._m + 1, axis=1)
            self._M1 = np.zeros((C, self._m + 1, self._m + 1))
        self._idx = np.zeros(2, dtype=np.intp)
        self._sgn = np.array([1.0, -1.0])[:, None]
        self._ones_n = np.ones(n)
        self._horizon_cache: dict[int, tuple] = {}
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget every sample and the fit."""
        C = self.channels
        self._buf[:] = 0.0
        self._count = 0
        self._since_refit = 0
        self._since_rebuild = 0
        self._alpha[:] = 0.0
        self._beta = np.zeros((C, self.q))
        self._sigma2[:] = 1.0
        self._M[:] = 0.0  # augmented normal matrix [[X'X, X'y], [y'X, y'y]]
        if self.q:
            self._M1[:] = 0.0
        self._s2_floor[:] = 0.0
        # Kalman state, stored as S = [P | x] so that one product propagates both
        self._S[:] = 0.0
        self._R[:] = 0.0
        self._last = np.zeros(C)
        self._sum_d2 = np.zeros(C)
        self._hr_resid: np.ndarray | None = None
        self._hr_ridge: tuple[np.ndarray, np.ndarray] | None = None
        self.n_missing = 0
        self.n_fallbacks = 0

    @property
    def kalman(self) -> bool:
        """Whether the Kalman correction of Appendix A is applied (set at construction)."""
        return self._kalman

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
        # a copy: z may be the caller's buffer, refilled before the next sample (an alias made
        # every increment zero, so the warm-up variance sat at its floor)
        np.copyto(self._last, z)
        self._buf[:, i] = z
        self._buf[:, i + Wr] = z
        self._count += 1

    def _missing(self, z: np.ndarray) -> np.ndarray:
        finite = np.isfinite(z)
        bad = np.flatnonzero(~finite).tolist()
        if self.nan_policy == "raise":
            raise InvalidArgumentError(
                f"ARMA.update: non-finite sample at tick {self._count} in channel(s) {bad}; "
                "pass nan_policy='predict' to treat it as a missing observation",
                name="y",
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
        if finite is None and self._compiled_mode():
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
        else:
            self._slide_hr()
        self._since_rebuild += 1
        self._since_refit += 1
        if self._since_refit >= self.refit_every:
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
            raise InvalidArgumentError(
                f"prime expects ({self.channels}, N) values, got {v.shape}", name="values"
            )
        if not np.isfinite(v).all():
            raise InvalidArgumentError("prime: history contains non-finite values", name="values")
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
    def forecast(self, steps: int) -> tuple[np.ndarray, np.ndarray]:
        """Mean and variance for leads 1..steps, each ``(channels, steps)`` (Eqs. 3.10-3.11)."""
        if steps.__class__ is not int or steps < 1:
            steps = check_steps(steps)
        if self._count < self.window:
            if self._count == 0:
                raise NotReadyError("ARMA.forecast called before any update()")
            d2 = self._sum_d2 / max(self._count - 1, 1)
            d2 = np.maximum(d2, 1e-12 * np.maximum(1.0, self._last**2))
            mean = np.repeat(self._last[:, None], steps, axis=1)
            var = d2[:, None] * np.arange(1, steps + 1, dtype=float)
            return mean, var
        mean, var = self._forecast_model(steps)
        if not math.isfinite(mean[:, -1] @ var[:, -1]):
            mean, var = self._recover(steps)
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
