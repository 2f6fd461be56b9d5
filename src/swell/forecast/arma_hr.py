"""The Hannan-Rissanen fit of ARMA(p, q), q > 0, on a moving window, with sliding normal matrices.

Part of the fitting of :class:`swell.forecast.arma.MultiARMA` (see :mod:`swell.forecast.arma_fit`
for the method and the conditioning rules). Two stages on the window ``w`` of W samples:

1. long AR(m), ``m = max(2 (p + q), 10)``: least squares of ``y(t)`` on ``y(t-m) .. y(t-1)``,
   rows ``t = m .. W-1``, ridge ``r1`` on the normal matrix; its residuals ``e(t)`` estimate the
   innovations;
2. least squares of ``y(t)`` on ``y(t-p) .. y(t-1)`` and ``e(t-q) .. e(t-1)``, rows
   ``t = m+q .. W-1``, ridge ``r2``.

Rebuilding the stage-1 normal matrix from the window costs O(W m^2) (for ARMA(40,1) on 250
samples, m = 82: most of the refit's time). As the window slides by one sample, one row enters
and one leaves, so the augmented matrix ``M1 = Z1^T Z1`` (rows ``[y(t-m) .. y(t)]``) is updated by
adding the newest row's outer product and removing the oldest's, O(m^2) a tick; so is the
stage-2 block of the y regressors, ``M = Z2^T Z2`` (rows ``[y(t-p) .. y(t)]``). Stage 2's
regressors also hold the stage-1 residuals, which change at every refit: their blocks
``E^T [Y E]`` and ``E^T y`` are recomputed, O(W p q). Both matrices are rebuilt from the window
whenever the condition caps are recomputed (every ``window`` ticks, and when a forecast
overflows), so round-off cannot accumulate; the caps and their cadence are the same as without
the sliding update, and the coefficients agree with a from-scratch fit to round-off
(``hr_sliding = False`` runs that one, for the tests).
"""

from __future__ import annotations

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from swell.forecast.arma_fit import _cap_ridge, _lstsq, _solve_spd

__all__ = ["HannanRissanenFit"]


