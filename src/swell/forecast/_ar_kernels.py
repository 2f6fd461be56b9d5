"""Compiled (numba) kernels for the steady-state tick of ``MultiARMA`` with q = 0.

Same arithmetic as the numpy code in ``swell.forecast.arma``, one call per tick instead of
about thirty small numpy calls: the control loop forecasts the base every tick and the numpy
overhead alone was over half of a PEEC controller step. ``MultiARMA`` uses these only on its
common path (AR model, finite sample, no rebuild of the normal matrix due this tick); every other
case runs the numpy code. The tests check the two paths agree (``tests/test_forecast_compiled.py``
switches :data:`ENABLED` off to run the numpy code on the same samples).

Kernels work in place on the arrays ``MultiARMA`` keeps:
``S`` (C, n, n+1) = [P | x], ``A`` (C, n, n) companion matrix, ``M`` (C, p+1, p+1) augmented
normal matrix (ridge included), ``buf`` (C, 2 Wr) ring buffer of samples, all views of one state
buffer (:func:`state_views`, ``swell.forecast.arma_compiled``). The pose forecaster's fused tick
(``swell.forecast._pose_kernels``) calls :func:`ar_tick` and :func:`ar_horizon`. Each kernel's
arithmetic is the numpy code's operation for operation in the same order, so the two agree to
round-off and a kernel rewritten for speed gives the same bits as the one before it (the loops
run with the channels innermost, so the channels' independent chains overlap; the horizon's
shifts are a moving origin, not copies).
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

#: the parts of ``MultiARMA``'s state buffer, in order (``swell.forecast.arma_compiled``)
STATE_PARTS = ("S", "A", "M", "buf", "sigma2", "R", "alpha", "s2_floor")


def state_shapes(C: int, p: int, q: int, ring: int) -> tuple[tuple[int, ...], ...]:
    """The shapes of :data:`STATE_PARTS` for C channels, ARMA(p, q) and ring period ``ring``."""
    n = p + q
    return ((C, n, n + 1), (C, n, n), (C, p + 1, p + 1), (C, 2 * ring), (C,), (C,), (C, p), (C,))


@njit(cache=True, nogil=True)
def state_views(state: np.ndarray, dims: np.ndarray) -> tuple:
    """The views of :data:`STATE_PARTS` in ``state``; ``dims = [C, p, q, ring, window, r_mode]``
    (the layout of :func:`state_shapes`)."""
    C, p, q, ring = dims[0], dims[1], dims[2], dims[3]
    n = p + q
    o1 = C * n * (n + 1)
    o2 = o1 + C * n * n
    o3 = o2 + C * (p + 1) * (p + 1)
    o4 = o3 + C * 2 * ring
    o5 = o4 + C
    o6 = o5 + C
    o7 = o6 + C * p
    return (
        state[:o1].reshape((C, n, n + 1)),
        state[o1:o2].reshape((C, n, n)),
        state[o2:o3].reshape((C, p + 1, p + 1)),
        state[o3:o4].reshape((C, 2 * ring)),
        state[o4:o5],
        state[o5:o6],
        state[o6:o7].reshape((C, p)),
        state[o7 : o7 + C],
    )


@njit(cache=True, nogil=True)
def ar_tick(state: np.ndarray, dims: np.ndarray, z: np.ndarray, count: int) -> bool:
    """:func:`ar_update` on the views of ``MultiARMA``'s state buffer (see :func:`state_views`)."""
    S, A, M, buf, sigma2, R, alpha, s2_floor = state_views(state, dims)
    return ar_update(S, A, M, buf, z, sigma2, R, alpha, s2_floor, count, dims[3], dims[4], dims[5])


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
    row (Eq. 3.4), refit alpha and sigma2 (:func:`_ar_update_body`, its sizes constants for the
    pose forecaster's six channels of AR(5)). Returns False if the refit was not finite (the
    caller then refits with the numpy fallback)."""
    if S.shape[0] == 6 and S.shape[1] == 5:
        return _ar_update_6x5(
            S, A, M, buf, z, sigma2, R, alpha, s2_floor, count, Wr, window, r_mode
        )
    C, n = S.shape[0], S.shape[1]
    return _ar_update_body(
        S, A, M, buf, z, sigma2, R, alpha, s2_floor, count, Wr, window, r_mode, C, n
    )


@njit(cache=True, nogil=True)
def _ar_update_6x5(S, A, M, buf, z, sigma2, R, alpha, s2_floor, count, Wr, window, r_mode):  # noqa: PLR0913
    """:func:`_ar_update_body` with C = 6 and n = 5 known when it compiles (loops unrolled)."""
    return _ar_update_body(
        S, A, M, buf, z, sigma2, R, alpha, s2_floor, count, Wr, window, r_mode, 6, 5
    )


@njit(inline="always", nogil=True)
def _ar_update_body(  # noqa: PLR0913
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
    C: int,
    n: int,
) -> bool:
    """The tick of :func:`ar_update` for C channels of order n (= S.shape[:2]).

    Each step runs with the channels innermost: every channel's arithmetic is the numpy code's,
    in the same order (so the same bits as one channel after the other), but the C independent
    chains of divisions and square roots (the gain, the Cholesky factor, the two triangular
    solves) overlap instead of waiting on one another."""
    p = n
    u = np.empty((n, C))  # P alpha
    x0 = np.empty(C)
    top = np.empty(C)
    denom = np.empty(C)
    row0 = np.empty((n + 1, C))
    L = np.empty((p, p, C))  # Cholesky factors: only the lower triangles are written and read
    y = np.empty((p, C))
    crev = np.empty((p, C))
    ok = True
    i = count % Wr
    s = (count + 1) % Wr  # after the push: start of the row that just left
    new0 = s + window - p
    # predict x <- A x, P <- A P A^T + sigma2 e0 e0^T, with A the companion matrix (first row
    # alpha, ones below the diagonal): see _companion_step
    for r in range(n):
        for c in range(C):
            acc = 0.0
            for j in range(n):
                acc += S[c, r, j] * A[c, 0, j]
            u[r, c] = acc
    for c in range(C):
        acc = 0.0
        for j in range(n):
            acc += A[c, 0, j] * S[c, j, n]
        x0[c] = acc
        acc = 0.0
        for j in range(n):
            acc += A[c, 0, j] * u[j, c]
        top[c] = acc
    for c in range(C):
        for r in range(n - 1, 0, -1):
            S[c, r, n] = S[c, r - 1, n]
            for k in range(n - 1, 0, -1):
                S[c, r, k] = S[c, r - 1, k - 1]
        for k in range(1, n):
            S[c, 0, k] = u[k - 1, c]
            S[c, k, 0] = u[k - 1, c]
        S[c, 0, 0] = top[c] + sigma2[c]
        S[c, 0, n] = x0[c]
        # correct with C = [1 0 .. 0]
        denom[c] = S[c, 0, 0] + R[c]
        for k in range(n + 1):
            row0[k, c] = S[c, 0, k]
        row0[n, c] -= z[c]
    for r in range(n):
        for c in range(C):
            gain = S[c, r, 0] / denom[c]
            for k in range(n + 1):
                S[c, r, k] -= gain * row0[k, c]
    for c in range(C):
        # push the sample into the ring buffer (twice, so windows are contiguous)
        buf[c, i] = z[c]
        buf[c, i + Wr] = z[c]
        # normal equations: add the new row [y(t-p) .. y(t)], remove the row that left
        for a in range(p + 1):
            za_new = buf[c, new0 + a]
            za_old = buf[c, s + a]
            for b in range(p + 1):
                M[c, a, b] += za_new * buf[c, new0 + b] - za_old * buf[c, s + b]
    # refit: G crev = b (G = M[:p, :p] with its ridge, b = M[:p, p]), by Cholesky
    for r in range(p):
        for k in range(r + 1):
            for c in range(C):
                acc = M[c, r, k]
                for j in range(k):
                    acc -= L[r, j, c] * L[k, j, c]
                if r == k:
                    if acc <= 0.0:
                        ok = False
                        acc = 1e-300
                    L[r, r, c] = np.sqrt(acc)
                else:
                    L[r, k, c] = acc / L[k, k, c]
    for r in range(p):
        for c in range(C):
            acc = M[c, r, p]
            for j in range(r):
                acc -= L[r, j, c] * y[j, c]
            y[r, c] = acc / L[r, r, c]
    for r in range(p - 1, -1, -1):
        for c in range(C):
            acc = y[r, c]
            for j in range(r + 1, p):
                acc -= L[j, r, c] * crev[j, c]
            crev[r, c] = acc / L[r, r, c]
    for c in range(C):
        rss = M[c, p, p]
        for r in range(p):
            rss -= M[c, r, p] * crev[r, c]
            if not np.isfinite(crev[r, c]):
                ok = False
        s2 = rss / (window - p)
        sigma2[c] = s2 if s2 > s2_floor[c] else s2_floor[c]
        for r in range(p):
            alpha[c, r] = crev[p - 1 - r, c]
            A[c, 0, r] = crev[p - 1 - r, c]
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
    """:func:`_ar_horizon_body`, its sizes constants for six channels of AR(5)."""
    if S.shape[0] == 6 and S.shape[1] == 5:
        _ar_horizon_6x5(S, A, sigma2, mean_t, var_t)
    else:
        _ar_horizon_body(S, A, sigma2, mean_t, var_t, S.shape[0], S.shape[1])


@njit(cache=True, nogil=True)
def _ar_horizon_6x5(S, A, sigma2, mean_t, var_t) -> None:
    """:func:`_ar_horizon_body` with C = 6 and n = 5 known when it compiles (loops unrolled)."""
    _ar_horizon_body(S, A, sigma2, mean_t, var_t, 6, 5)


@njit(inline="always", nogil=True)
def _ar_horizon_body(
    S: np.ndarray,
    A: np.ndarray,
    sigma2: np.ndarray,
    mean_t: np.ndarray,
    var_t: np.ndarray,
    C: int,
    n: int,
) -> None:
    """Mean and variance for leads 1..steps into ``mean_t``, ``var_t`` (steps, C):
    x <- A x, P <- A P A^T + sigma2 e0 e0^T, reading x[0] and P[0, 0] (Eqs. 3.10-3.11 in
    companion form).

    The arithmetic of :func:`_companion_step`, each sum in the same order (so the same bits),
    without its copies: the step moves P down and right by one and x down by one, so P and x
    live in a buffer whose origin moves up one row and column per lead,
    ``P_h[r, k] = B[o + r, o + k]`` and ``x_h[r] = B[o + r, N]`` with ``o = steps - h``, and a
    lead writes only the new first row and column. The channels are the innermost loop, so the
    C independent recursions overlap."""
    steps = mean_t.shape[0]
    N = n + steps
    B = np.empty((N, N + 1, C))
    a = np.empty((n, C))
    u = np.empty(n)
    for c in range(C):
        for r in range(n):
            a[r, c] = A[c, 0, r]
            B[steps + r, N, c] = S[c, r, n]
            for k in range(n):
                B[steps + r, steps + k, c] = S[c, r, k]
    for h in range(steps):
        o = steps - h
        for c in range(C):
            for r in range(n):  # u = P alpha
                acc = 0.0
                for j in range(n):
                    acc += B[o + r, o + j, c] * a[j, c]
                u[r] = acc
            x0 = 0.0  # alpha . x
            for j in range(n):
                x0 += a[j, c] * B[o + j, N, c]
            top = 0.0  # alpha . u = (A P A^T)[0, 0]
            for j in range(n):
                top += a[j, c] * u[j]
            for k in range(1, n):
                B[o - 1, o - 1 + k, c] = u[k - 1]
                B[o - 1 + k, o - 1, c] = u[k - 1]
            v = top + sigma2[c]
            B[o - 1, o - 1, c] = v
            B[o - 1, N, c] = x0
            mean_t[h, c] = x0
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
