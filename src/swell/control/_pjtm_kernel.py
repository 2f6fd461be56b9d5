"""Compiled (numba) kernel for PJTM's arithmetic after Pinocchio and the PD law (Eqs. 5.14-5.16),
with its numpy form.

``pjtm_tick``, in one call (``PJTM.step``'s arithmetic, W = M, A = M^-1):

1. u = R^T a_des - R^T a_drift (``TorqueTerms.task_error``); lambda^2, A J^T and
   G = J A J^T + lambda^2 I (``_wln_kernel.resolution_small``);
2. the redundant task qdd_r = M^-1 (Delta tau_g - (tau_c + tau_b)) - gamma qd (Eq. 5.15) and
   N_W qd = qd - A J^T G^-1 J qd;
3. qdd of Eq. 5.14 as ``redundancy.resolve_acceleration`` computes it: y = G^-1 J (qd - qd_r),
   s = qdd_r + A (Jdot^T y - dM/dt A J^T y), qdd = s + A J^T G^-1 (u - J s);
4. the next tick's qd_r = N_W qd + dt qdd_r (Eq. 5.16) and the computed torque with its checks
   (``_torque_kernels.command_terms``, Eq. 5.8).

``pjtm_step`` is the whole tick from the terms on, as ``_wln_kernel.wln_step`` is WLN's: the PD
law of Eq. 5.20, dM/dt = C + C^T from Pinocchio's Coriolis matrix C, then ``pjtm_tick``'s
steps (``pjtm_qdd``, the torque by ``_wln_kernel.command_into``), its results into the rows of a
(4, n) buffer (qdd, tau, dq + dt qdd, the next qd_r);
``pjtm_step_numpy`` is its numpy form. ``gravity_change`` checks the forecast rotations and
gives Delta g of Eq. 5.17 (the mean in the order of numpy's ``einsum``, bit for bit).

The products are summed in loops (``_wln_kernel.matvec``, ``resolution_small``: cheaper than
BLAS calls on these small matrices). ``pjtm_tick_numpy`` is the same from the numpy pieces
(``WeightedPseudoinverse``, ``resolve_acceleration``, ``command_numpy``); the tests check that
the two agree to 1e-12.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from swell.control._pd_kernel import desired_from_terms, pd_acceleration_numpy
from swell.control._terms_kernels import world_pose_and_motion_numpy
from swell.control._torque_kernels import command_numpy, command_terms
from swell.control._validation_kernels import _OK, ROTATION_TOLERANCE, _rotation_fault
from swell.control._wln_kernel import (
    PD_OUTSIDE,
    command_into,
    matvec,
    matvec_t,
    resolution_small,
    solve,
    task_from_world,
)
from swell.control.redundancy import Damping, WeightedPseudoinverse, resolve_acceleration
from swell.robots.model import manipulability

_NO_EXTERNAL = np.empty(0)


@njit(cache=True, nogil=True)
def pjtm_qdd(
    accel_world, R, drift_base, jac, jac_dot, mass_inv, mass_dot, bias, delta_tau_g, dq, dq_r,
    first, gamma, threshold, max_damping, dt,
):  # fmt: skip
    """(qdd, lambda^2, next qd_r): steps 1-4 of the module docstring before the torque."""
    m = jac.shape[0]
    factor = np.zeros((m, m))
    task = task_from_world(accel_world, R, drift_base)
    aj, gram, lam2, definite = resolution_small(jac, mass_inv, threshold, max_damping, factor)
    ddq_r = matvec(mass_inv, delta_tau_g - bias) - gamma * dq
    null_dq = dq - matvec(aj, solve(factor, gram, definite, matvec(jac, dq)))
    if first:
        dq_r = null_dq
    y = solve(factor, gram, definite, matvec(jac, dq - dq_r))
    s = ddq_r + matvec(mass_inv, matvec_t(jac_dot, y) - matvec(mass_dot, matvec(aj, y)))
    ddq = s + matvec(aj, solve(factor, gram, definite, task - matvec(jac, s)))
    return ddq, lam2, null_dq + dt * ddq_r


@njit(cache=True, nogil=True)
def pjtm_tick(
    accel_world, R, drift_base, jac, jac_dot, mass_inv, mass, mass_dot, bias, gravity,
    delta_tau_g, dq, dq_r, first, gamma, threshold, max_damping, dt, effort_limit,
):  # fmt: skip
    """(qdd, lambda^2, next qd_r, tau, dq + dt qdd, over-limit mask, flags) of one PJTM tick
    (module docstring); ``dq_r`` is this tick's redundant-task velocity, unread when ``first``
    (then qd_r = N_W qd)."""
    ddq, lam2, next_dq_r = pjtm_qdd(
        accel_world, R, drift_base, jac, jac_dot, mass_inv, mass_dot, bias, delta_tau_g, dq,
        dq_r, first, gamma, threshold, max_damping, dt,
    )  # fmt: skip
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


@njit(cache=True, nogil=True)
def gravity_change(rotations, count, gravity_world, gravity_base_now, out):
    """Delta g of Eq. 5.17, L^-1 sum_{i<count} R_i^T g - g_b(t) with ``gravity_base_now`` =
    g_b(t) = R(t)^T g, into ``out`` (3,), True; False (``out`` unspecified) if one of the first
    ``count`` rotations is not a finite proper rotation (``rotations_fault``). The mean sums
    in the order of numpy's ``einsum`` (``pjtm._mean_gravity_change``), bit for bit."""
    for i in range(count):
        if _rotation_fault(rotations[i], ROTATION_TOLERANCE) != _OK:
            return False
    for j in range(3):
        s = 0.0
        for i in range(count):
            for k in range(3):
                s += rotations[i, k, j] * gravity_world[k]
        out[j] = s / count - gravity_base_now[j]
    return True


