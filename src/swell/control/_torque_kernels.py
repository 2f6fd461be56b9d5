"""Compiled (numba) kernel for the last arithmetic of a torque-level tick, shared by WLN, PJTM
and EJTM (``TorqueController._command``): the computed torque of Eq. 5.8 / 6.1,

    tau = M qdd + (tau_c + tau_b) + tau_g (+ J^T R w),

the joint velocity it is expected to produce one tick later, dq + dt qdd, and the checks on
them (qdd finite, tau within the effort limits, tau and the prediction finite), in one call
instead of about ten numpy calls. ``command_numpy`` is the same in numpy; the tests check that
the two agree bit for bit (M qdd is one BLAS matrix-vector product in both).
"""

from __future__ import annotations

import numpy as np
from numba import njit

# bits of the flags ``command_terms`` returns
QDD_NONFINITE, OVER_LIMIT, RESULT_NONFINITE = 1, 2, 4


@njit(cache=True, nogil=True)
def command_terms(mass, ddq, bias, gravity, external, dq, dt, effort_limit):
    """(tau, dq + dt qdd, mask of |tau_i| > limit_i, flags): ``external`` empty for none;
    ``flags`` ORs ``QDD_NONFINITE`` (then nothing else is computed), ``OVER_LIMIT`` and
    ``RESULT_NONFINITE`` (the prediction, or tau once clipped to the limits, not finite)."""
    n = ddq.shape[0]
    tau = np.empty(n)
    predicted = np.empty(n)
    over = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        if not np.isfinite(ddq[i]):
            return tau, predicted, over, QDD_NONFINITE
    tau[:] = mass @ ddq
    flags = 0
    for i in range(n):
        value = tau[i] + bias[i] + gravity[i]
        if external.shape[0]:
            value = value + external[i]
        tau[i] = value
        predicted[i] = dq[i] + dt * ddq[i]
        if abs(value) > effort_limit[i]:
            over[i] = True  # clipped by the caller: an infinite tau_i becomes the limit
            flags |= OVER_LIMIT
        elif not np.isfinite(value):
            flags |= RESULT_NONFINITE
        if not np.isfinite(predicted[i]):
            flags |= RESULT_NONFINITE
    return tau, predicted, over, flags


def command_numpy(mass, ddq, bias, gravity, external, dq, dt, effort_limit):
    """``command_terms`` in numpy (what ``TorqueController._command`` computed before)."""
    n = ddq.shape[0]
    if not np.isfinite(ddq).all():
        return np.empty(n), np.empty(n), np.zeros(n, dtype=bool), QDD_NONFINITE
    tau = mass @ ddq + bias + gravity
    if external.shape[0]:
        tau = tau + external
    predicted = dq + dt * ddq
    over = np.abs(tau) > effort_limit
    flags = OVER_LIMIT if over.any() else 0
    clipped = np.clip(tau, -effort_limit, effort_limit)
    if not (np.isfinite(clipped).all() and np.isfinite(predicted).all()):
        flags |= RESULT_NONFINITE
    return tau, predicted, over, flags
