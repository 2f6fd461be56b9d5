"""EJTM's weighting: joint-limit avoidance (Section 6.3.3, Eqs. 6.17-6.18) and massless virtual
joints (Section 6.4.2, Eqs. 6.23-6.24).

Joint limits (Eqs. 6.17, 6.18). W = M + D, D = diag(|dH/dq_i|) on the joints moving toward a limit
(Chan & Dubey's H, ``swell.control.redundancy.joint_limit_gradient``), else 0. "Moving toward a
limit" (Delta |dH/dq_i| > 0, Eq. 6.18) is read from the sign of

    d|dH/dq_i|/dt = sign(dH/dq_i) d2H/dq_i^2 qd_i,

so the weight needs no memory of the last tick and is exact at the first one (d2H/dq_i^2 by a
central difference of dH/dq_i, step 1e-6). The same rate gives dD/dt_ii on the active joints (the
active set held fixed over the tick).

``limit_penalty`` reads "toward" from a ``direction`` velocity (default qd) and, with ``ramp`` =
v_r > 0, replaces the switch by a continuous weight D_ii = s(v_i / v_r) f(|dH/dq_i|): s the
smoothstep 3x^2 - 2x^3 on [0, 1] (1 beyond), v_i = sign(dH/dq_i) direction_i the speed toward
the limit, f(u) = u for u >= GRADIENT_SMOOTHING and u y^2 (3 - 2y), y = u / GRADIENT_SMOOTHING,
below (C1 where the joint crosses mid-range); its rate s f'(u) d|dH/dq_i|/dt, s held over the
tick. Why EJTM needs this (the switch made its torque chatter) is in ``swell.control.ejtm``.

Virtual joints (Eqs. 6.23, 6.24). With massless virtual joints M is singular; Eq. 6.24 prints
W~^-1 = (W^-1 + M~^-1)^-1, which is the weight W~ itself (an inverse of a positive definite sum):
its inverse is

    W~^-1 = W_JL^-1 + M~^-1,    W_JL = diag(1 + |dH/dq_i| toward a limit, else 1),     (6.24)

with M~^-1 = blockdiag(M_R^-1, 0) (Eq. 6.23). W~^-1 is positive definite, so the virtual joints
take part in the null-space motion (with M~^-1 alone they never move: the WLN baseline on the
9-DOF blasting model is then the exact 6-DOF solution).

Time derivative of A = W^-1 (for Eq. 6.4): dA/dt = -A (dM/dt + dD/dt) A, dM/dt = C + C^T; with
virtual joints dA/dt = -W_JL^-1 dW_JL/dt W_JL^-1 + blockdiag(-M_R^-1 dM_R/dt M_R^-1, 0).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from scipy.linalg import lapack

CURVATURE_STEP = 1e-6
GRADIENT_SMOOTHING = 0.05  # |dH/dq_i| below which the continuous weighting rounds it (1/rad)


@njit(cache=True, nogil=True)
def _limit_penalty_kernel(q, dq, direction, lower, upper, h, ramp, penalty, rate):
    """``limit_penalty`` joint by joint, the arithmetic of ``joint_limit_gradient`` (at q - h,
    q, q + h) and of its central difference in the same order (the numpy form is some 25 calls
    on 7-vectors; the tests check the two bit for bit)."""
    for i in range(q.size):
        low, up = lower[i], upper[i]
        span = up - low
        if not np.isfinite(span):
            penalty[i] = 0.0
            rate[i] = 0.0
            continue
        grads = np.empty(3)
        for k in range(3):
            qi = q[i] + (-h, 0.0, h)[k]
            to_upper = max(up - qi, 1e-9)
            to_lower = max(qi - low, 1e-9)
            grads[k] = span**2 * (2 * qi - up - low) / (4 * to_upper**2 * to_lower**2)
        slope = np.sign(grads[1]) * ((grads[2] - grads[0]) / (2 * h))
        toward = slope * direction[i]
        if toward > 0 and ramp > 0:
            x = min(np.sign(grads[1]) * direction[i] / ramp, 1.0)
            s = x * x * (3.0 - 2.0 * x)  # activation: smoothstep of the speed toward
            u = abs(grads[1])
            f, df = u, 1.0  # |dH/dq_i|, made C1 at mid-range (|dH/dq_i| = 0)
            if u < GRADIENT_SMOOTHING:
                y = u / GRADIENT_SMOOTHING
                f = u * y * y * (3.0 - 2.0 * y)
                df = y * y * (9.0 - 8.0 * y)
            penalty[i] = s * f
            rate[i] = s * df * slope * dq[i]
        elif toward > 0:
            penalty[i] = abs(grads[1])
            rate[i] = slope * dq[i]
        else:
            penalty[i] = 0.0
            rate[i] = 0.0


def limit_penalty(
    q: np.ndarray,
    dq: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    direction: np.ndarray | None = None,
    ramp: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """(|dH/dq_i| on the joints moving toward a limit, else 0; its time derivative), Eqs.
    6.17-6.18 (module docstring). Joints with infinite limits get 0.

    "Moving toward a limit" is read from ``direction`` (default: ``dq``, the measured joint
    velocity, Eq. 6.18 as printed); the rate d|dH/dq_i|/dt on the active joints is always that
    of ``dq``. EJTM passes the velocity Eq. 6.3 plans without the weighting (see
    ``swell.control.ejtm``, "Joint-limit direction")."""
    n = q.size
    penalty, rate = np.empty(n), np.empty(n)
    direction = dq if direction is None else direction
    _limit_penalty_kernel(q, dq, direction, lower, upper, CURVATURE_STEP, ramp, penalty, rate)
    return penalty, rate


def weight_inverse(
    mass: np.ndarray,
    mass_inv: np.ndarray,
    penalty: np.ndarray,
    virtual: np.ndarray,
) -> np.ndarray:
    """A = W^-1 of Eqs. 6.17-6.18 (W = M + diag(penalty)) or of Eq. 6.24 with virtual joints
    (W~^-1 = diag(1 + penalty)^-1 + M~^-1). ``penalty`` is |dH/dq_i| on joints moving toward a
    limit, else 0 (``limit_penalty``)."""
    if np.any(virtual):
        return np.diag(1.0 / (1.0 + penalty)) + mass_inv
    if not np.any(penalty):
        return mass_inv
    weight = mass + np.diag(penalty)
    factor, info = lapack.dpotrf(weight)  # W is positive definite: invert by its Cholesky factor
    if info:
        return np.linalg.inv(weight)
    return lapack.dpotrs(factor, np.eye(weight.shape[0]))[0]


def weight_inverse_rate(
    weight_inv: np.ndarray,
    mass_inv: np.ndarray,
    mass_dot: np.ndarray,
    penalty: np.ndarray,
    penalty_rate: np.ndarray,
    virtual: np.ndarray,
) -> np.ndarray:
    """dA/dt for A = ``weight_inverse(...)`` (module docstring), n x n."""
    if np.any(virtual):
        a_dot = -mass_inv @ mass_dot @ mass_inv  # zero on the virtual block, as M~^-1 is
        return a_dot + np.diag(-penalty_rate / (1.0 + penalty) ** 2)
    return -weight_inv @ (mass_dot + np.diag(penalty_rate)) @ weight_inv
