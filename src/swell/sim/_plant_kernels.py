"""Compiled arithmetic of the torque plant's RK4 tick (``swell.sim.torque_rk4``), numpy forms
beside.

A tick of ``TorquePlant`` is 4 * substeps forward-dynamics evaluations qdd = M^-1 (tau - h)
(Eqs. 1.2, 5.8), each one Pinocchio free-flyer RNEA, one CRBA and Pinocchio's Cholesky solve;
what lies between those calls is here, on preallocated buffers:

- ``begin_tick``: the torque's check (finite) and clip to the effort limits, the tick's start
  state, and every evaluation's free-flyer base state from the base samples (the conversion of
  ``BaseSamples.free_flyer``, base frame, spatial):

      v = R^T v_world,  w = R^T w_world,  dv = R^T a_world - w x v,  dw = R^T alpha_world;

- ``rk4_stage``: after evaluation e (stage r = e mod 4 of substep s = e // 4) gave qdd_r, the
  classical RK4 stages on (q, qd) with step h (configuration q + c h qd: no continuous joints):

      k1 = qd,           l1 = qdd(q, qd)
      k2 = qd + h/2 l1,  l2 = qdd(q + h/2 k1, k2)
      k3 = qd + h/2 l2,  l3 = qdd(q + h/2 k2, k3)
      k4 = qd + h l3,    l4 = qdd(q + h k3, k4)
      q+ = q + h/6 (k1 + 2 k2 + 2 k3 + k4),  qd+ = qd + h/6 (l1 + 2 l2 + 2 l3 + l4),

  written into the next evaluation's free-flyer configuration and velocity; at a substep's end
  the position limits (an inelastic end stop, or counted only) as ``TorquePlant.step`` does.

Buffers (n = nv = nq joints, E = 4 * substeps evaluations):
    state (6, n): q, qd (the substep's start), lower, upper, effort limit, applied torque;
    stages (7, n): l1, l2, l3, l4, k2, k3, k4;
    qff (E, 7 + n), vff (E, 6 + n), aff (E, 6 + n): each evaluation's free-flyer
    configuration [0, 0, 0, quaternion xyzw, q], velocity [v, w, qd] and acceleration
    [dv, dw, 0].
Evaluation e uses base sample 2 s + (0, 1, 1, 2)[r] (the samples are half a substep apart).

The operations are those of the numpy code they replace, in the same order (no fused
multiply-add), so the two agree to the bit (``tests/test_sim_plant_kernels.py``).
"""

from __future__ import annotations

import math

import numba
import numpy as np

STAGE_SAMPLE = (0, 1, 1, 2)  # base sample of stage r, from the substep's first
NOT_FINITE = -1  # begin_tick: the torque has a NaN or inf


