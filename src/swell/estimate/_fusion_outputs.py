"""The estimator's output kernel (numba): the filter's state and covariance at the newest IMU
sample as the flat array a :class:`~swell.estimate.state.BaseEstimate` is built from.

**Outputs** at the newest sample (or predicted to a later ``t`` with the newest readings held):
twist ``[v; R (omega - b_g)]``, linear acceleration ``R (f - b_a) + g``, angular acceleration
``R d(omega_B)/dt`` (for a constant bias, ``d/dt (R (omega_B - b_g)) = R d(omega_B)/dt`` because
``[w]x w = 0``) from a quadratic least-squares fit to the gyro samples of the last
``angular_acceleration_window`` seconds, evaluated at the newest sample. Covariances are first
order in the error state plus the sensor's per-sample white noise (``density^2 * rate``); the
angular acceleration's uses the fit's own residual when it exceeds the sensor noise.

See :mod:`swell.estimate._fusion_kernels` for the state layout and the equations; its numpy
form is in :mod:`swell.estimate._fusion_reference`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from swell.estimate._fusion_kernels import ERROR_SIZE
from swell.estimate._fusion_rotations import _neg_skew_of, _quat_to_rot
from swell.estimate.state import BaseEstimate

__all__ = ["OUT_SIZE", "as_estimate", "nominal_rate", "outputs"]
# ---------------------------------------------------------------------------- outputs


# Flat layout of :func:`outputs`' result: position (3), R (3 x 3, row-major), twist (6),
# acceleration (6), then the pose, twist and acceleration covariances (6 x 6 each, row-major).
OUT_POSITION = slice(0, 3)
OUT_ROTATION = slice(3, 12)
OUT_TWIST = slice(12, 18)
OUT_ACCELERATION = slice(18, 24)
OUT_POSE_COV = slice(24, 60)
OUT_TWIST_COV = slice(60, 96)
OUT_ACCELERATION_COV = slice(96, 132)
OUT_SIZE = 132


@njit(cache=True, nogil=True)
def nominal_rate(t: np.ndarray, lo: int, k: int) -> float:
    """The IMU rate (Hz) over the last 16 intervals before sample k (100 Hz with one sample)."""
    lo_r = max(lo, k - 16)
    if k <= lo_r:
        return 1.0 / 0.01
    return (k - lo_r) / (t[k] - t[lo_r])


@njit(cache=True, nogil=True)
def outputs(
    x: np.ndarray,
    P: np.ndarray,
    w: np.ndarray,
    f: np.ndarray,
    t: np.ndarray,
    w_buf: np.ndarray,
    lo: int,
    k: int,
    window: float,
    gyro_density: float,
    accel_density: float,
    gravity: np.ndarray,
    out: np.ndarray,
) -> None:
    """What :meth:`ImuFusion.estimate` reports, into ``out`` (``OUT_SIZE``, layout above): the
    equations of ``_fusion_reference.outputs_numpy``, for the state ``(x, P)``, the readings
    ``w``, ``f`` and the live samples ``t[lo:k + 1]``, ``w_buf[lo:k + 1]`` of the ring buffer.

    The gyro fit is solved in the normalised time ``s = tau / span`` (``span`` the window's
    length), whose normal matrix is well conditioned; the derivative and its variance are
    scaled back by ``1 / span`` and ``1 / span^2``.
    """
    q = np.empty(4)
    nq = np.sqrt(x[6] * x[6] + x[7] * x[7] + x[8] * x[8] + x[9] * x[9])
    for i in range(4):
        q[i] = x[6 + i] / nq
    R = np.empty((3, 3))
    _quat_to_rot(q, R)
    rate = nominal_rate(t, lo, k)
    wb = np.empty(3)
    fb = np.empty(3)
    for i in range(3):
        wb[i] = w[i] - x[13 + i]
        fb[i] = f[i] - x[10 + i]
    Rw = np.empty((3, 3))  # -[R wb]x
    Rf = np.empty((3, 3))  # -[R fb]x
    _neg_skew_of(R, wb, Rw)
    _neg_skew_of(R, fb, Rf)
    for i in range(3):
        out[i] = x[i]
        om = 0.0
        ac = 0.0
        for j in range(3):
            out[3 + 3 * i + j] = R[i, j]
            om += R[i, j] * wb[j]
            ac += R[i, j] * fb[j]
        out[12 + i] = x[3 + i]
        out[15 + i] = om
        out[18 + i] = ac + gravity[i]
    # twist [v; R (w - b_g)]: rows J2 = [0 0 Rw 0 -R] for the angular part; M = J2 P.
    M = np.empty((3, ERROR_SIZE))
    for i in range(3):
        for c in range(ERROR_SIZE):
            acc = 0.0
            for j in range(3):
                acc += Rw[i, j] * P[6 + j, c] - R[i, j] * P[12 + j, c]
            M[i, c] = acc
    tw = out[60:96]
    s2g = gyro_density * gyro_density * rate
    for i in range(3):
        for j in range(3):
            tw[6 * i + j] = P[3 + i, 3 + j]
            tw[6 * i + 3 + j] = M[j, 3 + i]
            tw[6 * (3 + i) + j] = M[i, 3 + j]
    for i in range(3):
        for j in range(i, 3):
            acc = 0.0
            for c in range(3):
                acc += M[i, 6 + c] * Rw[j, c] - M[i, 12 + c] * R[j, c]
            if i == j:
                acc += s2g
            tw[6 * (3 + i) + 3 + j] = acc
            tw[6 * (3 + j) + 3 + i] = acc
    # linear acceleration R (f - b_a) + g: J_a = [0 0 Rf -R 0]
    for i in range(3):
        for c in range(ERROR_SIZE):
            acc = 0.0
            for j in range(3):
                acc += Rf[i, j] * P[6 + j, c] - R[i, j] * P[9 + j, c]
            M[i, c] = acc
    ac6 = out[96:132]
    for i in range(36):
        ac6[i] = 0.0
    s2a = accel_density * accel_density * rate
    for i in range(3):
        for j in range(i, 3):
            acc = 0.0
            for c in range(3):
                acc += M[i, 6 + c] * Rf[j, c] - M[i, 9 + c] * R[j, c]
            if i == j:
                acc += s2a
            ac6[6 * i + j] = acc
            ac6[6 * j + i] = acc
    # angular acceleration: quadratic fit to the gyro over the window, at sample k
    t_k = t[k]
    lw = k  # the first sample at or after t_k - window
    while lw > lo and t[lw - 1] >= t_k - window:
        lw -= 1
    lw = min(lw, k - 3)
    if lw < lo:  # fewer than 4 gyro samples yet: unknown
        for i in range(3):
            out[21 + i] = 0.0
            ac6[6 * (3 + i) + 3 + i] = np.inf
    else:
        span = t_k - t[lw]
        G = np.zeros((3, 3))
        B = np.zeros((3, 3))
        for n in range(lw, k + 1):
            s = (t[n] - t_k) / span
            basis = (1.0, s, s * s)
            for a in range(3):
                for b in range(3):
                    G[a, b] += basis[a] * basis[b]
                for c in range(3):
                    B[a, c] += basis[a] * w_buf[n, c]
        # G^-1 by cofactors (G is symmetric positive definite and well conditioned)
        Gi = np.empty((3, 3))
        Gi[0, 0] = G[1, 1] * G[2, 2] - G[1, 2] * G[2, 1]
        Gi[0, 1] = G[0, 2] * G[2, 1] - G[0, 1] * G[2, 2]
        Gi[0, 2] = G[0, 1] * G[1, 2] - G[0, 2] * G[1, 1]
        Gi[1, 0] = G[1, 2] * G[2, 0] - G[1, 0] * G[2, 2]
        Gi[1, 1] = G[0, 0] * G[2, 2] - G[0, 2] * G[2, 0]
        Gi[1, 2] = G[0, 2] * G[1, 0] - G[0, 0] * G[1, 2]
        Gi[2, 0] = G[1, 0] * G[2, 1] - G[1, 1] * G[2, 0]
        Gi[2, 1] = G[0, 1] * G[2, 0] - G[0, 0] * G[2, 1]
        Gi[2, 2] = G[0, 0] * G[1, 1] - G[0, 1] * G[1, 0]
        det = G[0, 0] * Gi[0, 0] + G[0, 1] * Gi[1, 0] + G[0, 2] * Gi[2, 0]
        C = np.empty((3, 3))
        for a in range(3):
            for c in range(3):
                C[a, c] = (Gi[a, 0] * B[0, c] + Gi[a, 1] * B[1, c] + Gi[a, 2] * B[2, c]) / det
        dof = k + 1 - lw - 3
        ss = np.zeros(3)
        for n in range(lw, k + 1):
            s = (t[n] - t_k) / span
            for c in range(3):
                r = w_buf[n, c] - (C[0, c] + C[1, c] * s + C[2, c] * s * s)
                ss[c] += r * r
        g11 = Gi[1, 1] / det / (span * span)
        var = np.empty(3)
        d_b = np.empty(3)
        for c in range(3):
            var[c] = max(s2g, ss[c] / dof) * g11
            d_b[c] = C[1, c] / span
        alpha = np.empty(3)
        for i in range(3):
            acc = 0.0
            for j in range(3):
                acc += R[i, j] * d_b[j]
            alpha[i] = acc
            out[21 + i] = acc
        # R diag(var) R^T + J P_theta J^T with J = -[alpha]x
        J = np.empty((3, 3))
        J[0, 0], J[0, 1], J[0, 2] = 0.0, alpha[2], -alpha[1]
        J[1, 0], J[1, 1], J[1, 2] = -alpha[2], 0.0, alpha[0]
        J[2, 0], J[2, 1], J[2, 2] = alpha[1], -alpha[0], 0.0
        JP = np.empty((3, 3))
        for i in range(3):
            for c in range(3):
                JP[i, c] = J[i, 0] * P[6, 6 + c] + J[i, 1] * P[7, 6 + c] + J[i, 2] * P[8, 6 + c]
        for i in range(3):
            for j in range(i, 3):
                acc = 0.0
                for c in range(3):
                    acc += R[i, c] * var[c] * R[j, c] + JP[i, c] * J[j, c]
                ac6[6 * (3 + i) + 3 + j] = acc
                ac6[6 * (3 + j) + 3 + i] = acc
    pc = out[24:60]
    for i in range(6):
        a = i if i < 3 else i + 3
        for j in range(6):
            b = j if j < 3 else j + 3
            pc[6 * i + j] = P[a, b]


_POSITION_ONLY = (True, True, True, False, False, False)
_FULL_POSE = (True,) * 6


def as_estimate(t: float, out: np.ndarray, *, full_pose: bool) -> BaseEstimate:
    """The flat result of :func:`outputs` as a BaseEstimate at ``t`` whose arrays are read-only
    views of ``out`` (made read-only here); ``full_pose`` False marks the attitude as not
    measured (no attitude fix applied yet: position only)."""
    out.flags.writeable = False
    return BaseEstimate(
        t,
        out[OUT_POSITION],
        out[OUT_ROTATION].reshape(3, 3),
        out[OUT_TWIST],
        out[OUT_ACCELERATION],
        out[OUT_POSE_COV].reshape(6, 6),
        out[OUT_TWIST_COV].reshape(6, 6),
        out[OUT_ACCELERATION_COV].reshape(6, 6),
        _FULL_POSE if full_pose else _POSITION_ONLY,
    )
