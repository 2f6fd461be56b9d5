"""ARMA forecasts from the companion state for leads 1..L (Eqs. 3.10-3.11).

``y(t+h|t) = r_h x(t)`` and ``var(t+h|t) = r_h P(t) r_h^T + sigma2 sum_{j<h} psi_j^2`` with
``r_h = C A^h`` and ``psi_j = r_j b`` (see :mod:`swell.forecast.arma`); this module builds the
rows ``r_h`` and the weights ``psi_j`` for all leads at once, evaluates the mean and variance
(or calls the compiled recursion of ``swell.forecast._ar_kernels``), and recovers from a
forecast that overflows.
"""

from __future__ import annotations

import math

import numpy as np

from swell.forecast import _ar_kernels
from swell.forecast.arma_fit import solve_mat
from swell.forecast.base import logger

__all__ = ["CompanionHorizon"]

_SMALL_HORIZON = 32  # up to this many leads the horizon rows come from one triangular solve


class CompanionHorizon:
    """The model forecast of :class:`~swell.forecast.arma.MultiARMA` (a mixin: it reads the
    forecaster's coefficients ``_alpha``, companion matrix ``_A``, state ``_S = [P | x]`` and
    ``_sigma2``, and keeps ``_horizon_cache``)."""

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
            Rf = solve_mat(B, Mx)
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
        cheap = steps * n * n <= _ar_kernels.COMPILED_HORIZON_COST
        if _ar_kernels.ENABLED and self.q == 0 and cheap:
            return _ar_kernels.ar_forecast(self._S, self._A, self._sigma2, steps)
        Rf, psi, tri = self._horizon_rows(steps)
        Q = Rf @ self._S  # [r_h P | r_h x]
        mean = Q[:, :, n]
        var = ((Q[:, :, :n] * Rf) @ self._ones_n) + ((psi * psi) @ tri) * self._sigma2[:, None]
        np.maximum(var, 0.0, out=var)
        return mean, var