@numba.njit(cache=True)
def begin_tick(tau, q, dq, rotations, twists, accelerations, quaternions, state, qff, vff, aff):
    """The tick's start (module docstring): 1 if the torque was clipped, 0 if not,
    ``NOT_FINITE`` (buffers untouched) if it has a NaN or inf."""
    n = tau.shape[0]
    for j in range(n):
        if not math.isfinite(tau[j]):
            return -1
    effort = state[4]
    clipped = 0
    for j in range(n):
        if abs(tau[j]) > effort[j]:
            clipped = 1
    for j in range(n):
        t = tau[j]
        if clipped:
            if t < -effort[j]:
                t = -effort[j]
            elif t > effort[j]:
                t = effort[j]
        state[5, j] = t
        state[0, j] = q[j]
        state[1, j] = dq[j]
    for e in range(qff.shape[0]):
        i = 2 * (e // 4) + (1 if e % 4 == 1 or e % 4 == 2 else 2 if e % 4 == 3 else 0)
        R, tw, ac = rotations[i], twists[i], accelerations[i]
        v0 = R[0, 0] * tw[0] + R[1, 0] * tw[1] + R[2, 0] * tw[2]
        v1 = R[0, 1] * tw[0] + R[1, 1] * tw[1] + R[2, 1] * tw[2]
        v2 = R[0, 2] * tw[0] + R[1, 2] * tw[1] + R[2, 2] * tw[2]
        w0 = R[0, 0] * tw[3] + R[1, 0] * tw[4] + R[2, 0] * tw[5]
        w1 = R[0, 1] * tw[3] + R[1, 1] * tw[4] + R[2, 1] * tw[5]
        w2 = R[0, 2] * tw[3] + R[1, 2] * tw[4] + R[2, 2] * tw[5]
        a0 = R[0, 0] * ac[0] + R[1, 0] * ac[1] + R[2, 0] * ac[2]
        a1 = R[0, 1] * ac[0] + R[1, 1] * ac[1] + R[2, 1] * ac[2]
        a2 = R[0, 2] * ac[0] + R[1, 2] * ac[1] + R[2, 2] * ac[2]
        vff[e, 0], vff[e, 1], vff[e, 2] = v0, v1, v2
        vff[e, 3], vff[e, 4], vff[e, 5] = w0, w1, w2
        aff[e, 0] = a0 - (w1 * v2 - w2 * v1)
        aff[e, 1] = a1 - (w2 * v0 - w0 * v2)
        aff[e, 2] = a2 - (w0 * v1 - w1 * v0)
        aff[e, 3] = R[0, 0] * ac[3] + R[1, 0] * ac[4] + R[2, 0] * ac[5]
        aff[e, 4] = R[0, 1] * ac[3] + R[1, 1] * ac[4] + R[2, 1] * ac[5]
        aff[e, 5] = R[0, 2] * ac[3] + R[1, 2] * ac[4] + R[2, 2] * ac[5]
        for c in range(3):
            qff[e, c] = 0.0
        for c in range(4):
            qff[e, 3 + c] = quaternions[i, c]
        for j in range(n):
            aff[e, 6 + j] = 0.0
    for j in range(n):
        qff[0, 7 + j] = q[j]
        vff[0, 6 + j] = dq[j]
    return clipped


@numba.njit(cache=True)
def rk4_stage(e, acc, h, end_stops, state, stages, qff, vff):
    """Evaluation ``e`` gave ``acc``: the next evaluation's q and qd (module docstring). At a
    substep's end the new (q, qd) in ``state`` and the limits: 1 if a joint was beyond one
    (stopped there when ``end_stops``), else 0."""
    n = acc.shape[0]
    r = e % 4
    q, dq = state[0], state[1]
    half = 0.5 * h
    last = e + 1 == qff.shape[0]
    if r == 0:
        for j in range(n):
            stages[0, j] = acc[j]
            k2 = dq[j] + half * acc[j]
            stages[4, j] = k2
            qff[e + 1, 7 + j] = q[j] + half * dq[j]
            vff[e + 1, 6 + j] = k2
        return 0
    if r == 1:
        for j in range(n):
            stages[1, j] = acc[j]
            k3 = dq[j] + half * acc[j]
            stages[5, j] = k3
            qff[e + 1, 7 + j] = q[j] + half * stages[4, j]
            vff[e + 1, 6 + j] = k3
        return 0
    if r == 2:
        for j in range(n):
            stages[2, j] = acc[j]
            k4 = dq[j] + h * acc[j]
            stages[6, j] = k4
            qff[e + 1, 7 + j] = q[j] + h * stages[5, j]
            vff[e + 1, 6 + j] = k4
        return 0
    sixth = h / 6.0
    for j in range(n):
        step_q = dq[j] + 2.0 * stages[4, j] + 2.0 * stages[5, j] + stages[6, j]
        step_dq = stages[0, j] + 2.0 * stages[1, j] + 2.0 * stages[2, j] + acc[j]
        q[j] = q[j] + sixth * step_q
        dq[j] = dq[j] + sixth * step_dq
    lower, upper = state[2], state[3]
    hit = 0
    for j in range(n):
        if q[j] < lower[j] or q[j] > upper[j]:
            hit = 1
    if hit and end_stops:
        for j in range(n):
            if q[j] < lower[j]:
                q[j] = lower[j]
                if dq[j] < 0:
                    dq[j] = 0.0
            elif q[j] > upper[j]:
                q[j] = upper[j]
                if dq[j] > 0:
                    dq[j] = 0.0
    if not last:
        for j in range(n):
            qff[e + 1, 7 + j] = q[j]
            vff[e + 1, 6 + j] = dq[j]
    return hit


# ---------------------------------------------------------------------------- numpy forms
def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def sample_of_evaluation(evaluations: int) -> np.ndarray:
    """The base sample each evaluation uses: 2 s + (0, 1, 1, 2)[r]."""
    e = np.arange(evaluations)
    return 2 * (e // 4) + np.asarray(STAGE_SAMPLE)[e % 4]


def begin_tick_numpy(
    tau, q, dq, rotations, twists, accelerations, quaternions, state, qff, vff, aff
):
    """``begin_tick`` in numpy."""
    if not np.isfinite(tau).all():
        return NOT_FINITE
    effort = state[4]
    over = np.abs(tau) > effort
    state[5] = np.clip(tau, -effort, effort) if over.any() else tau
    state[0], state[1] = q, dq
    idx = sample_of_evaluation(qff.shape[0])
    R_t = np.swapaxes(rotations, 1, 2)
    v = np.einsum("kij,kj->ki", R_t, twists[:, :3])
    w = np.einsum("kij,kj->ki", R_t, twists[:, 3:])
    dv = np.einsum("kij,kj->ki", R_t, accelerations[:, :3]) - _cross(w, v)
    dw = np.einsum("kij,kj->ki", R_t, accelerations[:, 3:])
    qff[:, :3] = 0.0
    qff[:, 3:7] = quaternions[idx]
    vff[:, :6] = np.hstack((v, w))[idx]
    aff[:, :6] = np.hstack((dv, dw))[idx]
    aff[:, 6:] = 0.0
    qff[0, 7:], vff[0, 6:] = q, dq
    return int(over.any())


def rk4_stage_numpy(e, acc, h, end_stops, state, stages, qff, vff):
    """``rk4_stage`` in numpy."""
    r = e % 4
    q, dq = state[0], state[1]
    half = 0.5 * h
    if r < 3:
        stages[r] = acc
        k_next = dq + (h if r == 2 else half) * acc
        k_prev = dq if r == 0 else stages[3 + r]  # the stage velocity q moves by: k1, k2, k3
        stages[4 + r] = k_next
        qff[e + 1, 7:] = q + (h if r == 2 else half) * k_prev
        vff[e + 1, 6:] = k_next
        return 0
    sixth = h / 6.0
    q[:] = q + sixth * (dq + 2 * stages[4] + 2 * stages[5] + stages[6])
    dq[:] = dq + sixth * (stages[0] + 2 * stages[1] + 2 * stages[2] + acc)
    lower, upper = state[2], state[3]
    low, high = q < lower, q > upper
    hit = bool(low.any() or high.any())
    if hit and end_stops:
        q[:] = np.clip(q, lower, upper)
        dq[low & (dq < 0)] = 0.0
        dq[high & (dq > 0)] = 0.0
    if e + 1 < qff.shape[0]:
        qff[e + 1, 7:], vff[e + 1, 6:] = q, dq
    return int(hit)
