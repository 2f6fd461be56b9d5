"""Compiled (numba) kernel for WLN's small-matrix arithmetic (Eq. 5.12), with its numpy form.

One tick of ``WLN.step`` after Pinocchio's terms and the PD law, in one call instead of about
fifteen numpy and LAPACK calls:

1. the manipulability w = sqrt(det(J J^T)) = prod(L_ii), L the Cholesky factor of J J^T (as
   ``swell.robots.model.manipulability``), and the damping lambda^2 = lambda_max^2 (1 - (w/w_0)^2)
   for w < w_0, else 0 (``Damping.lambda_squared``);
2. with A = M^-1: A J^T, G = J A J^T + lambda^2 I, Cholesky-factored (LU when G is not
   positive definite, as ``WeightedPseudoinverse``);
3. n0 = M^-1 (tau_c + tau_b) + gamma qd and qdd = J_W^+ (u + J n0) - n0, u = xdd - Jdot qd:
   Eq. 5.12, qdd = J_W^+ u - N_W n0 with N_W = I - J_W^+ J (``wln.wln_acceleration``).

``wln_tick`` is WLN's whole arithmetic after the PD law, in one call: u = R^T a_des - R^T a_drift
(``TorqueTerms.task_error``), ``wln_qdd``, then the computed torque and its checks
(``_torque_kernels.command_terms``, Eq. 5.8); ``wln_tick_numpy`` is its numpy form.

``wln_step`` is the whole tick from the terms on: the PD law of Eq. 5.20 (``_pd_kernel``) and
``wln_tick``, its results written into a (3, n) buffer (qdd, tau, dq + dt qdd; passing a buffer
costs less than returning arrays); ``wln_step_numpy`` is its numpy form. Its flag
``PD_OUTSIDE`` says the orientation error was beyond the kernel's log3 (120 degrees): nothing
was computed, and the caller takes the numpy PD law and ``wln_tick``.

``wln_qdd_numpy`` is the same in numpy and LAPACK (the pieces the general code is made of); the
tests check that the two agree to 1e-12 (the kernel's own Cholesky loop and triangular solves,
and its products summed in loops, ``resolution_small`` and ``matvec``, round differently from
LAPACK's and BLAS's in the last bits). Loops, not BLAS calls: on these 6 x 7 matrices, with the
caches cold as they are once a tick, the BLAS form of ``wln_qdd`` measured 6.0 us against 4.3
us (EJTM's kernel keeps its BLAS products: ``_ejtm_kernel._resolution``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from swell.control._pd_kernel import desired_from_terms, pd_acceleration_numpy
from swell.control._terms_kernels import world_pose_and_motion_numpy
from swell.control._torque_kernels import (
    OVER_LIMIT,
    QDD_NONFINITE,
    RESULT_NONFINITE,
    command_numpy,
    command_terms,
)
from swell.control.redundancy import Damping, WeightedPseudoinverse
from swell.robots.model import manipulability


@njit(cache=True, nogil=True)
def _cholesky(a: np.ndarray, out: np.ndarray) -> bool:
    """Lower Cholesky factor of the symmetric ``a`` into ``out``; False if not positive
    definite."""
    m = a.shape[0]
    for j in range(m):
        s = a[j, j]
        for k in range(j):
            s -= out[j, k] * out[j, k]
        if not s > 0.0:
            return False
        d = np.sqrt(s)
        out[j, j] = d
        for i in range(j + 1, m):
            s = a[i, j]
            for k in range(j):
                s -= out[i, k] * out[j, k]
            out[i, j] = s / d
        for i in range(j):
            out[i, j] = 0.0
    return True


@njit(cache=True, nogil=True)
def _cholesky_solve(factor: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """G^-1 rhs from G's lower Cholesky factor: L y = rhs, then L^T x = y."""
    m = rhs.shape[0]
    x = rhs.copy()
    for i in range(m):
        s = x[i]
        for k in range(i):
            s -= factor[i, k] * x[k]
        x[i] = s / factor[i, i]
    for i in range(m - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, m):
            s -= factor[k, i] * x[k]
        x[i] = s / factor[i, i]
    return x


@njit(cache=True, nogil=True)
def matvec(a: np.ndarray, x: np.ndarray) -> np.ndarray:
    """a x, each row's sum in index order (on these small matrices a loop costs less than a
    BLAS call, above all with cold caches, once a tick)."""
    out = np.empty(a.shape[0])
    for i in range(a.shape[0]):
        s = 0.0
        for k in range(a.shape[1]):
            s += a[i, k] * x[k]
        out[i] = s
    return out


@njit(cache=True, nogil=True)
def matvec_t(a: np.ndarray, x: np.ndarray) -> np.ndarray:
    """a^T x, each sum in index order."""
    out = np.empty(a.shape[1])
    for i in range(a.shape[1]):
        s = 0.0
        for k in range(a.shape[0]):
            s += a[k, i] * x[k]
        out[i] = s
    return out


