"""Compiled (numba) kernel for the per-tick arithmetic of PEEC: errors over the horizon
(Eqs. 4.1-4.2, 4.11-4.16), the forecast sanity figures and the structured first action
(Eq. 4.33 via the precomputed gains of ``HorizonGains``).

It computes exactly what ``swell.control.peec.horizon_errors`` and
``PEEC.first_action_unconstrained`` compute with numpy and Pinocchio, in one call instead of
about twenty; the tests check that both agree. Orientation errors go through a unit quaternion
obtained with Shepperd's method, which is accurate at every angle, including half turns.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True, inline="always")
def _quaternion(r00, r01, r02, r10, r11, r12, r20, r21, r22):
    """The unit quaternion (w, x, y, z) of R = [[r00, r01, r02], ...], w >= 0, by Shepperd's
    method (accurate at every angle, half turns included)."""
    tr = r00 + r11 + r22
    if tr > 0.0:
        s = 2.0 * np.sqrt(1.0 + tr)
        w = 0.25 * s
        x = (r21 - r12) / s
        y = (r02 - r20) / s
        z = (r10 - r01) / s
    elif r00 > r11 and r00 > r22:
        s = 2.0 * np.sqrt(1.0 + r00 - r11 - r22)
        w = (r21 - r12) / s
        x = 0.25 * s
        y = (r01 + r10) / s
        z = (r02 + r20) / s
    elif r11 > r22:
        s = 2.0 * np.sqrt(1.0 + r11 - r00 - r22)
        w = (r02 - r20) / s
        x = (r01 + r10) / s
        y = 0.25 * s
        z = (r12 + r21) / s
    else:
        s = 2.0 * np.sqrt(1.0 + r22 - r00 - r11)
        w = (r10 - r01) / s
        x = (r02 + r20) / s
        y = (r12 + r21) / s
        z = 0.25 * s
    norm = np.sqrt(w * w + x * x + y * y + z * z)
    sign = 1.0 if w >= 0.0 else -1.0
    return sign * w / norm, sign * x / norm, sign * y / norm, sign * z / norm


@njit(cache=True, nogil=True)
def _quaternion_vector(R: np.ndarray, out: np.ndarray) -> float:
    """Vector part of the unit quaternion of R into ``out``, scalar part >= 0; returns it."""
    w, out[0], out[1], out[2] = _quaternion(
        R[0, 0], R[0, 1], R[0, 2], R[1, 0], R[1, 1], R[1, 2], R[2, 0], R[2, 1], R[2, 2]
    )
    return w


@njit(cache=True, nogil=True, inline="always")
def _dot3(a0, a1, a2, b0, b1, b2):
    """a0 b0 + a1 b1 + a2 b2, summed from 0 in that order (as the loops it replaces)."""
    acc = 0.0
    acc += a0 * b0
    acc += a1 * b1
    acc += a2 * b2
    return acc


@njit(cache=True, nogil=True)
def horizon_step(
    fc_pos: np.ndarray,
    fc_rot: np.ndarray,
    ref_pos: np.ndarray,
    ref_rot: np.ndarray,
    p_ee: np.ndarray,
    R_ee: np.ndarray,
    p_meas: np.ndarray,
    R_meas: np.ndarray,
    K: np.ndarray,
    k0: np.ndarray,
    twist_now: np.ndarray,
    rotation_vector: bool,
) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Errors (L, 6), first action (6,), and the forecast's largest position deviation from the
    measured base pose and smallest trace of R_meas^T R_i (for the sanity check).

    ``fc_*`` are the forecast base poses at t+1..t+L, ``ref_*`` the world reference at the same
    instants, ``p_ee, R_ee`` the current end-effector pose in the base frame.
    """
    L = K.shape[0]
    errors = np.empty((L, 6))
    target = np.empty(6)
    max_dev, min_trace = horizon_into(
        fc_pos, fc_rot, ref_pos, ref_rot, p_ee, R_ee, p_meas, R_meas, K, k0, twist_now,
        rotation_vector, errors, target, np.empty((7, 3)),
    )  # fmt: skip
    return errors, target, max_dev, min_trace


