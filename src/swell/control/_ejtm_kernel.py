"""Compiled (numba) kernel for EJTM's arithmetic after Pinocchio and the PD law (Eqs. 6.1-6.4,
6.7-6.11, 6.15-6.18, 6.23-6.25), with its numpy form.

``ejtm_tick``, in one call (``EJTM.step``'s arithmetic once J, Jdot, M, M^-1, Pinocchio's
Coriolis matrix C, the biases and the acting frame's Jacobian are known; ``swell.control.ejtm``
derives each step):

0. J^T R w and grad c from the acting frame's Jacobian alone (``_ejtm_wrench.wrench_terms``)
   and dM/dt = C + C^T (``pjtm.mass_matrix_derivative``);
1. u = R^T a_des - R^T a_drift (``TorqueTerms.task_error``); A_0 = W_0^-1 with no joint-limit
   penalty (M^-1, or I + M~^-1 with virtual joints, Eq. 6.24), lambda^2, A_0 J^T and
   G_0 = J A_0 J^T + lambda^2 I (its own ``_resolution``: the damping and products, BLAS);
2. the direction that decides "toward a limit" (Eq. 6.18): with ``planned``,
   J_0^+ (J qd) - alpha N_0 (A_0 grad c), else qd; the penalty D and its rate
   (``joint_limits._limit_penalty_kernel``);
3. A = W^-1 (Eqs. 6.17-6.18, 6.24: (M + D)^-1 by its Cholesky factor, or
   diag(1 + D)^-1 + M~^-1) and dA/dt = -A (dM/dt + dD/dt) A (with virtual joints
   -M~^-1 dM/dt M~^-1 - diag(dD/dt / (1 + D)^2)), ``joint_limits.weight_inverse(_rate)``;
   G refactored only when D is not zero;
4. qd_r = -alpha A grad c (Eq. 6.11), the anchor (1 - b) N_W qd + b qd_r(t - dt) (N_W qd at the
   first tick), qdd_r = (qd_r - anchor) / dt + beta M^-1 (Delta tau_g - tau_c - tau_b - J^T R w)
   - gamma qd (Eqs. 6.15-6.16, 6.25);
5. qdd of Eq. 6.4 as ``redundancy.resolve_acceleration`` computes it with a general dA/dt:
   y = G^-1 J (qd - qd_r), s = qdd_r + dA/dt J^T y + A Jdot^T y, qdd = s + A J^T G^-1 (u - J s);
   and the computed torque with its checks (``_torque_kernels.command_terms``, Eq. 6.1).

Why LAPACK here and not ``_wln_kernel``'s Cholesky loop: EJTM's backward difference divides
N_W qd by dt and dA/dt multiplies A twice, so a last-bit difference in G^-1 or W^-1 reached
1.2e-12 in qdd on the recorded ticks (``tests/test_speed_equivalence.py``, tolerance 1e-12). G and
W are therefore factored and solved by the same LAPACK routines (dpotrf, dpotrs, called through
``scipy.linalg.cython_lapack``), on the same triangle in the same storage, as
``WeightedPseudoinverse`` and ``joint_limits.weight_inverse``: the kernel then agrees with the
numpy form bit for bit on those ticks. (LAPACK is linked by symbol, as numba's own ``np.linalg`` is,
so the kernel is cached on disk like the others.) For the same reason the products stay numba's
BLAS calls, as numpy's: written as loops they summed in another order and the replay's
deviation grew from 1.7e-13 to 5.8e-13 for about 1 us a tick.

``ejtm_tick_numpy`` is the same from the numpy pieces (``weight_inverse``, ``limit_penalty``,
``WeightedPseudoinverse``, ``resolve_acceleration``, ``command_numpy``); the tests check that the
two agree to 1e-12.

``ejtm_step`` is ``EJTM.step``'s compiled call: the terms' world pose and motion
(``_terms_kernels.world_pose_and_motion``) and the PD law of Eq. 5.20
(``_pd_kernel.pd_acceleration``, as ``_pjtm_kernel.pjtm_step``) before ``ejtm_tick``, with the
controller's constants packed once into two arrays (``pack_limits``, ``pack_settings``): one
call of 29 arguments in place of the PD law's call (9) and ``ejtm_tick``'s (35), each argument
costing its unboxing. ``ejtm_step_numpy``
is its numpy form (``pd_acceleration_numpy``, ``ejtm_tick_numpy``); the tests check them against
each other and against ``ejtm_tick`` bit for bit.
"""