@njit(cache=True, nogil=True)
def resolution_small(jac, weight_inv, threshold, max_damping, factor):
    """``_ejtm_kernel._resolution`` with its products in loops (WLN's and PJTM's kernels):
    (A J^T, G, lambda^2, G positive definite), G's Cholesky factor into
    ``factor`` when it is positive definite; J J^T and G symmetric by construction."""
    m, n = jac.shape
    lam2 = 0.0
    if threshold != 0.0:
        gram0 = np.empty((m, m))
        for i in range(m):
            for j in range(i + 1):
                s = 0.0
                for k in range(n):
                    s += jac[i, k] * jac[j, k]
                gram0[i, j] = s
                gram0[j, i] = s
        if _cholesky(gram0, factor):
            w = 1.0
            for i in range(m):
                w *= factor[i, i]
        else:
            w = np.sqrt(max(np.linalg.det(gram0), 0.0))
        if w < threshold:
            lam2 = max_damping**2 * (1.0 - (w / threshold) ** 2)
    aj = np.empty((n, m))
    for i in range(n):
        for j in range(m):
            s = 0.0
            for k in range(n):
                s += weight_inv[i, k] * jac[j, k]
            aj[i, j] = s
    gram = np.empty((m, m))
    for i in range(m):
        for j in range(i + 1):
            s = 0.0
            for k in range(n):
                s += jac[i, k] * aj[k, j]
            gram[i, j] = s
            gram[j, i] = s
        gram[i, i] += lam2
    return aj, gram, lam2, _cholesky(gram, factor)


@njit(cache=True, nogil=True)
def solve(factor, gram, definite, rhs):
    """G^-1 rhs: from the Cholesky factor, or by LU when G is not positive definite."""
    if definite:
        return _cholesky_solve(factor, rhs)
    return np.linalg.solve(gram, rhs)


@njit(cache=True, nogil=True)
def wln_qdd(jac, mass_inv, task, torque, dq, gamma, threshold, max_damping):
    """(qdd, lambda^2) of Eq. 5.12 (module docstring): ``jac`` J (m x n), ``mass_inv`` M^-1,
    ``task`` xdd - Jdot qd, ``torque`` tau_c + tau_b, ``dq`` qd, ``gamma`` the damping of this
    tick, ``threshold`` and ``max_damping`` w_0 and lambda_max (``Damping``; w_0 = 0: none)."""
    m = jac.shape[0]
    factor = np.zeros((m, m))
    aj, gram, lam2, definite = resolution_small(jac, mass_inv, threshold, max_damping, factor)
    n0 = matvec(mass_inv, torque) + gamma * dq
    y = solve(factor, gram, definite, task + matvec(jac, n0))
    return matvec(aj, y) - n0, lam2


@njit(cache=True, nogil=True)
def task_from_world(accel_world, R, drift_base):
    """u = blockdiag(R, R)^T a_des - R^T a_drift (``TorqueTerms.task_error``)."""
    task = np.empty(6)
    for k in range(2):
        for j in range(3):
            task[3 * k + j] = (
                accel_world[3 * k] * R[0, j]
                + accel_world[3 * k + 1] * R[1, j]
                + accel_world[3 * k + 2] * R[2, j]
            ) - drift_base[3 * k + j]
    return task


def wln_qdd_numpy(
    jac: np.ndarray,
    mass_inv: np.ndarray,
    task: np.ndarray,
    torque: np.ndarray,
    dq: np.ndarray,
    gamma: float,
    threshold: float,
    max_damping: float,
) -> tuple[np.ndarray, float]:
    """``wln_qdd`` in numpy and LAPACK: ``Damping``, ``WeightedPseudoinverse`` and Eq. 5.12's
    J_W^+ (u + J n0) - n0 (``wln.wln_acceleration``)."""
    lam2 = 0.0
    if threshold:
        lam2 = Damping(threshold, max_damping).lambda_squared(manipulability(jac))
    res = WeightedPseudoinverse(jac, mass_inv, lam2)
    n0 = mass_inv @ torque + gamma * dq
    return res.pinv(task + res.jac @ n0) - n0, lam2


_NO_EXTERNAL = np.empty(0)


@njit(cache=True, nogil=True)
def wln_tick(
    accel_world, R, drift_base, jac, mass_inv, mass, bias, gravity, dq, gamma, threshold,
    max_damping, dt, effort_limit,
):  # fmt: skip
    """(qdd, lambda^2, tau, dq + dt qdd, over-limit mask, flags) of one WLN tick from the PD
    law's world acceleration a_des (module docstring; ``flags`` as ``command_terms``)."""
    task = task_from_world(accel_world, R, drift_base)
    ddq, lam2 = wln_qdd(jac, mass_inv, task, bias, dq, gamma, threshold, max_damping)
    tau, predicted, over, flags = command_terms(
        mass, ddq, bias, gravity, _NO_EXTERNAL, dq, dt, effort_limit
    )
    return ddq, lam2, tau, predicted, over, flags


