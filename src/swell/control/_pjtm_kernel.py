"""Compiled (numba) kernel for PJTM's arithmetic after Pinocchio and the PD law (Eqs. 5.14-5.16),
with its numpy form.

``pjtm_tick``, in one call (``PJTM.step``'s arithmetic, W = M, A = M^-1):

1. u = R^T a_des - R^T a_drift (``TorqueTerms.task_error``); lambda^2, A J^T and
   G = J A J^T + lambda^2 I (``_wln_kernel.resolution``);
2. the redundant task qdd_r = M^-1 (Delta tau_g - (tau_c + tau_b)) - gamma qd (Eq. 5.15) and
   N_W qd = qd - A J^T G^-1 J qd;
3. qdd of Eq. 5.14 as ``redundancy.resolve_acceleration`` computes it: y = G^-1 J (qd - qd_r),
   s = qdd_r + A (Jdot^T y - dM/dt A J^T y), qdd = s + A J^T G^-1 (u - J s);
4. the next tick's qd_r = N_W qd + dt qdd_r (Eq. 5.16) and the computed torque with its checks
   (``_torque_kernels.command_terms``, Eq. 5.8).

``pjtm_tick_numpy`` is the same from the numpy pieces (``WeightedPseudoinverse``,
``resolve_acceleration``, ``command_numpy``); the tests check that the two agree to 1e-12.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from swell.control._torque_kernels import command_numpy, command_terms
from swell.control._wln_kernel import resolution, solve, task_from_world
from swell.control.redundancy import Damping, WeightedPseudoinverse, resolve_acceleration
from swell.robots.model import manipulability

_NO_EXTERNAL = np.empty(0)


@njit(cache=True, nogil=True)
def pjtm_tick(
    accel_world, R, drift_base, jac, jac_dot, mass_inv, mass, mass_dot, bias, gravity,
    delta_tau_g, dq, dq_r, first, gamma, threshold, max_damping, dt, effort_limit,
):  # fmt: skip
    """(qdd, lambda^2, next qd_r, tau, dq + dt qdd, over-limit mask, flags) of one PJTM tick
    (module docstring); ``dq_r`` is this tick's redundant-task velocity, unread when ``first``
    (then qd_r = N_W qd)."""
    m = jac.shape[0]
    factor = np.zeros((m, m))
    task = task_from_world(accel_world, R, drift_base)
    aj, gram, lam2, definite = resolution(jac, mass_inv, threshold, max_damping, factor)
    ddq_r = mass_inv @ (delta_tau_g - bias) - gamma * dq
    null_dq = dq - aj @ solve(factor, gram, definite, jac @ dq)
    if first:
        dq_r = null_dq
    y = solve(factor, gram, definite, jac @ (dq - dq_r))
    s = ddq_r + mass_inv @ (jac_dot.T @ y - mass_dot @ (aj @ y))
    ddq = s + aj @ solve(factor, gram, definite, task - jac @ s)
    next_dq_r = null_dq + dt * ddq_r
    tau, predicted, over, flags = command_terms(
        mass, ddq, bias, gravity, _NO_EXTERNAL, dq, dt, effort_limit
    )
    return ddq, lam2, next_dq_r, tau, predicted, over, flags


def pjtm_tick_numpy(
    accel_world, R, drift_base, jac, jac_dot, mass_inv, mass, mass_dot, bias, gravity,
    delta_tau_g, dq, dq_r, first, gamma, threshold, max_damping, dt, effort_limit,
):  # fmt: skip
    """``pjtm_tick`` from the numpy pieces ``PJTM.step`` is made of."""
    task = (accel_world.reshape(2, 3) @ R).reshape(6) - drift_base
    lam2 = 0.0
    if threshold:
        lam2 = Damping(threshold, max_damping).lambda_squared(manipulability(jac))
    res = WeightedPseudoinverse(jac, mass_inv, lam2)
    ddq_r = mass_inv @ (delta_tau_g - bias) - gamma * dq
    null_dq = res.null(dq)
    if first:
        dq_r = null_dq
    ddq = resolve_acceleration(res, task, jac_dot, mass_inv, dq, dq_r, ddq_r, mass_dot=mass_dot)
    tau, predicted, over, flags = command_numpy(
        mass, ddq, bias, gravity, _NO_EXTERNAL, dq, dt, effort_limit
    )
    return ddq, lam2, null_dq + dt * ddq_r, tau, predicted, over, flags
