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

#: the compiled forecast recursion costs O(steps n^2): above this ``steps * n^2`` long horizons
#: of high orders double instead (``swell.forecast.arma_horizon``)
COMPILED_HORIZON_COST = 5_000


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
    then refits with the numpy fallback). Scratch is allocated once per call, not per channel."""
    C = S.shape[0]
    n = S.shape[1]
    p = n
    tmp = np.empty((n, n + 1))
    row0 = np.empty(n + 1)
    L = np.empty((p, p))  # Cholesky factor: only its lower triangle is written and read
    y = np.empty(p)
    crev = np.empty(p)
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
        # refit: G crev = b (G = M[:p, :p] with its ridge, b = M[:p, p]), by Cholesky
        for r in range(p):
            for k in range(r + 1):
                acc = M[c, r, k]
                for j in range(k):
                    acc -= L[r, j] * L[k, j]
                if r == k:
                    if acc <= 0.0:
                        ok = False
                        acc = 1e-300
                    L[r, r] = np.sqrt(acc)
                else:
                    L[r, k] = acc / L[k, k]
        for r in range(p):
            acc = M[c, r, p]
            for j in range(r):
                acc -= L[r, j] * y[j]
            y[r] = acc / L[r, r]
        for r in range(p - 1, -1, -1):
            acc = y[r]
            for j in range(r + 1, p):
                acc -= L[j, r] * crev[j]
            crev[r] = acc / L[r, r]
        rss = M[c, p, p]
        for r in range(p):
            rss -= M[c, r, p] * crev[r]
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
    """Mean and variance (C, steps) for leads 1..steps (see :func:`ar_horizon`)."""
    C = S.shape[0]
    mean = np.empty((C, steps))
    var = np.empty((C, steps))
    ar_horizon(S, A, sigma2, mean.T, var.T)
    return mean, var


@njit(cache=True, nogil=True)
def ar_horizon(
    S: np.ndarray, A: np.ndarray, sigma2: np.ndarray, mean_t: np.ndarray, var_t: np.ndarray
) -> None:
    """Mean and variance for leads 1..steps into ``mean_t``, ``var_t`` (steps, C):
    x <- A x, P <- A P A^T + sigma2 e0 e0^T, reading x[0] and P[0, 0] (Eqs. 3.10-3.11 in
    companion form).

    The arithmetic of :func:`_companion_step` with the channels innermost (each channel's sums
    taken in the same order, so the same bits): the C channels' recursions, independent, then
    run side by side instead of one after the other."""
    C = S.shape[0]
    n = S.shape[1]
    steps = mean_t.shape[0]
    SP = np.empty((n, n + 1, C))  # [P | x] of every channel, channel last
    u = np.empty((n, C))
    a = np.empty((n, C))
    x0 = np.empty(C)
    top = np.empty(C)
    for c in range(C):
        for r in range(n):
            a[r, c] = A[c, 0, r]
            for k in range(n + 1):
                SP[r, k, c] = S[c, r, k]
    for h in range(steps):
        for r in range(n):
            for c in range(C):
                u[r, c] = 0.0
        for j in range(n):  # u = P alpha
            for r in range(n):
                for c in range(C):
                    u[r, c] += SP[r, j, c] * a[j, c]
        for c in range(C):
            x0[c] = 0.0
            top[c] = 0.0
        for j in range(n):  # x0 = alpha . x, top = alpha . u
            for c in range(C):
                x0[c] += a[j, c] * SP[j, n, c]
                top[c] += a[j, c] * u[j, c]
        for r in range(n - 1, 0, -1):  # the rest of x and P shift down (and right)
            for c in range(C):
                SP[r, n, c] = SP[r - 1, n, c]
            for k in range(n - 1, 0, -1):
                for c in range(C):
                    SP[r, k, c] = SP[r - 1, k - 1, c]
        for k in range(1, n):
            for c in range(C):
                SP[0, k, c] = u[k - 1, c]
                SP[k, 0, c] = u[k - 1, c]
        for c in range(C):
            v = top[c] + sigma2[c]
            SP[0, 0, c] = v
            SP[0, n, c] = x0[c]
            mean_t[h, c] = x0[c]
            var_t[h, c] = v if v > 0.0 else 0.0


@njit(cache=True, nogil=True)
def euler_rotations(rpy: np.ndarray) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) for each row of ``rpy`` (steps, 3): (steps, 3, 3).
    The forecast orientations of ``PoseForecaster`` in Euler mode: a compiled
    :func:`swell.spatial.rpy_to_rotation` (equal to it to round-off; the tests check)."""
    n = rpy.shape[0]
    out = np.empty((n, 3, 3))
    for i in range(n):
        euler_rotation(rpy[i, 0], rpy[i, 1], rpy[i, 2], out[i])
    return out


@njit(cache=True, nogil=True)
def euler_rotation(roll: float, pitch: float, yaw: float, out: np.ndarray) -> None:
    """``out`` (3, 3) = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    out[0, 0] = cy * cp
    out[0, 1] = cy * sp * sr - sy * cr
    out[0, 2] = cy * sp * cr + sy * sr
    out[1, 0] = sy * cp
    out[1, 1] = sy * sp * sr + cy * cr
    out[1, 2] = sy * sp * cr - cy * sr
    out[2, 0] = -sp
    out[2, 1] = cp * sr
    out[2, 2] = cp * cr