def wln_tick_numpy(
    accel_world, R, drift_base, jac, mass_inv, mass, bias, gravity, dq, gamma, threshold,
    max_damping, dt, effort_limit,
):  # fmt: skip
    """``wln_tick`` in numpy."""
    task = (accel_world.reshape(2, 3) @ R).reshape(6) - drift_base
    ddq, lam2 = wln_qdd_numpy(jac, mass_inv, task, bias, dq, gamma, threshold, max_damping)
    tau, predicted, over, flags = command_numpy(
        mass, ddq, bias, gravity, _NO_EXTERNAL, dq, dt, effort_limit
    )
    return ddq, lam2, tau, predicted, over, flags


PD_OUTSIDE = 8
"""Flag of ``wln_step`` (beside ``_torque_kernels``' bits): the PD kernel did not compute a_des."""


@njit(cache=True, nogil=True)
def command_into(mass, ddq, bias, gravity, dq, dt, effort_limit, out):
    """``_torque_kernels.command_terms`` without an external torque, into the rows of ``out``
    (qdd, tau, dq + dt qdd) and with M qdd summed in a loop (``matvec``): its flags."""
    n = ddq.shape[0]
    nonfinite = False
    for i in range(n):
        out[0, i] = ddq[i]
        if not np.isfinite(ddq[i]):
            nonfinite = True
    if nonfinite:
        return QDD_NONFINITE  # (out's other rows unspecified)
    flags = 0
    for i in range(n):
        s = 0.0
        for k in range(n):
            s += mass[i, k] * ddq[k]
        value = s + bias[i] + gravity[i]
        predicted = dq[i] + dt * ddq[i]
        out[1, i] = value
        out[2, i] = predicted
        if abs(value) > effort_limit[i]:
            flags |= OVER_LIMIT  # clipped by the caller: an infinite tau_i becomes the limit
        elif not np.isfinite(value):
            flags |= RESULT_NONFINITE
        if not np.isfinite(predicted):
            flags |= RESULT_NONFINITE
    return flags


@njit(cache=True, nogil=True)
def wln_step(
    T_base_ee, velocity, acceleration, p, pose_motion, ref_positions, ref_rotations, ref_twist,
    ref_acc, gains, R, jac, mass_inv, mass, bias, gravity, dq, gamma, threshold, max_damping,
    dt, effort_limit, out,
):  # fmt: skip
    """(lambda^2, flags) of one WLN tick: ``pose_motion`` filled from the terms' pose inputs
    (T_base_ee, the end-effector's base-aligned velocity and acceleration, p_world_base;
    ``world_pose_and_motion``), a_des of Eq. 5.20 from it, the gains (``PDGains.vector``) and
    the reference at t (row 0 of its poses; ``ref_acc`` empty: none), then ``wln_tick``; qdd,
    tau and dq + dt qdd into the rows of ``out``. ``flags`` as ``command_terms``, or
    ``PD_OUTSIDE`` alone (``out`` untouched, ``pose_motion`` filled)."""
    a_des = np.empty(6)
    if not desired_from_terms(
        R, p, T_base_ee, velocity, acceleration, pose_motion, ref_positions, ref_rotations,
        ref_twist, ref_acc, gains, a_des,
    ):  # fmt: skip
        return 0.0, PD_OUTSIDE
    motion = pose_motion[16:]
    task = task_from_world(a_des, R, motion[18:24])
    ddq, lam2 = wln_qdd(jac, mass_inv, task, bias, dq, gamma, threshold, max_damping)
    return lam2, command_into(mass, ddq, bias, gravity, dq, dt, effort_limit, out)


def wln_step_numpy(
    T_base_ee, velocity, acceleration, p, pose_motion, ref_positions, ref_rotations, ref_twist,
    ref_acc, gains, R, jac, mass_inv, mass, bias, gravity, dq, gamma, threshold, max_damping,
    dt, effort_limit, out,
):  # fmt: skip
    """``wln_step`` in numpy (``pd_acceleration_numpy``, ``wln_tick_numpy``)."""
    T_world_ee, motion = world_pose_and_motion_numpy(R, p, T_base_ee, velocity, acceleration)
    pose_motion[:16], pose_motion[16:] = T_world_ee.reshape(16), motion
    T_ee = T_world_ee
    a_des = pd_acceleration_numpy(
        T_ee, ref_positions[0], ref_rotations[0], ref_twist, ref_acc, motion[:6], gains[:6],
        gains[6:],
    )  # fmt: skip
    ddq, lam2, tau, predicted, _, flags = wln_tick_numpy(
        a_des, R, motion[18:24], jac, mass_inv, mass, bias, gravity, dq, gamma, threshold,
        max_damping, dt, effort_limit,
    )  # fmt: skip
    out[0], out[1], out[2] = ddq, tau, predicted
    return lam2, flags
