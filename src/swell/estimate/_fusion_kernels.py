"""The per-sample arithmetic of :class:`~swell.estimate.imu_fusion.ImuFusion`: compiled (numba)
kernels for the hot path. Their plain numpy forms, written from the same equations, are in
:mod:`swell.estimate._fusion_reference`, and the tests check one against the other
(``tests/test_estimate_imu_fusion.py``).

Nominal state ``x`` (16,): ``[p (3), v (3), q (4, x y z w: R_world_base), b_a (3), b_g (3)]``.
Error state (15,): ``[dp, dv, dtheta, db_a, db_g]``, with ``dtheta`` a small rotation in the
WORLD frame (``R_true = Exp(dtheta) R``): Solà 2017, Sec. 7 ("ESKF using global angular errors").

**Propagation** (:func:`propagate`), one IMU interval ``[t0, t1]``, ``dt = t1 - t0``, readings
taken as linear in time between the two samples (trapezoid; Solà 2017 Sec. 5.4.3 and App. A
for the integration schemes):

    w   = (w0 + w1) / 2 - b_g,          R1 = R0 Exp(w dt)           (q1 = q0 (x) q{w dt})
    a_i = R_i (f_i - b_a) + g           (i = 0, 1; Solà Eq. (260)'s a = R (a_m - a_b) + g)
    v1  = v0 + (a0 + a1) dt / 2,        p1 = p0 + v0 dt + (a0 / 3 + a1 / 6) dt^2

(exact for a world acceleration linear over the step; Solà's Eq. (260) is the one-sample Euler
form of the same). Its Jacobian with respect to the error state, with ``A_i = -[R_i (f_i - b_a)]x``
(the global-error form of Solà Sec. 7.2):

    dtheta1 = dtheta0 - R1 dt db_g
    da_i    = A_i dtheta_i - R_i db_a
    dv1     = dv0 + (da0 + da1) dt / 2,   dp1 = dp0 + dv0 dt + (da0 / 3 + da1 / 6) dt^2

and ``P1 = F P0 F^T + Q`` (Solà Eq. (269)) with ``Q`` from the noise densities: white
accelerometer noise ``s_a`` (m/s^2/sqrt(Hz)) integrated twice gives
``[[dt^3/3, dt^2/2], [dt^2/2, dt]] s_a^2`` on ``(dp, dv)``; white gyro noise ``s_g`` gives
``s_g^2 dt`` on ``dtheta``; the bias random walks ``s_ba``, ``s_bg`` (per sqrt(s)) give
``s^2 dt`` (Solà Eqs. (271)-(272), with the (dp, dv) block integrated exactly rather than dropped).
Isotropic noise is unchanged by rotation, so ``R Q R^T = Q``.

**Pose fix** (:func:`fix_update`): residual ``r = [z_p - p; Log(R_z R^T)]`` (world-frame rotation
residual; position only when the fix has no attitude), ``H`` selects ``dp`` and ``dtheta``,
``S = H P H^T + V``, ``K = P H^T S^-1`` (App. A Eq. (4)), ``dx = K r`` (Eq. (5)), and the covariance
in Joseph form ``(I - K H) P (I - K H)^T + K V K^T`` (equal to Eq. (6) for this K, and symmetric
and positive under round-off). The fix is gated by its normalised innovation squared
``r^T S^-1 r`` against a chi-square threshold. Injection ``p += dp, v += dv, R = Exp(dtheta) R,
b += db`` (Solà Sec. 7.3, the global form of Eq. (282)); reset ``P = G P G^T`` with
``G = blockdiag(I, I, I + [dtheta / 2]x, I, I)`` (the global-error counterpart of Solà
Eqs. (285)-(287)).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from swell.estimate._fusion_rotations import _exp_quat, _neg_skew_of, _quat_mul, _quat_to_rot

__all__ = [
    "fix_update",
    "predict",
    "propagate",
]

NOMINAL_SIZE = 16
ERROR_SIZE = 15


# ---------------------------------------------------------------------------- propagation
def _f_structure() -> tuple[np.ndarray, np.ndarray]:
    # Row i of propagate's F: identity, dt on dp/dv, the blocks on dtheta, db_a, db_g.
    rows = [[i, 3 + i, *range(6, 15)] for i in range(3)]
    rows += [[3 + i, *range(6, 15)] for i in range(3)]
    rows += [[6 + i, 12, 13, 14] for i in range(3)]
    rows += [[i] for i in range(9, 15)]
    cols = np.zeros((ERROR_SIZE, 11), dtype=np.int64)
    nnz = np.zeros(ERROR_SIZE, dtype=np.int64)
    for i, r in enumerate(rows):
        cols[i, : len(r)] = r
        nnz[i] = len(r)
    return cols, nnz


_F_COLS, _F_NNZ = _f_structure()


@njit(cache=True, nogil=True)
def propagate(
    x0: np.ndarray,
    P0: np.ndarray,
    w0: np.ndarray,
    f0: np.ndarray,
    w1: np.ndarray,
    f1: np.ndarray,
    dt: float,
    noise: np.ndarray,
    gravity: np.ndarray,
    x1: np.ndarray,
    P1: np.ndarray,
    outage: bool = False,
) -> None:
    """Propagate ``(x0, P0)`` over one interval into ``(x1, P1)`` (module docstring).

    ``noise`` = ``[s_g^2, s_a^2, s_bg^2, s_ba^2, gap, s_gap_a^2, s_gap_w^2]``: the squared
    densities, and for an interval longer than ``gap`` (s: the IMU was lost or frozen) the
    unmeasured-motion noise of a constant acceleration error of variance s_gap_a^2 and a
    constant rate error of variance s_gap_w^2 over it (``unmeasured_motion``); ``outage``: this
    interval is part of a longer one between IMU samples that is (a replay splits an interval
    at the fixes in it), so the unmeasured motion is added whatever its length. ``x1``/``P1``
    may not alias ``x0``/``P0``.
    """
    R0 = np.empty((3, 3))
    R1 = np.empty((3, 3))
    dq = np.empty(4)
    _quat_to_rot(x0[6:10], R0)
    _exp_quat(
        (0.5 * (w0[0] + w1[0]) - x0[13]) * dt,
        (0.5 * (w0[1] + w1[1]) - x0[14]) * dt,
        (0.5 * (w0[2] + w1[2]) - x0[15]) * dt,
        dq,
    )
    _quat_mul(x0[6:10], dq, x1[6:10])
    _quat_to_rot(x1[6:10], R1)
    fb0 = np.empty(3)
    fb1 = np.empty(3)
    for i in range(3):
        fb0[i] = f0[i] - x0[10 + i]
        fb1[i] = f1[i] - x0[10 + i]
    dt2 = dt * dt
    for i in range(3):
        a0 = gravity[i]
        a1 = gravity[i]
        for j in range(3):
            a0 += R0[i, j] * fb0[j]
            a1 += R1[i, j] * fb1[j]
        x1[3 + i] = x0[3 + i] + 0.5 * (a0 + a1) * dt
        x1[i] = x0[i] + x0[3 + i] * dt + (a0 / 3.0 + a1 / 6.0) * dt2
    for i in range(10, 16):
        x1[i] = x0[i]

    # F: identity plus the blocks of the module docstring.
    A0 = np.empty((3, 3))
    A1 = np.empty((3, 3))
    _neg_skew_of(R0, fb0, A0)
    _neg_skew_of(R1, fb1, A1)
    A1R1 = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            A1R1[i, j] = A1[i, 0] * R1[0, j] + A1[i, 1] * R1[1, j] + A1[i, 2] * R1[2, j]
    F = np.eye(ERROR_SIZE)
    for i in range(3):
        F[i, 3 + i] = dt
        for j in range(3):
            F[i, 6 + j] = dt2 * (A0[i, j] / 3.0 + A1[i, j] / 6.0)
            F[i, 9 + j] = -dt2 * (R0[i, j] / 3.0 + R1[i, j] / 6.0)
            F[i, 12 + j] = -dt2 * dt * A1R1[i, j] / 6.0
            F[3 + i, 6 + j] = 0.5 * dt * (A0[i, j] + A1[i, j])
            F[3 + i, 9 + j] = -0.5 * dt * (R0[i, j] + R1[i, j])
            F[3 + i, 12 + j] = -0.5 * dt2 * A1R1[i, j]
            F[6 + i, 12 + j] = -dt * R1[i, j]
    # P1 = F P0 F^T + Q, summing over the entries of F's rows that can be nonzero (_F_COLS), in
    # column order: the same sums as the dense products, without the terms that are zero.
    FP = np.empty((ERROR_SIZE, ERROR_SIZE))
    for i in range(ERROR_SIZE):
        nnz = _F_NNZ[i]
        for j in range(ERROR_SIZE):
            acc = 0.0
            for n in range(nnz):
                c = _F_COLS[i, n]
                acc += F[i, c] * P0[c, j]
            FP[i, j] = acc
    for j in range(ERROR_SIZE):
        nnz = _F_NNZ[j]
        for i in range(j + 1):
            acc = 0.0
            for n in range(nnz):
                c = _F_COLS[j, n]
                acc += FP[i, c] * F[j, c]
            P1[i, j] = acc
            P1[j, i] = acc
    sg, sa, sbg, sba = noise[0], noise[1], noise[2], noise[3]
    for i in range(3):
        P1[i, i] += sa * dt2 * dt / 3.0
        P1[i, 3 + i] += sa * dt2 / 2.0
        P1[3 + i, i] += sa * dt2 / 2.0
        P1[3 + i, 3 + i] += sa * dt
        P1[6 + i, 6 + i] += sg * dt
        P1[9 + i, 9 + i] += sba * dt
        P1[12 + i, 12 + i] += sbg * dt
    if outage or dt > noise[4]:
        _unmeasured_motion(P1, dt, noise[5], noise[6])


@njit(cache=True, nogil=True)
def _unmeasured_motion(P: np.ndarray, dt: float, var_a: float, var_w: float) -> None:
    """Add to ``P`` what an interval of ``dt`` seconds without IMU readings leaves unknown: the
    readings either side are interpolated across it, so the platform's acceleration and rate
    over it are unmeasured. Modelled as a constant acceleration error a ~ N(0, var_a I) and a
    constant rate error w ~ N(0, var_w I) over the interval: dp = a dt^2 / 2, dv = a dt,
    dtheta = w dt."""
    dt2 = dt * dt
    for i in range(3):
        P[i, i] += var_a * dt2 * dt2 / 4.0
        P[i, 3 + i] += var_a * dt2 * dt / 2.0
        P[3 + i, i] += var_a * dt2 * dt / 2.0
        P[3 + i, 3 + i] += var_a * dt2
        P[6 + i, 6 + i] += var_w * dt2


# ---------------------------------------------------------------------------- pose fix
@njit(cache=True, nogil=True)
def fix_update(
    x: np.ndarray,
    P: np.ndarray,
    z_p: np.ndarray,
    q_z: np.ndarray,
    V: np.ndarray,
    use_attitude: bool,
    gate: float,
) -> float:
    """Gate and apply one pose fix to ``(x, P)`` in place (module docstring).

    ``V`` is the (m, m) fix noise covariance, m = 6 with attitude (``q_z``, x y z w) and 3 without.
    Returns the normalised innovation squared; the state is changed only if it is ``<= gate``.
    Returns -1.0 (state unchanged) if the innovation covariance is not positive definite.
    """
    m = 6 if use_attitude else 3
    idx = np.empty(6, dtype=np.int64)
    for i in range(3):
        idx[i] = i
        idx[3 + i] = 6 + i
    r = np.empty(m)
    for i in range(3):
        r[i] = z_p[i] - x[i]
    if use_attitude:
        # q_e = q_z (x) conj(q): the world-frame rotation residual R_z R^T; Log via atan2.
        q = x[6:10]
        qc = np.empty(4)
        qc[0], qc[1], qc[2], qc[3] = -q[0], -q[1], -q[2], q[3]
        qe = np.empty(4)
        _quat_mul(q_z, qc, qe)
        if qe[3] < 0.0:
            for i in range(4):
                qe[i] = -qe[i]
        nv = np.sqrt(qe[0] * qe[0] + qe[1] * qe[1] + qe[2] * qe[2])
        scale = 2.0 if nv < 1e-12 else 2.0 * np.arctan2(nv, qe[3]) / nv
        for i in range(3):
            r[3 + i] = scale * qe[i]
    # S = H P H^T + V, its Cholesky factor L, and PHt = P H^T.
    S = np.empty((m, m))
    PHt = np.empty((ERROR_SIZE, m))
    for i in range(m):
        for j in range(m):
            S[i, j] = P[idx[i], idx[j]] + V[i, j]
    for i in range(ERROR_SIZE):
        for j in range(m):
            PHt[i, j] = P[i, idx[j]]
    L = np.zeros((m, m))
    for j in range(m):
        d = S[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        if not d > 0.0:
            return -1.0
        L[j, j] = np.sqrt(d)
        for i in range(j + 1, m):
            s = S[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / L[j, j]
    # NIS = |L^-1 r|^2
    y = np.empty(m)
    nis = 0.0
    for i in range(m):
        s = r[i]
        for k in range(i):
            s -= L[i, k] * y[k]
        y[i] = s / L[i, i]
        nis += y[i] * y[i]
    if not nis <= gate:
        return nis
    # K^T = S^-1 (H P): solve L L^T K^T = PHt^T column by column.
    K = np.empty((ERROR_SIZE, m))
    u = np.empty(m)
    for c in range(ERROR_SIZE):
        for i in range(m):
            s = PHt[c, i]
            for k in range(i):
                s -= L[i, k] * u[k]
            u[i] = s / L[i, i]
        for i in range(m - 1, -1, -1):
            s = u[i]
            for k in range(i + 1, m):
                s -= L[k, i] * K[c, k]
            K[c, i] = s / L[i, i]
    dx = np.zeros(ERROR_SIZE)
    for i in range(ERROR_SIZE):
        for a in range(m):
            dx[i] += K[i, a] * r[a]
    # Joseph form: (I - K H) P (I - K H)^T + K V K^T, with H selecting the rows idx.
    A = np.empty((ERROR_SIZE, ERROR_SIZE))  # (I - K H) P
    for i in range(ERROR_SIZE):
        for j in range(ERROR_SIZE):
            acc = P[i, j]
            for a in range(m):
                acc -= K[i, a] * P[idx[a], j]
            A[i, j] = acc
    KV = np.zeros((ERROR_SIZE, m))
    for i in range(ERROR_SIZE):
        for a in range(m):
            for b in range(m):
                KV[i, b] += K[i, a] * V[a, b]
    Pn = np.empty((ERROR_SIZE, ERROR_SIZE))
    for i in range(ERROR_SIZE):
        for j in range(ERROR_SIZE):
            acc = A[i, j]
            for a in range(m):
                acc += KV[i, a] * K[j, a] - A[i, idx[a]] * K[j, a]
            Pn[i, j] = acc
    # Injection (global attitude error: R <- Exp(dtheta) R) and reset G P G^T.
    for i in range(6):
        x[i] += dx[i]
    for i in range(6):
        x[10 + i] += dx[9 + i]
    dq = np.empty(4)
    _exp_quat(dx[6], dx[7], dx[8], dq)
    qn = np.empty(4)
    _quat_mul(dq, x[6:10], qn)
    for i in range(4):
        x[6 + i] = qn[i]
    # G = I + E, E = [dtheta / 2]x in the dtheta block (rows and columns 6..8)
    E = np.zeros((3, 3))
    E[0, 1] = -0.5 * dx[8]
    E[0, 2] = 0.5 * dx[7]
    E[1, 0] = 0.5 * dx[8]
    E[1, 2] = -0.5 * dx[6]
    E[2, 0] = -0.5 * dx[7]
    E[2, 1] = 0.5 * dx[6]
    GP = Pn.copy()  # G Pn: only rows 6..8 change
    for i in range(3):
        for j in range(ERROR_SIZE):
            GP[6 + i, j] += E[i, 0] * Pn[6, j] + E[i, 1] * Pn[7, j] + E[i, 2] * Pn[8, j]
    Pn = GP.copy()  # (G Pn) G^T: only columns 6..8 change
    for i in range(ERROR_SIZE):
        for j in range(3):
            Pn[i, 6 + j] += GP[i, 6] * E[j, 0] + GP[i, 7] * E[j, 1] + GP[i, 8] * E[j, 2]
    for i in range(ERROR_SIZE):
        for j in range(i, ERROR_SIZE):
            s = 0.5 * (Pn[i, j] + Pn[j, i])
            P[i, j] = s
            P[j, i] = s
    return nis


@njit(cache=True, nogil=True)
def predict(
    x: np.ndarray,
    P: np.ndarray,
    w: np.ndarray,
    f: np.ndarray,
    t_now: float,
    t: float,
    step: float,
    noise: np.ndarray,
    gravity: np.ndarray,
    x_out: np.ndarray,
    P_out: np.ndarray,
) -> None:
    """``(x, P)`` at ``t_now`` propagated to ``t`` with the readings ``w``, ``f`` held, in steps
    of at most ``step`` (the last one shorter), into ``(x_out, P_out)``."""
    xa = x.copy()
    Pa = P.copy()
    xb = np.empty_like(xa)
    Pb = np.empty_like(Pa)
    t_cur = t_now
    while t_cur < t:
        h = min(step, t - t_cur)
        propagate(xa, Pa, w, f, w, f, h, noise, gravity, xb, Pb)
        xa, xb = xb, xa
        Pa, Pb = Pb, Pa
        t_cur += h
    x_out[:] = xa
    P_out[:] = Pa


# ---------------------------------------------------------------------------- replay
@njit(cache=True, nogil=True)
def _readings_at(
    t: np.ndarray, w: np.ndarray, f: np.ndarray, lo: int, j: int, s: float,
    w_out: np.ndarray, f_out: np.ndarray,
) -> None:  # fmt: skip
    """Readings at ``s`` in ``[t[j-1], t[j]]``, linear between the two samples (sample j's for
    the first sample in the buffer)."""
    if j == lo or s >= t[j]:
        w_out[:] = w[j]
        f_out[:] = f[j]
        return
    t0 = t[j - 1]
    if s <= t0:
        w_out[:] = w[j - 1]
        f_out[:] = f[j - 1]
        return
    a = (s - t0) / (t[j] - t0)
    for i in range(3):
        w_out[i] = w[j - 1, i] + a * (w[j, i] - w[j - 1, i])
        f_out[i] = f[j - 1, i] + a * (f[j, i] - f[j - 1, i])


@njit(cache=True, nogil=True)
def replay(
    k: int, lo: int, hi: int,
    t: np.ndarray, w: np.ndarray, f: np.ndarray, X: np.ndarray, PP: np.ndarray, valid: np.ndarray,
    init_t: float, init_x: np.ndarray, init_P: np.ndarray,
    fix_t: np.ndarray, fix_p: np.ndarray, fix_q: np.ndarray, fix_V: np.ndarray,
    fix_att: np.ndarray, fix_gate: np.ndarray, n_fix: int,
    noise: np.ndarray, gravity: np.ndarray, nis: np.ndarray,
) -> None:  # fmt: skip
    """Recompute the ring-buffer nodes ``k .. hi-1`` (states ``X``, covariances ``PP``) from node
    ``k-1`` (or from the start state ``init_x, init_P`` at ``init_t`` for the first node after
    it when node ``k-1`` is not valid), applying the fixes ``0 .. n_fix-1`` (sorted by stamp,
    those stamped after node ``k-1``, or after the start, up to node ``hi-1``) at their stamps
    with :func:`propagate` and :func:`fix_update`; ``nis[i]`` gets fix i's normalised
    innovation squared (:func:`fix_update`'s return)."""
    tx = np.empty((2, NOMINAL_SIZE))
    tP = np.empty((2, ERROR_SIZE, ERROR_SIZE))
    w_a = np.empty(3)
    f_a = np.empty(3)
    w_s = np.empty(3)
    f_s = np.empty(3)
    i = 0
    for j in range(k, hi):
        t_b = t[j]
        if j > lo and valid[j - 1]:
            t_a = t[j - 1]
            x_cur = X[j - 1]
            P_cur = PP[j - 1]
        elif init_t <= t_b:
            t_a = init_t
            x_cur = init_x
            P_cur = init_P
        else:
            continue
        _readings_at(t, w, f, lo, j, t_a, w_a, f_a)
        # an IMU outage between nodes j-1 and j: every piece of it carries unmeasured motion
        outage = j > lo and t_b - t[j - 1] > noise[4]
        slot = 0
        while i < n_fix and fix_t[i] <= t_b:
            t_s = fix_t[i]
            _readings_at(t, w, f, lo, j, t_s, w_s, f_s)
            if t_s > t_a:
                propagate(x_cur, P_cur, w_a, f_a, w_s, f_s, t_s - t_a, noise, gravity,
                          tx[slot], tP[slot], outage)  # fmt: skip
            else:
                tx[slot] = x_cur
                tP[slot] = P_cur
            x_cur = tx[slot]
            P_cur = tP[slot]
            slot = 1 - slot
            t_a = t_s
            w_a[:] = w_s
            f_a[:] = f_s
            m = 6 if fix_att[i] else 3
            V = fix_V[i, :m, :m].copy()  # contiguous, as fix_update's products want it
            nis[i] = fix_update(x_cur, P_cur, fix_p[i], fix_q[i], V, fix_att[i], fix_gate[i])
            i += 1
        if t_b > t_a:
            propagate(
                x_cur, P_cur, w_a, f_a, w[j], f[j], t_b - t_a, noise, gravity, X[j], PP[j], outage
            )
        else:
            X[j] = x_cur
            PP[j] = P_cur
        valid[j] = True
