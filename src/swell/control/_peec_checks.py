"""Whether one PEEC tick's inputs pass every value check, in one compiled pass (the fast path's
form of ``swell.control.validation``'s checks).

``_peec_tick`` needs only a yes or no: a tick with any fault goes to the general path, where
``InputGuard`` and ``forecast_fault`` find and describe it. The same conditions as
``validation._tick_fault`` and ``validation._poses_fault``, in the same floating-point
expressions (so the same answer at every threshold), but read by direct indexing: the
validation kernels take a view of every pose (42 per tick at L = 10, each a reference-counted
array in compiled code), which made them 1.6 us of a 3.7 us tick; this pass takes about a
fifth of that. ``tests/test_peec_checks.py`` checks the two agree on valid inputs and on a
fault of every kind in every input.

Conditions (``swell.control.validation`` module docstring): q finite and within ``q_bounds``;
dq, the base twist and acceleration, the reference twist and acceleration (an empty array:
not given) finite with |value| <= ``MAX_RATE``; the measured base pose, the first ``rows``
reference poses and the first ``count`` forecast poses with finite positions within
``MAX_POSITION`` and proper rotations (finite, |R^T R - I| <= ``ROTATION_TOLERANCE`` entry by
entry, det R > 0).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from swell.control.validation import MAX_POSITION, MAX_RATE, ROTATION_TOLERANCE


@njit(cache=True, nogil=True, inline="always")
def _bounded(x: np.ndarray, bound: float) -> bool:
    """Every x_i finite with |x_i| <= bound (``validation._bounded_fault`` finds none)."""
    for i in range(x.shape[0]):
        v = x[i]
        if not np.isfinite(v) or abs(v) > bound:
            return False
    return True


@njit(cache=True, nogil=True, inline="always")
def _rotation_ok(r00, r01, r02, r10, r11, r12, r20, r21, r22, tol: float) -> bool:
    """``validation._rotation_fault`` finds no fault in R = [[r00, r01, r02], ...]."""
    if not (
        np.isfinite(r00) and np.isfinite(r01) and np.isfinite(r02)
        and np.isfinite(r10) and np.isfinite(r11) and np.isfinite(r12)
        and np.isfinite(r20) and np.isfinite(r21) and np.isfinite(r22)
    ):  # fmt: skip
        return False
    # R^T R - I, entry (a, b) for a <= b: the column dot products, summed as validation does
    if abs(r00 * r00 + r10 * r10 + r20 * r20 - 1.0) > tol:
        return False
    if abs(r00 * r01 + r10 * r11 + r20 * r21 - 0.0) > tol:
        return False
    if abs(r00 * r02 + r10 * r12 + r20 * r22 - 0.0) > tol:
        return False
    if abs(r01 * r01 + r11 * r11 + r21 * r21 - 1.0) > tol:
        return False
    if abs(r01 * r02 + r11 * r12 + r21 * r22 - 0.0) > tol:
        return False
    if abs(r02 * r02 + r12 * r12 + r22 * r22 - 1.0) > tol:
        return False
    det = (
        r00 * (r11 * r22 - r12 * r21)
        - r01 * (r10 * r22 - r12 * r20)
        + r02 * (r10 * r21 - r11 * r20)
    )
    return det > 0.0


@njit(cache=True, nogil=True, inline="always")
def _position_ok(x: float, y: float, z: float, bound: float) -> bool:
    return (
        np.isfinite(x)
        and abs(x) <= bound
        and np.isfinite(y)
        and abs(y) <= bound
        and np.isfinite(z)
        and abs(z) <= bound
    )


@njit(cache=True, nogil=True, inline="always")
def poses_ok(positions: np.ndarray, rotations: np.ndarray, count: int) -> bool:
    """The first ``count`` poses ((count, 3) positions, (count, 3, 3) rotations) pass
    ``validation._poses_fault`` with ``MAX_POSITION`` and ``ROTATION_TOLERANCE``."""
    bound, tol = MAX_POSITION, ROTATION_TOLERANCE
    for i in range(count):
        if not _position_ok(positions[i, 0], positions[i, 1], positions[i, 2], bound):
            return False
        if not _rotation_ok(
            rotations[i, 0, 0], rotations[i, 0, 1], rotations[i, 0, 2],
            rotations[i, 1, 0], rotations[i, 1, 1], rotations[i, 1, 2],
            rotations[i, 2, 0], rotations[i, 2, 1], rotations[i, 2, 2], tol,
        ):  # fmt: skip
            return False
    return True


@njit(cache=True, nogil=True, inline="always")
def tick_ok(q, q_bounds, dq, T_meas, twist, acc, ref_p, ref_R, rows, ref_twist, ref_acc,
            fc_pos, fc_rot, count) -> bool:  # fmt: skip
    """Every value check of a PEEC tick passes: ``validation._tick_fault`` finds no fault in
    (q, dq, the base pose of the 4 x 4 ``T_meas``, its twist and acceleration, the first
    ``rows`` reference poses, the reference twist and acceleration) and
    ``validation._poses_fault`` none in the first ``count`` forecast poses."""
    for i in range(q.shape[0]):
        v = q[i]
        if not np.isfinite(v) or v < q_bounds[0, i] or v > q_bounds[1, i]:
            return False
    if not _bounded(dq, MAX_RATE):
        return False
    T = T_meas
    if not _position_ok(T[0, 3], T[1, 3], T[2, 3], MAX_POSITION):
        return False
    if not _rotation_ok(
        T[0, 0], T[0, 1], T[0, 2], T[1, 0], T[1, 1], T[1, 2], T[2, 0], T[2, 1], T[2, 2],
        ROTATION_TOLERANCE,
    ):  # fmt: skip
        return False
    if not (_bounded(twist, MAX_RATE) and _bounded(acc, MAX_RATE)):
        return False
    if not poses_ok(ref_p, ref_R, rows):
        return False
    if not (_bounded(ref_twist, MAX_RATE) and _bounded(ref_acc, MAX_RATE)):
        return False
    return poses_ok(fc_pos, fc_rot, count)
