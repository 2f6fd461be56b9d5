"""The numpy forms of the estimator's compiled kernels (``swell.estimate._fusion_kernels`` and
``_fusion_outputs``): the same arithmetic written plainly, with scipy rotations and dense block
matrices, which the tests compare the kernels with (states to 1e-12, covariances to 1e-10) and
which document the math step by step. Not used at run time.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from swell.estimate._fusion_kernels import ERROR_SIZE

__all__ = ["fix_update_numpy", "outputs_numpy", "propagate_numpy"]


def _rotation_numpy(q: np.ndarray) -> np.ndarray:
    return Rotation.from_quat(q).as_matrix()


def _skew(a: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def propagate_numpy(
    x0: np.ndarray,
    P0: np.ndarray,
    w0: np.ndarray,
    f0: np.ndarray,
    w1: np.ndarray,
    f1: np.ndarray,
    dt: float,
    noise: np.ndarray,
    gravity: np.ndarray,
    outage: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """The numpy form of :func:`propagate` (scipy rotations, dense block matrices); returns
    ``(x1, P1)``."""
    p0, v0, q0, ba, bg = x0[0:3], x0[3:6], x0[6:10], x0[10:13], x0[13:16]
    R0 = _rotation_numpy(q0)
    rot1 = Rotation.from_quat(q0) * Rotation.from_rotvec((0.5 * (w0 + w1) - bg) * dt)
    R1 = rot1.as_matrix()
    fb0, fb1 = f0 - ba, f1 - ba
    a0 = R0 @ fb0 + gravity
    a1 = R1 @ fb1 + gravity
    x1 = np.concatenate(
        [
            p0 + v0 * dt + (a0 / 3 + a1 / 6) * dt**2,
            v0 + 0.5 * (a0 + a1) * dt,
            rot1.as_quat(),
            ba,
            bg,
        ]
    )
    if np.dot(x1[6:10], q0) < 0:  # same hemisphere as the kernel's product
        x1[6:10] *= -1
    I3, Z3 = np.eye(3), np.zeros((3, 3))
    A0, A1 = -_skew(R0 @ fb0), -_skew(R1 @ fb1)
    # d(theta1)/d(x), d(a0)/d(x), d(a1)/d(x) as 3 x 15 rows, then compose.
    dth1 = np.hstack([Z3, Z3, I3, Z3, -R1 * dt])
    da0 = np.hstack([Z3, Z3, A0, -R0, Z3])
    da1 = A1 @ dth1 + np.hstack([Z3, Z3, Z3, -R1, Z3])
    dv0 = np.hstack([Z3, I3, Z3, Z3, Z3])
    dp0 = np.hstack([I3, Z3, Z3, Z3, Z3])
    dv1 = dv0 + 0.5 * dt * (da0 + da1)
    dp1 = dp0 + dt * dv0 + dt**2 * (da0 / 3 + da1 / 6)
    bias_rows = np.hstack([np.zeros((6, 9)), np.eye(6)])
    F = np.vstack([dp1, dv1, dth1, bias_rows])
    sg, sa, sbg, sba = noise[:4]
    Q = np.zeros((ERROR_SIZE, ERROR_SIZE))
    Q[0:6, 0:6] = np.kron(np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]]) * sa, I3)
    Q[6:9, 6:9] = sg * dt * I3
    Q[9:12, 9:12] = sba * dt * I3
    Q[12:15, 12:15] = sbg * dt * I3
    if outage or dt > noise[4]:  # an interval without IMU readings: the unmeasured motion
        var_a, var_w = noise[5], noise[6]
        Q[0:6, 0:6] += np.kron(np.array([[dt**4 / 4, dt**3 / 2], [dt**3 / 2, dt**2]]) * var_a, I3)
        Q[6:9, 6:9] += var_w * dt**2 * I3
    return x1, F @ P0 @ F.T + Q


def fix_update_numpy(
    x: np.ndarray,
    P: np.ndarray,
    z_p: np.ndarray,
    q_z: np.ndarray | None,
    V: np.ndarray,
    gate: float,
) -> tuple[np.ndarray, np.ndarray, float]:
    """The numpy form of :func:`fix_update`; returns ``(x, P, nis)`` (new arrays)."""
    x = x.copy()
    P = P.copy()
    rows = [0, 1, 2] if q_z is None else [0, 1, 2, 6, 7, 8]
    H = np.zeros((len(rows), ERROR_SIZE))
    H[np.arange(len(rows)), rows] = 1.0
    r = z_p - x[0:3]
    rot = Rotation.from_quat(x[6:10])
    if q_z is not None:
        r = np.concatenate([r, (Rotation.from_quat(q_z) * rot.inv()).as_rotvec()])
    S = H @ P @ H.T + V
    nis = float(r @ np.linalg.solve(S, r))
    if not nis <= gate:
        return x, P, nis
    K = P @ H.T @ np.linalg.inv(S)  # App. A Eq. (4)
    dx = K @ r  # Eq. (5)
    IKH = np.eye(ERROR_SIZE) - K @ H
    P = IKH @ P @ IKH.T + K @ V @ K.T  # Eq. (6), Joseph form
    x[0:6] += dx[0:6]
    x[10:16] += dx[9:15]
    q = (Rotation.from_rotvec(dx[6:9]) * rot).as_quat()
    x[6:10] = q if np.dot(q, x[6:10]) >= 0 else -q
    G = np.eye(ERROR_SIZE)
    G[6:9, 6:9] += 0.5 * _skew(dx[6:9])
    P = G @ P @ G.T
    return x, 0.5 * (P + P.T), nis


def outputs_numpy(
    x: np.ndarray,
    P: np.ndarray,
    w: np.ndarray,
    f: np.ndarray,
    t_hist: np.ndarray,
    w_hist: np.ndarray,
    window: float,
    gyro_density: float,
    accel_density: float,
    gravity: np.ndarray,
) -> tuple[np.ndarray, ...]:
    """The numpy form of :func:`outputs`: what :meth:`ImuFusion.estimate` reports for the state
    ``(x, P)`` with the readings ``w``, ``f`` (held from the newest sample), given the live gyro
    samples ``t_hist`` (N,), ``w_hist`` (N, 3) (oldest first, the newest sample last).

    Returns ``(position, R, twist, acceleration, pose_cov, twist_cov, acceleration_cov)``:
    twist ``[v; R (w - b_g)]``, acceleration ``[R (f - b_a) + g; R d(omega_B)/dt]`` with
    ``d(omega_B)/dt`` from a quadratic least-squares fit to the samples of the last ``window``
    seconds (at least 4; fewer give an infinite variance), covariances first order in the error
    state plus the per-sample white noise ``density^2 * rate`` (``rate`` from the last 16
    intervals; 100 Hz with one sample).
    """
    R = _rotation_numpy(x[6:10] / np.linalg.norm(x[6:10]))
    n = t_hist.size
    k = n - 1
    lo_rate = max(0, k - 16)
    rate = 1.0 / 0.01 if k <= lo_rate else float((k - lo_rate) / (t_hist[k] - t_hist[lo_rate]))
    wb = w - x[13:16]
    fb = f - x[10:13]
    omega = R @ wb
    accel = R @ fb + gravity
    # twist [v; R (w - b_g)]: d = [dv; -[R wb]x dtheta - R db_g - R n_g]
    J_tw = np.zeros((6, ERROR_SIZE))
    J_tw[0:3, 3:6] = np.eye(3)
    J_tw[3:6, 6:9] = -_skew(omega)
    J_tw[3:6, 12:15] = -R
    tw_cov = J_tw @ P @ J_tw.T
    tw_cov[3:6, 3:6] += np.eye(3) * gyro_density**2 * rate
    # acceleration [R (f - b_a) + g; alpha]
    J_a = np.zeros((3, ERROR_SIZE))
    J_a[:, 6:9] = -_skew(R @ fb)
    J_a[:, 9:12] = -R
    acc_cov = np.zeros((6, 6))
    acc_cov[0:3, 0:3] = J_a @ P @ J_a.T + np.eye(3) * accel_density**2 * rate
    # d(omega_B)/dt: quadratic fit over the window, evaluated at the newest sample
    lo = min(int(np.searchsorted(t_hist, t_hist[k] - window)), k - 3)
    if lo < 0:  # fewer than 4 gyro samples yet: unknown
        alpha = np.zeros(3)
        acc_cov[3:6, 3:6] = np.diag(np.full(3, np.inf))
    else:
        tau = t_hist[lo:] - t_hist[k]
        X = np.column_stack([np.ones_like(tau), tau, tau * tau])
        Y = w_hist[lo:]
        XtX_inv = np.linalg.inv(X.T @ X)
        coef = XtX_inv @ (X.T @ Y)
        dof = tau.size - 3
        resid = Y - X @ coef
        s2_sensor = gyro_density**2 * rate
        s2 = np.maximum(s2_sensor, (resid * resid).sum(axis=0) / dof) if dof > 0 else np.inf
        alpha = R @ coef[1]
        J_al = -_skew(alpha)
        acc_cov[3:6, 3:6] = R @ np.diag(s2 * XtX_inv[1, 1]) @ R.T + J_al @ P[6:9, 6:9] @ J_al.T
    pose_cov = P[np.ix_([0, 1, 2, 6, 7, 8], [0, 1, 2, 6, 7, 8])]
    return (
        x[0:3].copy(),
        R,
        np.concatenate([x[3:6], omega]),
        np.concatenate([accel, alpha]),
        pose_cov,
        tw_cov,
        acc_cov,
    )