class HannanRissanenFit:
    """The q > 0 fit of :class:`~swell.forecast.arma.MultiARMA` (a mixin: it reads the ring
    buffer ``_buf`` and its views ``_lagm`` (width m + 1) and ``_lagz`` (width p + 1), keeps
    ``_M1`` and ``_M`` and sets the coefficients like
    :class:`~swell.forecast.arma_fit.MovingWindowFit`)."""

    #: slide the normal matrices by one row a tick; False: build them from the window at every
    #: refit (the reference the tests compare with)
    hr_sliding = True

    def _rebuild_hr(self) -> None:
        """``M1`` and ``M`` from the current window."""
        W, p, q, m = self.window, self.p, self.q, self._m
        s = self._window_start()
        Z1 = np.ascontiguousarray(self._lagm[:, s : s + W - m, :])  # rows t = m .. W-1
        self._M1[:] = Z1.transpose(0, 2, 1) @ Z1
        Z2 = np.ascontiguousarray(self._lagz[:, s + m + q - p : s + W - p, :])  # t = m+q .. W-1
        self._M[:] = Z2.transpose(0, 2, 1) @ Z2

    def _slide_hr(self) -> None:
        """After a sample is pushed: the newest rows into ``M1`` and ``M``, the oldest out."""
        W, p, q, m = self.window, self.p, self.q, self._m
        s = self._count % self._Wr  # the previous window's start (the ring is stored twice)
        for M, lag, new, old in (
            (self._M1, self._lagm, s + W - m, s),
            (self._M, self._lagz, s + W - p, s + m + q - p),
        ):
            Z = lag[:, [new, old], :]  # (C, 2, k): newest row, the row that left
            M += (Z * self._sgn).transpose(0, 2, 1) @ Z

    def _fit_hannan_rissanen(self) -> None:
        W, p, q, m = self.window, self.p, self.q, self._m
        s = self._window_start()
        w = self._buf[:, s : s + W]
        refresh = self._hr_ridge is None or self._since_rebuild >= W
        if refresh or not self.hr_sliding:
            e1 = self._stage1_from_window(w, refresh)
        else:
            e1 = self._stage1_sliding(w)
        # stage 2: rows t = m+q..W-1; regressors y(t-p..t-1) and e(t-q..t-1), ascending time
        t0 = m + q
        rows = W - t0
        X = np.empty((self.channels, rows, p + q))
        X[:, :, :p] = self._lagz[:, s + t0 - p : s + t0 - p + rows, :p]  # y(t-p) .. y(t-1)
        for j in range(q):  # e(t-q+j)
            X[:, :, p + j] = e1[:, j : j + rows]
        yv = w[:, t0:]
        if refresh:  # condition caps, recomputed every `window` ticks like the q = 0 ridge
            G2 = X.transpose(0, 2, 1) @ X
            self._hr_ridge = (self._hr_ridge[0], _cap_ridge(G2, self.max_condition))
            self._since_rebuild = 0
            self._rebuild_hr()
        if self.hr_sliding and not refresh:
            c, r = self._stage2_sliding(X, yv)
        else:
            c, r, _ = _lstsq(X, yv, self._hr_ridge[1])
        yy = np.einsum("cn,cn->c", yv, yv)
        self._alpha[:] = c[:, :p][:, ::-1]
        self._beta = c[:, p:][:, ::-1].copy()
        self._sigma2[:] = np.maximum(np.einsum("cn,cn->c", r, r) / rows, 1e-14 * yy / rows + 1e-300)
        self._A[:, 0, :p] = self._alpha
        self._A[:, 0, p:] = self._beta
        self._hr_resid = r

    def _stage1_from_window(self, w: np.ndarray, refresh: bool) -> np.ndarray:
        """Stage 1 from the window's regressors; on a refresh, first the cap ``r1`` from the
        unridged normal matrix. Returns the residuals for t = m..W-1."""
        W, m = self.window, self._m
        lag_m = sliding_window_view(w, m, axis=1)[:, : W - m, :]  # rows t = m..W-1
        if refresh:
            _, _, G1 = _lstsq(lag_m, w[:, m:])
            r1 = _cap_ridge(G1, self.max_condition)
            self._hr_ridge = (r1, None)
        _, e1, _ = _lstsq(lag_m, w[:, m:], self._hr_ridge[0])
        return e1

    def _stage1_sliding(self, w: np.ndarray) -> np.ndarray:
        """Stage 1 from ``M1``: solve ``(G1 + r1 I) c1 = b1``, then the residuals
        ``e(t) = y(t) - sum_k c1_k y(t-m+k)`` for t = m..W-1 by correlation with the window."""
        W, m = self.window, self._m
        M1 = self._M1
        G1 = M1[:, :m, :m] + self._hr_ridge[0][:, None, None] * np.eye(m)
        c1 = _solve_spd(G1, np.ascontiguousarray(M1[:, :m, m]))
        e1 = np.empty((self.channels, W - m))
        for ch in range(self.channels):
            e1[ch] = w[ch, m:] - np.correlate(w[ch, : W - 1], c1[ch], mode="valid")
        return e1

    def _stage2_sliding(self, X: np.ndarray, yv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Stage 2 with the y-y block from ``M`` and the blocks of the residual regressors E
        (``E^T [Y E]``, ``E^T y``) computed. Returns the coefficients and the residuals."""
        p = self.p
        k = X.shape[2]
        Et = np.ascontiguousarray(X[:, :, p:].transpose(0, 2, 1))  # (C, q, rows)
        Ge = Et @ X  # (C, q, p+q): [E^T Y, E^T E]
        G2 = np.empty((self.channels, k, k))
        G2[:, :p, :p] = self._M[:, :p, :p]
        G2[:, p:, :] = Ge
        G2[:, :p, p:] = Ge[:, :, :p].transpose(0, 2, 1)
        G2[:, np.arange(k), np.arange(k)] += self._hr_ridge[1][:, None]
        b2 = np.concatenate([self._M[:, :p, p], (Et @ yv[..., None])[..., 0]], axis=1)
        c = _solve_spd(G2, b2)
        return c, yv - (X @ c[..., None])[..., 0]