@njit(cache=True, nogil=True)
def pjtm_step(
    T_base_ee, velocity, acceleration, p, pose_motion, ref_positions, ref_rotations, ref_twist,
    ref_acc, gains, R, jac, jac_dot, mass_inv, mass, coriolis, bias, gravity, delta_tau_g, dq,
    dq_r, first, gamma, threshold, max_damping, dt, effort_limit, out,
):  # fmt: skip
    """(lambda^2, flags) of one PJTM tick: ``pose_motion`` filled from the terms' pose
    inputs (as ``_wln_kernel.wln_step``), a_des of Eq. 5.20 from it, the gains and the
    reference at t (``ref_acc`` empty: none), dM/dt = C + C^T from Pinocchio's C, then
    ``pjtm_qdd`` and ``_wln_kernel.command_into`` (``pjtm_tick``'s steps); qdd, tau, dq + dt qdd
    and the next qd_r into the rows of ``out``. ``flags`` as ``command_terms``, or
    ``PD_OUTSIDE`` alone (``out`` untouched, ``pose_motion`` filled)."""
    a_des = np.empty(6)
    if not desired_from_terms(
        R, p, T_base_ee, velocity, acceleration, pose_motion, ref_positions, ref_rotations,
        ref_twist, ref_acc, gains, a_des,
    ):  # fmt: skip
        return 0.0, PD_OUTSIDE
    motion = pose_motion[16:]
    ddq, lam2, next_dq_r = pjtm_qdd(
        a_des, R, motion[18:24], jac, jac_dot, mass_inv, coriolis + coriolis.T, bias,
        delta_tau_g, dq, dq_r, first, gamma, threshold, max_damping, dt,
    )  # fmt: skip
    out[3] = next_dq_r
    return lam2, command_into(mass, ddq, bias, gravity, dq, dt, effort_limit, out)


def pjtm_step_numpy(
    T_base_ee, velocity, acceleration, p, pose_motion, ref_positions, ref_rotations, ref_twist,
    ref_acc, gains, R, jac, jac_dot, mass_inv, mass, coriolis, bias, gravity, delta_tau_g, dq,
    dq_r, first, gamma, threshold, max_damping, dt, effort_limit, out,
):  # fmt: skip
    """``pjtm_step`` in numpy (``pd_acceleration_numpy``, ``pjtm_tick_numpy``)."""
    T_world_ee, motion = world_pose_and_motion_numpy(R, p, T_base_ee, velocity, acceleration)
    pose_motion[:16], pose_motion[16:] = T_world_ee.reshape(16), motion
    T_ee = T_world_ee
    a_des = pd_acceleration_numpy(
        T_ee, ref_positions[0], ref_rotations[0], ref_twist, ref_acc, motion[:6], gains[:6],
        gains[6:],
    )  # fmt: skip
    ddq, lam2, next_dq_r, tau, predicted, _, flags = pjtm_tick_numpy(
        a_des, R, motion[18:24], jac, jac_dot, mass_inv, mass, coriolis + coriolis.T, bias,
        gravity, delta_tau_g, dq, dq_r, first, gamma, threshold, max_damping, dt, effort_limit,
    )  # fmt: skip
    out[0], out[1], out[2], out[3] = ddq, tau, predicted, next_dq_r
    return lam2, flags
