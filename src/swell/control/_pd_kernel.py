"""Compiled (numba) kernel for the PD law of Eq. 5.20 (``acceleration.desired_acceleration``),
with its numpy form; shared by WLN, PJTM and EJTM.

    a_des = [dv_d + K_p e_p + K_v (v_d - v);  dw_d + K_o e_o + K_w (w_d - w)]     (world)

with e_p = p_d - p and e_o = log(R_d R^T), the rotation vector of the orientation error.
``log3`` follows Pinocchio's ``log3`` away from theta = pi: theta = acos((tr - 1) / 2) (or
sqrt(2 (1 - cos)) once tr > 3 - prec), then t vee(R - R^T) / 2 with t = theta / sin(theta), or
its series 1 + |a|^2 / 6 + 3 |a|^4 / 40 in a = vee(R - R^T) / 2 below prec = eps^(1/3). Within
about 60 degrees of theta = pi (cos theta < -1/2), where Pinocchio takes the axis from the
diagonal, the kernel reports that it did not compute a_des and the caller takes the numpy form
(``pin.log3``); a tracking error that large is a fault the numpy path handles as well.

``pd_acceleration_numpy`` is ``desired_acceleration``'s arithmetic in numpy and Pinocchio; the
tests check that the two agree to 1e-13.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numba import njit

from swell.control._terms_kernels import world_pose_and_motion

_PREC = np.finfo(float).eps ** (1.0 / 3.0)  # Pinocchio's Taylor precision<2> for log3


@njit(cache=True, nogil=True)
def pd_acceleration(T_ee, ref_p, ref_R, ref_twist, ref_acc, ee_twist, stiffness, damping, out):
    """a_des of Eq. 5.20 into ``out`` (6,) from the 4x4 T_world_ee, the reference's position
    and rotation at t, twist and acceleration (empty: none), the measured end-effector twist
    and the gain vectors; False (``out`` unspecified) for an orientation error beyond 120 deg."""
    # E = R_d R^T, with R = T_ee[:3, :3]
    E = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            E[i, j] = ref_R[i, 0] * T_ee[j, 0] + ref_R[i, 1] * T_ee[j, 1] + ref_R[i, 2] * T_ee[j, 2]
    tr = E[0, 0] + E[1, 1] + E[2, 2]
    cos_value = (tr - 1.0) / 2.0
    if cos_value < -0.5:
        return False
    if tr <= 3.0 - _PREC:
        theta = np.arccos(cos_value)
    else:
        theta = np.sqrt(2.0 * (1.0 - cos_value) + 1e-32)
    a0 = 0.5 * (E[2, 1] - E[1, 2])
    a1 = 0.5 * (E[0, 2] - E[2, 0])
    a2 = 0.5 * (E[1, 0] - E[0, 1])
    if theta >= _PREC:
        t = theta / np.sin(theta)
    else:
        n2 = a0 * a0 + a1 * a1 + a2 * a2
        t = 1.0 + n2 / 6.0 + n2 * n2 * 3.0 / 40.0
    error = np.empty(6)
    for i in range(3):
        error[i] = ref_p[i] - T_ee[i, 3]
    error[3], error[4], error[5] = t * a0, t * a1, t * a2
    for i in range(6):
        value = stiffness[i] * error[i]
        if ref_acc.shape[0]:
            value = ref_acc[i] + value
        out[i] = value + damping[i] * (ref_twist[i] - ee_twist[i])
    return True


def pd_acceleration_numpy(T_ee, ref_p, ref_R, ref_twist, ref_acc, ee_twist, stiffness, damping):
    """a_des in numpy and ``pin.log3`` (what ``desired_acceleration`` computed before)."""
    R, p = T_ee[:3, :3], T_ee[:3, 3]
    error = np.concatenate((ref_p - p, pin.log3(ref_R @ R.T)))
    a_des = stiffness * error if not ref_acc.shape[0] else ref_acc + stiffness * error
    a_des += damping * (ref_twist - ee_twist)
    return a_des


@njit(cache=True, nogil=True)
def desired_from_terms(
    R, p, T_base_ee, velocity, acceleration, pose_motion, ref_positions, ref_rotations,
    ref_twist, ref_acc, gains, a_des,
):  # fmt: skip
    """The torque controllers' common start of a tick: ``pose_motion`` filled from the terms'
    pose inputs (``world_pose_and_motion``), then a_des of Eq. 5.20 into ``a_des`` from it, the
    gain vector (``PDGains.vector``) and the reference at t (row 0 of its poses; ``ref_acc``
    empty: none). False when the orientation error is beyond ``pd_acceleration``'s log3
    (``a_des`` untouched, ``pose_motion`` filled)."""
    world_pose_and_motion(R, p, T_base_ee, velocity, acceleration, pose_motion)
    T_ee, motion = pose_motion[:16].reshape((4, 4)), pose_motion[16:]
    return pd_acceleration(
        T_ee, ref_positions[0], ref_rotations[0], ref_twist, ref_acc, motion[:6], gains[:6],
        gains[6:], a_des,
    )  # fmt: skip