from __future__ import annotations

import llvmlite.binding as llvm
import numpy as np
from numba import njit, types
from numba.extending import get_cython_function_address

from swell.control._ejtm_wrench import wrench_terms, wrench_terms_numpy
from swell.control._pd_kernel import desired_from_terms, pd_acceleration_numpy
from swell.control._terms_kernels import world_pose_and_motion_numpy
from swell.control._torque_kernels import command_numpy, command_terms
from swell.control._wln_kernel import PD_OUTSIDE, _cholesky, task_from_world
from swell.control.joint_limits import (
    CURVATURE_STEP,
    _limit_penalty_kernel,
    limit_penalty,
    weight_inverse,
    weight_inverse_rate,
)
from swell.control.redundancy import Damping, WeightedPseudoinverse, resolve_acceleration
from swell.robots.model import manipulability


def _lapack(name: str, arguments: int):
    """LAPACK's ``name`` from ``scipy.linalg.cython_lapack`` as a symbol the compiled code links
    to (as numba's own ``np.linalg`` reaches LAPACK), so the kernels stay in numba's disk cache;
    every argument a pointer (Fortran calling convention)."""
    symbol = f"swell_ejtm_{name}"
    llvm.add_symbol(symbol, get_cython_function_address("scipy.linalg.cython_lapack", name))
    return types.ExternalFunction(symbol, types.void(*(types.voidptr,) * arguments))


_dpotrf = _lapack("dpotrf", 5)
_dpotrs = _lapack("dpotrs", 8)
_UPPER = np.array([ord("U")], dtype=np.int8)


@njit(cache=True, nogil=True)
def _factor(gram, ints):
    """(G's Cholesky factor as LAPACK's dpotrf stores it, G positive definite): the routine,
    storage and triangle of ``scipy.linalg.lapack.dpotrf`` behind ``WeightedPseudoinverse``
    (the upper triangle of G in Fortran order; G = J A J^T is symmetric only up to rounding), so
    the solves round as the numpy form's. ``ints``: LAPACK's integer arguments (``_ints``)."""
    factor = gram.T.copy()  # C storage of G^T: Fortran storage of G
    ints[0] = gram.shape[0]
    _dpotrf(_UPPER.ctypes, ints.ctypes, factor.ctypes, ints.ctypes, ints[2:].ctypes)
    return factor, ints[2] == 0


@njit(cache=True, nogil=True)
def _solve(factor, gram, definite, rhs, ints):
    """G^-1 rhs by LAPACK's dpotrs on ``_factor``'s factor, in place of ``rhs`` (a temporary
    of the caller's), or by LU when G is not positive definite (``WeightedPseudoinverse.solve``)."""
    if not definite:
        return np.linalg.solve(gram, rhs)
    ints[0], ints[1] = gram.shape[0], 1
    _dpotrs(_UPPER.ctypes, ints.ctypes, ints[1:].ctypes, factor.ctypes, ints.ctypes, rhs.ctypes,
            ints.ctypes, ints[2:].ctypes)  # fmt: skip
    return rhs


@njit(cache=True, nogil=True)
def _ints():
    """The integer arguments of the LAPACK calls, one buffer a tick: [size, columns, info]."""
    return np.zeros(3, dtype=np.int32)


@njit(cache=True, nogil=True)
def _resolution(jac, weight_inv, threshold, max_damping):
    """(A J^T, G = J A J^T + lambda^2 I, lambda^2): the products (BLAS) and the damping
    (Yoshikawa's w from the Cholesky factor of J J^T, ``Damping.lambda_squared``),
    without its factor of G, which ``_factor`` takes by LAPACK."""
    m = jac.shape[0]
    lam2 = 0.0
    if threshold != 0.0:
        gram0 = jac @ jac.T
        factor = np.empty((m, m))
        if _cholesky(gram0, factor):
            w = 1.0
            for i in range(m):
                w *= factor[i, i]
        else:
            w = np.sqrt(max(np.linalg.det(gram0), 0.0))
        if w < threshold:
            lam2 = max_damping**2 * (1.0 - (w / threshold) ** 2)
    aj = weight_inv @ jac.T
    gram = jac @ aj
    if lam2:
        for i in range(m):
            gram[i, i] += lam2
    return aj, gram, lam2


