"""Compiled (numba) kernels for the arithmetic around Pinocchio's calls in the per-tick dynamic
terms (``acceleration._compute_terms``), with their numpy forms; shared by WLN, PJTM and EJTM.

Before the calls, ``free_flyer_inputs``: the base's world twist [v; w] and acceleration
[dv; dw] expressed in the base frame (R^T v, R^T w, R^T dv, R^T dw), the free-flyer acceleration
Pinocchio wants, R^T dv - (R^T w) x (R^T v) (the spatial acceleration of the base frame: the
classical one less w x v, ``BaseState.free_flyer_velocity``), written with q and qd into the
free-flyer configuration, velocity and acceleration buffers, and gravity in the base frame R^T g
(``fill_free_flyer``: the same into the workspace's one buffer and R^T g straight into the
fixed-base model's gravity, what the torque controllers' input guard calls once a tick's inputs
are found valid, ``validation._guard_tick``).

After them, ``world_pose_and_motion``: T_world_ee = (R, p) T_base_ee, and the end-effector's
velocity and classical acceleration read in the base-aligned frame (12: v, w, a, alpha) rotated
to the world, written into buffers the caller allocates (``TorqueTerms``' ``motion``: world
first, then base-aligned); returning arrays from a kernel costs more than passing them.

``free_flyer_inputs_numpy`` and ``world_pose_and_motion_numpy`` are the same in numpy; the tests
check that the kernels agree with them to 1e-15 (the kernels' loops round as numpy's small
products do, up to the order of a sum).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def free_flyer_inputs(twist, acc, R, gravity_world, q, dq, q_ff, v_ff, a_ff, gravity_base):
    """Fill ``q_ff[7:]``, ``v_ff``, ``a_ff[:6]`` and ``gravity_base`` (module docstring)."""
    rows = np.empty((4, 3))
    for j in range(3):
        rows[0, j] = twist[0] * R[0, j] + twist[1] * R[1, j] + twist[2] * R[2, j]
        rows[1, j] = twist[3] * R[0, j] + twist[4] * R[1, j] + twist[5] * R[2, j]
        rows[2, j] = acc[0] * R[0, j] + acc[1] * R[1, j] + acc[2] * R[2, j]
        rows[3, j] = acc[3] * R[0, j] + acc[4] * R[1, j] + acc[5] * R[2, j]
        gravity_base[j] = (
            gravity_world[0] * R[0, j] + gravity_world[1] * R[1, j] + gravity_world[2] * R[2, j]
        )
    w, v = rows[1], rows[0]
    a_ff[0] = rows[2, 0] - (w[1] * v[2] - w[2] * v[1])
    a_ff[1] = rows[2, 1] - (w[2] * v[0] - w[0] * v[2])
    a_ff[2] = rows[2, 2] - (w[0] * v[1] - w[1] * v[0])
    for j in range(3):
        v_ff[j] = rows[0, j]
        v_ff[3 + j] = rows[1, j]
        a_ff[3 + j] = rows[3, j]
    for i in range(q.shape[0]):
        q_ff[7 + i] = q[i]
    for i in range(dq.shape[0]):
        v_ff[6 + i] = dq[i]


@njit(cache=True, nogil=True)
def fill_free_flyer(twist, acc, R, gravity_world, q, dq, ff, gravity_base):
    """``free_flyer_inputs`` into the workspace's buffer ``ff`` = [q_ff, v_ff, a_ff, ...]
    (``acceleration._Workspace``) and ``gravity_base`` (3,) (there: the fixed-base model's own
    gravity, ``model.gravity.linear``); an empty ``twist`` or ``acc`` is zero."""
    nq, nv = q.shape[0], dq.shape[0]
    if twist.shape[0] == 0:
        twist = np.zeros(6)
    if acc.shape[0] == 0:
        acc = np.zeros(6)
    v0 = 7 + nq
    a0 = v0 + 6 + nv
    free_flyer_inputs(
        twist, acc, R, gravity_world, q, dq, ff[:v0], ff[v0:a0], ff[a0 : a0 + 6 + nv],
        gravity_base,
    )  # fmt: skip


def free_flyer_inputs_numpy(twist, acc, R, gravity_world, q, dq, q_ff, v_ff, a_ff, gravity_base):
    """``free_flyer_inputs`` in numpy."""
    rows = np.concatenate((twist, acc)).reshape(4, 3) @ R
    rows[2] -= np.cross(rows[1], rows[0])
    q_ff[7:] = q
    v_ff[:6] = rows[:2].reshape(6)
    v_ff[6:] = dq
    a_ff[:6] = rows[2:].reshape(6)
    gravity_base[:] = gravity_world @ R


@njit(cache=True, nogil=True)
def world_pose_and_motion(R, p, T_base_ee, velocity, acceleration, pose_motion):
    """Fill ``pose_motion`` (40,) (``TorqueTerms.pose_motion``): T_world_ee = (R, p) T_base_ee
    (4x4, row by row), then ``motion`` (24,): the end-effector's velocity and classical
    acceleration (6 each, linear first; given in the base-aligned frame) rotated to the world
    in ``motion[:12]`` and as given in ``motion[12:]``."""
    T_world_ee = pose_motion[:16].reshape((4, 4))
    motion = pose_motion[16:]
    for i in range(3):
        for j in range(3):
            T_world_ee[i, j] = (
                R[i, 0] * T_base_ee[0, j] + R[i, 1] * T_base_ee[1, j] + (R[i, 2] * T_base_ee[2, j])
            )
        T_world_ee[i, 3] = (
            R[i, 0] * T_base_ee[0, 3] + R[i, 1] * T_base_ee[1, 3] + R[i, 2] * T_base_ee[2, 3]
        ) + p[i]
        T_world_ee[3, i] = 0.0
    T_world_ee[3, 3] = 1.0
    for i in range(6):
        motion[12 + i] = velocity[i]
        motion[18 + i] = acceleration[i]
    for k in range(4):
        for i in range(3):
            motion[3 * k + i] = (
                motion[12 + 3 * k] * R[i, 0]
                + motion[12 + 3 * k + 1] * R[i, 1]
                + motion[12 + 3 * k + 2] * R[i, 2]
            )


def world_pose_and_motion_numpy(R, p, T_base_ee, velocity, acceleration):
    """``world_pose_and_motion`` in numpy: (T_world_ee, motion), the two parts of the buffer."""
    motion_base = np.concatenate((velocity, acceleration))
    motion_world = (motion_base.reshape(4, 3) @ R.T).reshape(12)
    T_world_ee = np.eye(4)
    T_world_ee[:3, :3] = R @ T_base_ee[:3, :3]
    T_world_ee[:3, 3] = R @ T_base_ee[:3, 3] + p
    return T_world_ee, np.concatenate((motion_world, motion_base))
