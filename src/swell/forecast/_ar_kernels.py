"""Compiled (numba) kernels for the steady-state tick of ``MultiARMA`` with q = 0.

Same arithmetic as the numpy code in ``swell.forecast.arma``, one call per tick instead of
about thirty small numpy calls: the control loop forecasts the base every tick and the numpy
overhead alone was over half of a PEEC controller step. ``MultiARMA`` uses these only on its
common path (AR model, finite sample, no rebuild of the normal matrix due this tick); every other
case runs the numpy code. The tests check the two paths agree (``tests/test_forecast_compiled.py``
switches :data:`ENABLED` off to run the numpy code on the same samples).

Kernels work in place on the arrays ``MultiARMA`` keeps:
``S`` (C, n, n+1) = [P | x], ``A`` (C, n, n) companion matrix, ``M`` (C, p+1, p+1) augmented
normal matrix (ridge included), ``buf`` (C, 2 Wr) ring buffer of samples.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: ``MultiARMA`` takes the compiled path where it applies. Always on in use; the tests switch it
#: off to compare with the numpy code.
ENABLED = True

R_ZERO, R_FIXED, R_PROPORTIONAL = 0, 1, 2


@njit(cache=True, nogil=True)
def ar_update(  # noqa: PLR0913
    S: np.ndarray,
    A: np.ndarray,
    M: np.ndarray,
    buf: np.ndarray,
    z: np.ndarray,
    sigma2: np.ndarray,
    R: np.ndarray,
    alpha: np.ndarray,
    s2_floor: np.ndarray,
    count: int,
    Wr: int,
    window: int,
    r_mode: int,
) -> bool:
    """One tick: Kalman predict and correct (App. A), push z, slide the normal equations by one
    row (Eq. 3.4), refit alpha and sigma2. Returns False if the refit was not finite (the caller
    then refits with the numpy fallback)."""
    C = S.shape[0]
    n = S.shape[1]
    p = n
    tmp = np.empty((n, n + 1))
    ok = True
    i = count % Wr
    s = (count + 1) % Wr  # after the push: start of the row that just left
    new0 = s + window - p
    for c in range(C):
        # predict x <- A x, P <- A P A^T + sigma2 e0 e0^T, with A the companion matrix
        _companion_step(S[c], A[c, 0], n, tmp)
        S[c, 0, 0] += sigma2[c]
        # correct with C = [1 0 .. 0]
        denom = S[c, 0, 0] + R[c]
        zc = z[c]
        row0 = np.empty(n + 1)
        for k in range(n + 1):
            row0[k] = S[c, 0, k]
        row0[n] -= zc
        for r in range(n):
            gain = S[c, r, 0] / denom
            for k in range(n + 1):
                S[c, r, k] -= gain * row0[k]
        # push the sample into the ring buffer (twice, so windows are contiguous)
        buf[c, i] = zc
        buf[c, i + Wr] = zc
        # normal equations: add the new row [y(t-p) .. y(t)], remove the row that left
        for a in range(p + 1):
            za_new = buf[c, new0 + a]
            za_old = buf[c, s + a]
            for b in range(p + 1):
                M[c, a, b] += za_new * buf[c, new0 + b] - za_old * buf[c, s + b]
        # refit: G crev = b (G = M[:p, :p] with its ridge), by Cholesky
        G = M[c, :p, :p].copy()
        rhs = M[c, :p, p].copy()
        L = np.zeros((p, p))
        for r in range(p):
            for k in range(r + 1):
                acc = G[r, k]
                for j in range(k):
                    acc -= L[r, j] * L[k, j]
                if r == k:
                    if acc <= 0.0:
                        ok = False
                        acc = 1e-300
                    L[r, r] = np.sqrt(acc)
                else:
                    L[r, k] = acc / L[k, k]
        y = np.empty(p)
        for r in range(p):
            acc = rhs[r]
            for j in range(r):
                acc -= L[r, j] * y[j]
            y[r] = acc / L[r, r]
        crev = np.empty(p)
        for r in range(p - 1, -1, -1):
            acc = y[r]
            for j in range(r + 1, p):
                acc -= L[j, r] * crev[j]
            crev[r] = acc / L[r, r]
        rss = M[c, p, p]
        for r in range(p):
            rss -= rhs[r] * crev[r]
            if not np.isfinite(crev[r]):
                ok = False
        s2 = rss / (window - p)
        sigma2[c] = s2 if s2 > s2_floor[c] else s2_floor[c]
        for r in range(p):
            alpha[c, r] = crev[p - 1 - r]
            A[c, 0, r] = crev[p - 1 - r]
        if r_mode == R_ZERO:
            R[c] = 0.0
        elif r_mode == R_PROPORTIONAL:
            R[c] = 0.1 * sigma2[c]
    return ok


@njit(cache=True, nogil=True)
def _companion_step(SP: np.ndarray, alpha: np.ndarray, n: int, tmp: np.ndarray) -> None:
    """In place on SP = [P | x] (n, n+1): x <- A x and P <- A P A^T for the companion matrix A
    (first row alpha, ones below the diagonal). With u = P alpha: (A P A^T)[0, 0] = alpha . u,
    its first row and column are u shifted by one, the rest is P shifted down and right."""
    for r in range(n):
        acc = 0.0
        for j in range(n):
            acc += SP[r, j] * alpha[j]
        tmp[r, 0] = acc  # u = P alpha
    x0 = 0.0
    for j in range(n):
        x0 += alpha[j] * SP[j, n]
    top = 0.0
    for j in range(n):
        top += alpha[j] * tmp[j, 0]
    for r in range(n - 1, 0, -1):
        SP[r, n] = SP[r - 1, n]
        for k in range(n - 1, 0, -1):
            SP[r, k] = SP[r - 1, k - 1]
    for k in range(1, n):
        SP[0, k] = tmp[k - 1, 0]
        SP[k, 0] = tmp[k - 1, 0]
    SP[0, 0] = top
    SP[0, n] = x0


@njit(cache=True, nogil=True)
def ar_forecast(
    S: np.ndarray, A: np.ndarray, sigma2: np.ndarray, steps: int
) -> tuple[np.ndarray, np.ndarray]:
    """Mean and variance (C, steps) for leads 1..steps: x <- A x, P <- A P A^T + sigma2 e0 e0^T,
    reading x[0] and P[0, 0] (Eqs. 3.10-3.11 in companion form)."""
    C = S.shape[0]
    n = S.shape[1]
    mean = np.empty((C, steps))
    var = np.empty((C, steps))
    SP = np.empty((n, n + 1))
    tmp = np.empty((n, n + 1))
    for c in range(C):
        SP[:, :] = S[c]
        for h in range(steps):
            _companion_step(SP, A[c, 0], n, tmp)
            SP[0, 0] += sigma2[c]
            mean[c, h] = SP[0, n]
            var[c, h] = SP[0, 0] if SP[0, 0] > 0.0 else 0.0
    return mean, var


@njit(cache=True, nogil=True)
def euler_rotations(rpy: np.ndarray) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) for each row of ``rpy`` (steps, 3): (steps, 3, 3).
    The forecast orientations of ``PoseForecaster`` in Euler mode: a compiled
    :func:`swell.spatial.rpy_to_rotation` (equal to it to round-off; the tests check)."""
    n = rpy.shape[0]
    out = np.empty((n, 3, 3))
    for i in range(n):
        cr, sr = np.cos(rpy[i, 0]), np.sin(rpy[i, 0])
        cp, sp = np.cos(rpy[i, 1]), np.sin(rpy[i, 1])
        cy, sy = np.cos(rpy[i, 2]), np.sin(rpy[i, 2])
        out[i, 0, 0] = cy * cp
        out[i, 0, 1] = cy * sp * sr - sy * cr
        out[i, 0, 2] = cy * sp * cr + sy * sr
        out[i, 1, 0] = sy * cp
        out[i, 1, 1] = sy * sp * sr + cy * cr
        out[i, 1, 2] = sy * sp * cr - cy * sr
        out[i, 2, 0] = -sp
        out[i, 2, 1] = cp * sr
        out[i, 2, 2] = cp * cr
    return out