@njit(cache=True, nogil=True)
def _weight_inverse(mass, mass_inv, penalty, has_virtual, ints):
    """A = W^-1 (step 3 of the module docstring; ``joint_limits.weight_inverse``)."""
    n = mass.shape[0]
    if has_virtual:
        a = mass_inv.copy()
        for i in range(n):
            a[i, i] = 1.0 / (1.0 + penalty[i]) + mass_inv[i, i]
        return a
    if not np.any(penalty):
        return mass_inv
    weight = mass.copy()
    for i in range(n):
        weight[i, i] += penalty[i]
    factor, definite = _factor(weight, ints)
    if not definite:  # numba's inverse is in Fortran order: C order, as the other branches
        return np.ascontiguousarray(np.linalg.inv(weight))
    inverse = np.eye(n)  # dpotrs on the identity, in Fortran order, as the numpy form's
    ints[0] = ints[1] = n
    _dpotrs(_UPPER.ctypes, ints.ctypes, ints[1:].ctypes, factor.ctypes, ints.ctypes,
            inverse.ctypes, ints.ctypes, ints[2:].ctypes)  # fmt: skip
    return inverse.T.copy()


@njit(cache=True, nogil=True)
def _weight_inverse_rate(a, mass_inv, mass_dot, penalty, rate, has_virtual):
    """dA/dt (step 3 of the module docstring; ``joint_limits.weight_inverse_rate``)."""
    n = a.shape[0]
    if has_virtual:
        a_dot = -mass_inv @ mass_dot @ mass_inv
        for i in range(n):
            a_dot[i, i] += -rate[i] / (1.0 + penalty[i]) ** 2
        return a_dot
    inner = mass_dot.copy()
    for i in range(n):
        inner[i, i] += rate[i]
    return -a @ inner @ a


@njit(cache=True, nogil=True)
def ejtm_tick(
    accel_world, R, drift_base, jac, jac_dot, mass_inv, mass, coriolis, bias, gravity,
    delta_tau_g, wrench_jac, wrench, wrench_rotation, torque_weight, local_wrench, dq, positions,
    lower, upper, has_virtual, joint_limits, planned, ramp, alpha, beta, gamma, anchor_weight,
    previous, first, threshold, max_damping, dt, effort_limit, out,
):  # fmt: skip
    """(lambda^2, flags) of one EJTM tick (module docstring), its vectors into the rows of
    ``out`` (5 x n: qdd, tau, dq + dt qdd, qd_r, D; one buffer rather than five arrays back);
    ``previous`` is qd_r(t - dt), unread when ``first``; ``flags`` as
    ``_torque_kernels.command_terms``' (the joints beyond their limit are |tau_i| > limit_i)."""
    n, m = dq.shape[0], jac.shape[0]
    external, grad = np.empty(n), np.empty(n)
    wrench_terms(wrench_jac, wrench, wrench_rotation, torque_weight, local_wrench, external,
                 grad)  # fmt: skip
    mass_dot = coriolis + coriolis.T  # dM/dt = C + C^T (``pjtm.mass_matrix_derivative``)
    ints = _ints()
    task = task_from_world(accel_world, R, drift_base)
    zero = np.zeros(n)
    a0 = _weight_inverse(mass, mass_inv, zero, has_virtual, ints)
    aj0, gram0, lam2 = _resolution(jac, a0, threshold, max_damping)
    factor0, definite0 = _factor(gram0, ints)
    penalty, rate = np.zeros(n), np.zeros(n)
    jac_dq = jac @ dq  # J qd: the planned direction solves a copy, the anchor solves it
    if joint_limits:
        direction = dq
        if planned:
            v = a0 @ grad
            null_v = v - aj0 @ _solve(factor0, gram0, definite0, jac @ v, ints)
            direction = (
                aj0 @ _solve(factor0, gram0, definite0, jac_dq.copy(), ints) - alpha * null_v
            )
        _limit_penalty_kernel(positions, dq, direction, lower, upper, CURVATURE_STEP, ramp,
                              penalty, rate)  # fmt: skip
    a = _weight_inverse(mass, mass_inv, penalty, has_virtual, ints)
    a_dot = _weight_inverse_rate(a, mass_inv, mass_dot, penalty, rate, has_virtual)
    aj, gram, definite, factor = aj0, gram0, definite0, factor0
    if np.any(penalty):
        aj = a @ jac.T
        gram = jac @ aj
        for i in range(m):
            gram[i, i] += lam2
        factor, definite = _factor(gram, ints)
    dq_r = -alpha * (a @ grad)
    local = mass_inv @ (delta_tau_g - bias - external)
    if anchor_weight == 1.0 and not first:
        anchor = previous
    else:
        anchor = dq - aj @ _solve(factor, gram, definite, jac_dq, ints)
        if anchor_weight != 0.0 and not first:
            anchor = (1.0 - anchor_weight) * anchor + anchor_weight * previous
    ddq_r = (dq_r - anchor) / dt + beta * local - gamma * dq
    y = _solve(factor, gram, definite, jac @ (dq - dq_r), ints)
    s = ddq_r + a_dot @ (jac.T @ y) + a @ (jac_dot.T @ y)
    ddq = s + aj @ _solve(factor, gram, definite, task - jac @ s, ints)
    tau, predicted, _, flags = command_terms(
        mass, ddq, bias, gravity, external, dq, dt, effort_limit
    )
    out[0], out[1], out[2], out[3], out[4] = ddq, tau, predicted, dq_r, penalty
    return lam2, flags