@njit(cache=True, nogil=True, inline="always")
def horizon_into(
    fc_pos, fc_rot, ref_pos, ref_rot, p_ee, R_ee, p_meas, R_meas, K, k0, twist_now,
    rotation_vector, errors, target, scratch,
):  # fmt: skip
    """``horizon_step`` into given buffers: ``errors`` (L, 6), ``target`` (6,) and ``scratch``
    (7, 3); returns (largest position deviation, smallest trace)."""
    L = K.shape[0]
    vec = scratch[0, :3]
    e00, e01, e02 = R_ee[0, 0], R_ee[0, 1], R_ee[0, 2]
    e10, e11, e12 = R_ee[1, 0], R_ee[1, 1], R_ee[1, 2]
    e20, e21, e22 = R_ee[2, 0], R_ee[2, 1], R_ee[2, 2]
    max_dev = 0.0
    min_trace = 3.0
    for i in range(L):
        for a in range(3):
            dev = abs(fc_pos[i, a] - p_meas[a])
            if not np.isfinite(dev):
                max_dev = np.inf  # stays: nothing compares above inf
            elif dev > max_dev:
                max_dev = dev
        trace = 0.0
        for a in range(3):
            for b in range(3):
                trace += R_meas[a, b] * fc_rot[i, a, b]
        if not np.isfinite(trace):
            min_trace = -np.inf
        elif trace < min_trace:
            min_trace = trace
        # p_base_desired = R_wb^T (p_ref - p_wb);  R_base_desired = R_wb^T R_ref
        for a in range(3):
            acc = 0.0
            for b in range(3):
                acc += fc_rot[i, b, a] * (ref_pos[i, b] - fc_pos[i, b])
            errors[i, a] = acc - p_ee[a]
        # R_d = R_wb^T R_ref and R_e = R_d R_ee^T in registers, entry by entry summed as
        # sum_c in order (R_ee's entries e.. loaded once, above the loop)
        f00, f01, f02 = fc_rot[i, 0, 0], fc_rot[i, 0, 1], fc_rot[i, 0, 2]
        f10, f11, f12 = fc_rot[i, 1, 0], fc_rot[i, 1, 1], fc_rot[i, 1, 2]
        f20, f21, f22 = fc_rot[i, 2, 0], fc_rot[i, 2, 1], fc_rot[i, 2, 2]
        g00, g01, g02 = ref_rot[i, 0, 0], ref_rot[i, 0, 1], ref_rot[i, 0, 2]
        g10, g11, g12 = ref_rot[i, 1, 0], ref_rot[i, 1, 1], ref_rot[i, 1, 2]
        g20, g21, g22 = ref_rot[i, 2, 0], ref_rot[i, 2, 1], ref_rot[i, 2, 2]
        d00 = _dot3(f00, f10, f20, g00, g10, g20)
        d01 = _dot3(f00, f10, f20, g01, g11, g21)
        d02 = _dot3(f00, f10, f20, g02, g12, g22)
        d10 = _dot3(f01, f11, f21, g00, g10, g20)
        d11 = _dot3(f01, f11, f21, g01, g11, g21)
        d12 = _dot3(f01, f11, f21, g02, g12, g22)
        d20 = _dot3(f02, f12, f22, g00, g10, g20)
        d21 = _dot3(f02, f12, f22, g01, g11, g21)
        d22 = _dot3(f02, f12, f22, g02, g12, g22)
        w, v0, v1, v2 = _quaternion(
            _dot3(d00, d01, d02, e00, e01, e02),
            _dot3(d00, d01, d02, e10, e11, e12),
            _dot3(d00, d01, d02, e20, e21, e22),
            _dot3(d10, d11, d12, e00, e01, e02),
            _dot3(d10, d11, d12, e10, e11, e12),
            _dot3(d10, d11, d12, e20, e21, e22),
            _dot3(d20, d21, d22, e00, e01, e02),
            _dot3(d20, d21, d22, e10, e11, e12),
            _dot3(d20, d21, d22, e20, e21, e22),
        )
        vec[0], vec[1], vec[2] = v0, v1, v2
        if rotation_vector:
            nv = np.sqrt(vec[0] * vec[0] + vec[1] * vec[1] + vec[2] * vec[2])
            scale = 2.0 * np.arctan2(nv, w) / nv if nv > 1e-12 else 2.0
            for a in range(3):
                errors[i, 3 + a] = scale * vec[a]
        else:
            for a in range(3):
                errors[i, 3 + a] = vec[a]
    for d in range(6):
        acc = k0[d] * twist_now[d]
        for i in range(L):
            acc += K[i, d] * errors[i, d]
        target[d] = acc
    return max_dev, min_trace


@njit(cache=True, nogil=True)
def resolve_first_action(
    jac: np.ndarray,
    target: np.ndarray,
    q: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    velocity_limit: np.ndarray,
    dt: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool]:
    """J^+ = J^T (J J^T)^-1, the joint speed box of ``JointResolver.bounds`` and qd = J^+ x*,
    with whether qd lies in the box: the default resolver (W = I, no damping) in one call."""
    n = jac.shape[1]
    pinv = np.linalg.solve(jac @ jac.T, jac).T
    lo = np.empty(n)
    hi = np.empty(n)
    dq = pinv @ target
    inside = speed_box(dq, q, lower, upper, velocity_limit, dt, lo, hi)
    return pinv, lo, hi, dq, inside


