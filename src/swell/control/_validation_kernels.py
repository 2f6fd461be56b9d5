"""The compiled (numba) value checks of ``swell.control.validation``: one call checks every
value of a tick (``_tick_fault``; ``_guard_tick`` adds the copy of the state the torque-level
safe command holds). The bounds and tolerance are compile-time constants; the module docstring
of ``validation`` says what is checked and why.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from swell.control._terms_kernels import fill_free_flyer

JOINT_LIMIT_TOLERANCE = 0.05
"""rad (or m): how far beyond its limit a measured joint position is still taken as valid."""
MAX_POSITION = 1e8
"""m: largest |coordinate| of a world-frame position (base or reference) taken as valid."""
MAX_RATE = 1e6
"""SI (rad/s, m/s, m/s^2, rad/s^2): largest |value| of a velocity or acceleration taken as valid."""
ROTATION_TOLERANCE = 1e-6
"""max |R^T R - I| of a matrix taken as a rotation (as ``robots.dynamics.BaseState``)."""

# fault kinds returned by the kernels
_OK, _NONFINITE, _RANGE, _NONFINITE_R, _NOT_ROTATION = 0, 1, 2, 3, 4


@njit(cache=True, nogil=True)
def _interval_fault(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[int, int]:
    """(kind, index) of the first x[i] that is non-finite (1) or outside [lo_i, hi_i] (2)."""
    for i in range(x.shape[0]):
        v = x[i]
        if not np.isfinite(v):
            return _NONFINITE, i
        if v < lo[i] or v > hi[i]:
            return _RANGE, i
    return _OK, -1


@njit(cache=True, nogil=True)
def _bounded_fault(x: np.ndarray, bound: float) -> tuple[int, int]:
    """(kind, index) of the first x[i] that is non-finite (1) or beyond |bound| (2)."""
    for i in range(x.shape[0]):
        v = x[i]
        if not np.isfinite(v):
            return _NONFINITE, i
        if abs(v) > bound:
            return _RANGE, i
    return _OK, -1


@njit(cache=True, nogil=True)
def _rotation_fault(R: np.ndarray, tol: float) -> int:
    """0 if R is a proper rotation (R^T R = I to ``tol``, det > 0), 3 non-finite, 4 not one."""
    for a in range(3):
        for b in range(3):
            if not np.isfinite(R[a, b]):
                return _NONFINITE_R
    for a in range(3):
        for b in range(a, 3):
            dot = R[0, a] * R[0, b] + R[1, a] * R[1, b] + R[2, a] * R[2, b]
            if abs(dot - (1.0 if a == b else 0.0)) > tol:
                return _NOT_ROTATION
    det = (
        R[0, 0] * (R[1, 1] * R[2, 2] - R[1, 2] * R[2, 1])
        - R[0, 1] * (R[1, 0] * R[2, 2] - R[1, 2] * R[2, 0])
        + R[0, 2] * (R[1, 0] * R[2, 1] - R[1, 1] * R[2, 0])
    )
    return _OK if det > 0.0 else _NOT_ROTATION


@njit(cache=True, nogil=True)
def _pose_fault(p: np.ndarray, R: np.ndarray, bound: float, tol: float) -> int:
    """One pose: 0 ok, 1 non-finite position, 2 position beyond ``bound``, 3/4 rotation."""
    for a in range(3):
        if not np.isfinite(p[a]):
            return _NONFINITE
        if abs(p[a]) > bound:
            return _RANGE
    return _rotation_fault(R, tol)


@njit(cache=True, nogil=True)
def _poses_fault(
    positions: np.ndarray, rotations: np.ndarray, count: int, bound: float, tol: float
) -> tuple[int, int]:
    """(kind, row) of the first bad pose among the first ``count`` rows (kinds of
    ``_pose_fault``)."""
    for i in range(count):
        kind = _pose_fault(positions[i], rotations[i], bound, tol)
        if kind != _OK:
            return kind, i
    return _OK, -1


# which input a fault of ``_tick_fault`` is in
_IN_Q, _IN_DQ, _IN_BASE, _IN_TWIST, _IN_ACC, _IN_REF, _IN_REF_TWIST, _IN_REF_ACC = range(1, 9)


@njit(cache=True, nogil=True)
def _tick_fault(
    q: np.ndarray,
    q_bounds: np.ndarray,
    dq: np.ndarray,
    p: np.ndarray,
    R: np.ndarray,
    twist: np.ndarray,
    acc: np.ndarray,
    ref_p: np.ndarray,
    ref_R: np.ndarray,
    rows: int,
    ref_twist: np.ndarray,
    ref_acc: np.ndarray,
) -> tuple[int, int, int]:
    """Every value check of one tick in one call: (input, kind, index) of the first fault,
    (0, 0, -1) if none. ``q_bounds`` is (2, n), the lowest and highest valid q; a missing
    twist or acceleration is passed as an empty array. (Few arguments: each costs dispatch
    time; the bounds and tolerance are compile-time constants.)"""
    max_position, max_rate, tol = MAX_POSITION, MAX_RATE, ROTATION_TOLERANCE
    kind, i = _interval_fault(q, q_bounds[0], q_bounds[1])
    if kind != _OK:
        return _IN_Q, kind, i
    kind, i = _bounded_fault(dq, max_rate)
    if kind != _OK:
        return _IN_DQ, kind, i
    kind = _pose_fault(p, R, max_position, tol)
    if kind != _OK:
        return _IN_BASE, kind, 0
    kind, i = _bounded_fault(twist, max_rate)
    if kind != _OK:
        return _IN_TWIST, kind, i
    kind, i = _bounded_fault(acc, max_rate)
    if kind != _OK:
        return _IN_ACC, kind, i
    kind, i = _poses_fault(ref_p, ref_R, rows, max_position, tol)
    if kind != _OK:
        return _IN_REF, kind, i
    kind, i = _bounded_fault(ref_twist, max_rate)
    if kind != _OK:
        return _IN_REF_TWIST, kind, i
    kind, i = _bounded_fault(ref_acc, max_rate)
    if kind != _OK:
        return _IN_REF_ACC, kind, i
    return _OK, _OK, -1


@njit(cache=True, nogil=True)
def _guard_tick(
    q_joint, q_bounds, dq, p, R, twist, acc, ref_p, ref_R, rows, ref_twist, ref_acc, q, last,
    ff, gravity_world, gravity_base,
):  # fmt: skip
    """``_tick_fault`` as one int, ``where | kind << 4 | (index + 1) << 8`` (0: no fault), and,
    on a valid tick: with a non-empty ``last``, the state the torque-level safe command holds
    copied into it (q, R row by row, p, then the twist and the acceleration where given); with
    a non-empty ``ff``, the free-flyer inputs of the torque terms written into it and R^T g into
    ``gravity_base`` (``_terms_kernels.fill_free_flyer``, gravity ``gravity_world``)."""
    where, kind, i = _tick_fault(
        q_joint, q_bounds, dq, p, R, twist, acc, ref_p, ref_R, rows, ref_twist, ref_acc
    )
    if where != _OK:
        return where | kind << 4 | (i + 1) << 8
    if last.shape[0]:
        k = 0
        for j in range(q.shape[0]):
            last[k] = q[j]
            k += 1
        for a in range(3):
            for b in range(3):
                last[k] = R[a, b]
                k += 1
        for a in range(3):
            last[k] = p[a]
            k += 1
        for j in range(twist.shape[0]):
            last[k] = twist[j]
            k += 1
        for j in range(acc.shape[0]):
            last[k] = acc[j]
            k += 1
    if ff.shape[0]:
        fill_free_flyer(twist, acc, R, gravity_world, q, dq, ff, gravity_base)
    return _OK


@njit(cache=True, nogil=True)
def _rotations_fault(rotations: np.ndarray, count: int, tol: float) -> int:
    for i in range(count):
        if _rotation_fault(rotations[i], tol) != _OK:
            return i
    return -1