def ejtm_tick_numpy(
    accel_world, R, drift_base, jac, jac_dot, mass_inv, mass, coriolis, bias, gravity,
    delta_tau_g, wrench_jac, wrench, wrench_rotation, torque_weight, local_wrench, dq, positions,
    lower, upper, has_virtual, joint_limits, planned, ramp, alpha, beta, gamma, anchor_weight,
    previous, first, threshold, max_damping, dt, effort_limit, out,
):  # fmt: skip
    """``ejtm_tick`` from the numpy pieces ``EJTM.step`` is made of."""
    n = dq.shape[0]
    external, _, grad = wrench_terms_numpy(
        wrench_jac, wrench, wrench_rotation, torque_weight, local_wrench
    )
    mass_dot = coriolis + coriolis.T
    virtual = np.full(n, bool(has_virtual))
    task = (accel_world.reshape(2, 3) @ R).reshape(6) - drift_base
    lam2 = 0.0
    if threshold:
        lam2 = Damping(threshold, max_damping).lambda_squared(manipulability(jac))
    a0 = weight_inverse(mass, mass_inv, np.zeros(n), virtual)
    res0 = WeightedPseudoinverse(jac, a0, lam2)
    penalty, rate = np.zeros(n), np.zeros(n)
    if joint_limits:
        direction = None
        if planned:
            direction = res0.pinv(jac @ dq) - alpha * res0.null(a0 @ grad)
        penalty, rate = limit_penalty(positions, dq, lower, upper, direction, ramp)
    a = weight_inverse(mass, mass_inv, penalty, virtual)
    a_dot = weight_inverse_rate(a, mass_inv, mass_dot, penalty, rate, virtual)
    res = res0 if not np.any(penalty) else WeightedPseudoinverse(jac, a, lam2)
    dq_r = -alpha * (a @ grad)
    local = mass_inv @ (delta_tau_g - bias - external)
    b = anchor_weight
    if first or b == 0.0:
        anchor = res.null(dq)
    elif b == 1.0:
        anchor = previous
    else:
        anchor = (1.0 - b) * res.null(dq) + b * previous
    ddq_r = (dq_r - anchor) / dt + beta * local - gamma * dq
    ddq = resolve_acceleration(res, task, jac_dot, a, dq, dq_r, ddq_r, weight_inv_dot=a_dot)
    tau, predicted, _, flags = command_numpy(
        mass, ddq, bias, gravity, external, dq, dt, effort_limit
    )
    out[:] = ddq, tau, predicted, dq_r, penalty
    return lam2, flags