@njit(cache=True, nogil=True, inline="always")
def speed_box(dq, q, lower, upper, velocity_limit, dt, lo, hi) -> bool:
    """The joint speed box of ``JointResolver.bounds`` (Eqs. 4.29-4.31, widened to hold 0)
    into ``lo`` and ``hi``; returns whether ``dq`` lies in it."""
    inside = True
    for i in range(q.shape[0]):
        a = (lower[i] - q[i]) / dt
        b = (upper[i] - q[i]) / dt
        lo_i = -velocity_limit[i] if -velocity_limit[i] > a else a
        hi_i = velocity_limit[i] if velocity_limit[i] < b else b
        lo[i] = lo_i if lo_i < 0.0 else 0.0
        hi[i] = hi_i if hi_i > 0.0 else 0.0
        if not (lo[i] <= dq[i] <= hi[i]):
            inside = False
    return inside


@njit(cache=True, nogil=True)
def weighted_gains(
    G: np.ndarray, Q: np.ndarray, dt: float, K: np.ndarray, k0: np.ndarray, S: np.ndarray
) -> None:
    """The gains of ``swell.control.peec.HorizonGains.build`` for (L, 6) weights G and Q, into
    ``K`` (L, 6), ``k0`` (6,) and ``S`` (6,): per DOF d the Hessian
    H_d = dt^2 T^T diag(G_d) T + D^T diag(Q_d) D (T lower-triangular ones, D the first
    difference), its Cholesky factor, and the first row r_d of H_d^-1 from two triangular
    solves; then K[:, d] = dt G_d (T r_d), k0_d = r_d[0] Q_d[0], S_d = 1 / r_d[0]. What a tick
    whose weights change (variance weighting) calls; the tests check it against ``build``."""
    L = G.shape[0]
    H = np.empty((L, L))
    C = np.empty((L, L))
    y = np.empty(L)
    r = np.empty(L)
    dt2 = dt * dt
    for d in range(6):
        # (T^T diag(g) T)_ij = sum_{l >= max(i, j)} g_l; (D^T diag(q) D) is tridiagonal
        tail = np.empty(L + 1)
        tail[L] = 0.0
        for m in range(L - 1, -1, -1):
            tail[m] = tail[m + 1] + G[m, d]
        for i in range(L):
            for j in range(L):
                H[i, j] = dt2 * tail[max(i, j)]
        for i in range(L):
            H[i, i] += Q[i, d] + (Q[i + 1, d] if i + 1 < L else 0.0)
            if i + 1 < L:
                H[i, i + 1] -= Q[i + 1, d]
                H[i + 1, i] -= Q[i + 1, d]
        for i in range(L):  # Cholesky H = C C^T
            for j in range(i + 1):
                acc = H[i, j]
                for m in range(j):
                    acc -= C[i, m] * C[j, m]
                C[i, j] = np.sqrt(acc) if i == j else acc / C[j, j]
        for i in range(L):  # C y = e_0
            acc = 1.0 if i == 0 else 0.0
            for m in range(i):
                acc -= C[i, m] * y[m]
            y[i] = acc / C[i, i]
        for i in range(L - 1, -1, -1):  # C^T r = y
            acc = y[i]
            for m in range(i + 1, L):
                acc -= C[m, i] * r[m]
            r[i] = acc / C[i, i]
        cumulative = 0.0
        for i in range(L):  # (T r)_i = sum_{m <= i} r_m
            cumulative += r[i]
            K[i, d] = dt * G[i, d] * cumulative
        k0[d] = r[0] * Q[0, d]
        S[d] = 1.0 / r[0]


@njit(cache=True, nogil=True, inline="always")
def scale_into_box(dq: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """``swell.control.redundancy.scale_to_limits`` in place: dq scaled uniformly into
    [lo, hi] (a box containing 0), returning the factor s in [0, 1] (1: inside already)."""
    n = dq.shape[0]
    inside = True
    for i in range(n):
        if not (dq[i] <= hi[i] and dq[i] >= lo[i]):
            inside = False
    if inside:
        return 1.0
    factor = 1.0
    for i in range(n):
        if dq[i] > hi[i]:
            r = (hi[i] if hi[i] > 0.0 else 0.0) / dq[i]
            factor = r if r < factor else factor
    for i in range(n):
        if dq[i] < lo[i]:
            r = (lo[i] if lo[i] < 0.0 else 0.0) / dq[i]
            factor = r if r < factor else factor
    factor = factor if factor > 0.0 else 0.0
    for i in range(n):
        dq[i] *= factor
    return factor


@njit(cache=True, nogil=True, inline="always")
def _finite(x: np.ndarray) -> bool:
    for i in range(x.shape[0]):
        if not np.isfinite(x[i]):
            return False
    return True