def pack_limits(torque_weight, lower, upper, effort_limit):
    """The per-joint constants of ``ejtm_step`` in one (4, n) array: diag(G), the lower and upper
    joint limits, the effort limit (built once per controller)."""
    return np.ascontiguousarray(np.stack((torque_weight, lower, upper, effort_limit)), float)


def pack_settings(wrench, local_wrench, has_virtual, joint_limits, planned, ramp, alpha, beta,
                  anchor_weight, threshold, max_damping, dt):  # fmt: skip
    """The other constants of ``ejtm_step`` in one (17,) array: w (6,), the four switches as
    0 / 1, then v_r, alpha, beta, b, w_0, lambda_max, dt (``ejtm_tick``'s arguments)."""
    switches = (local_wrench, has_virtual, joint_limits, planned)
    scalars = (ramp, alpha, beta, anchor_weight, threshold, max_damping, dt)
    return np.concatenate((np.asarray(wrench, float), np.array(switches, float), scalars))


@njit(cache=True, nogil=True)
def ejtm_step(
    T_base_ee, velocity, acceleration, p, pose_motion, ref_positions, ref_rotations, ref_twist,
    ref_acc, gains, R, jac, jac_dot, mass_inv, mass, coriolis, bias, gravity, delta_tau_g,
    wrench_jac, wrench_rotation, dq, positions, previous, first, gamma, limits, settings, out,
):  # fmt: skip
    """(lambda^2, flags) of one EJTM tick: ``pose_motion`` filled from the terms' pose inputs,
    a_des of Eq. 5.20 from it, the gain vector and the reference at t (``ref_acc`` empty: none),
    then ``ejtm_tick`` on ``limits`` and ``settings`` (``pack_limits``, ``pack_settings``),
    ``out`` as its. ``flags`` as ``ejtm_tick``'s, or ``PD_OUTSIDE`` alone (an orientation error
    beyond the kernel's log3: ``out`` untouched, ``pose_motion`` filled)."""
    a_des = np.empty(6)
    if not desired_from_terms(
        R, p, T_base_ee, velocity, acceleration, pose_motion, ref_positions, ref_rotations,
        ref_twist, ref_acc, gains, a_des,
    ):  # fmt: skip
        return 0.0, PD_OUTSIDE
    motion = pose_motion[16:]
    s = settings
    return ejtm_tick(
        a_des, R, motion[18:24], jac, jac_dot, mass_inv, mass, coriolis, bias, gravity,
        delta_tau_g, wrench_jac, s[:6], wrench_rotation, limits[0], s[6] != 0.0, dq, positions,
        limits[1], limits[2], s[7] != 0.0, s[8] != 0.0, s[9] != 0.0, s[10], s[11], s[12], gamma,
        s[13], previous, first, s[14], s[15], s[16], limits[3], out,
    )  # fmt: skip


def ejtm_step_numpy(
    T_base_ee, velocity, acceleration, p, pose_motion, ref_positions, ref_rotations, ref_twist,
    ref_acc, gains, R, jac, jac_dot, mass_inv, mass, coriolis, bias, gravity, delta_tau_g,
    wrench_jac, wrench_rotation, dq, positions, previous, first, gamma, limits, settings, out,
):  # fmt: skip
    """``ejtm_step`` in numpy (``pd_acceleration_numpy``, ``ejtm_tick_numpy``)."""
    T_world_ee, motion = world_pose_and_motion_numpy(R, p, T_base_ee, velocity, acceleration)
    pose_motion[:16], pose_motion[16:] = T_world_ee.reshape(16), motion
    a_des = pd_acceleration_numpy(
        T_world_ee, ref_positions[0], ref_rotations[0], ref_twist, ref_acc, motion[:6], gains[:6],
        gains[6:],
    )  # fmt: skip
    s = settings
    return ejtm_tick_numpy(
        a_des, R, motion[18:24], jac, jac_dot, mass_inv, mass, coriolis, bias, gravity,
        delta_tau_g, wrench_jac, s[:6], wrench_rotation, limits[0], bool(s[6]), dq, positions,
        limits[1], limits[2], bool(s[7]), bool(s[8]), bool(s[9]), s[10], s[11], s[12], gamma,
        s[13], previous, first, s[14], s[15], s[16], limits[3], out,
    )  # fmt: skip
