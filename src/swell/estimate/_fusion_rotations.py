"""Small rotation helpers of the estimator's compiled kernels (numba): quaternion to rotation
matrix, the exponential map to a quaternion, the quaternion product, and ``-[R f]x``.

Quaternions are (x, y, z, w), Pinocchio's order; the conventions are those of
:mod:`swell.estimate._fusion_kernels` (Solà 2017).
"""

from __future__ import annotations

import numpy as np
from numba import njit


# ---------------------------------------------------------------------------- numba helpers
@njit(cache=True, nogil=True)
def _quat_to_rot(q: np.ndarray, R: np.ndarray) -> None:
    x, y, z, w = q[0], q[1], q[2], q[3]
    R[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    R[0, 1] = 2.0 * (x * y - z * w)
    R[0, 2] = 2.0 * (x * z + y * w)
    R[1, 0] = 2.0 * (x * y + z * w)
    R[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    R[1, 2] = 2.0 * (y * z - x * w)
    R[2, 0] = 2.0 * (x * z - y * w)
    R[2, 1] = 2.0 * (y * z + x * w)
    R[2, 2] = 1.0 - 2.0 * (x * x + y * y)


@njit(cache=True, nogil=True)
def _exp_quat(phi0: float, phi1: float, phi2: float, out: np.ndarray) -> None:
    """q{phi}: the unit quaternion (x, y, z, w) of the rotation vector phi (Solà Eq. (101))."""
    th = np.sqrt(phi0 * phi0 + phi1 * phi1 + phi2 * phi2)
    if th < 1e-8:
        s = 0.5 - th * th / 48.0
        c = 1.0 - th * th / 8.0
    else:
        s = np.sin(0.5 * th) / th
        c = np.cos(0.5 * th)
    out[0] = s * phi0
    out[1] = s * phi1
    out[2] = s * phi2
    out[3] = c


@njit(cache=True, nogil=True)
def _quat_mul(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """Hamilton product a (x) b, (x, y, z, w) storage, renormalised."""
    x = a[3] * b[0] + a[0] * b[3] + a[1] * b[2] - a[2] * b[1]
    y = a[3] * b[1] - a[0] * b[2] + a[1] * b[3] + a[2] * b[0]
    z = a[3] * b[2] + a[0] * b[1] - a[1] * b[0] + a[2] * b[3]
    w = a[3] * b[3] - a[0] * b[0] - a[1] * b[1] - a[2] * b[2]
    n = np.sqrt(x * x + y * y + z * z + w * w)
    out[0] = x / n
    out[1] = y / n
    out[2] = z / n
    out[3] = w / n


@njit(cache=True, nogil=True)
def _neg_skew_of(R: np.ndarray, f: np.ndarray, A: np.ndarray) -> None:
    """A = -[R f]x."""
    a0 = R[0, 0] * f[0] + R[0, 1] * f[1] + R[0, 2] * f[2]
    a1 = R[1, 0] * f[0] + R[1, 1] * f[1] + R[1, 2] * f[2]
    a2 = R[2, 0] * f[0] + R[2, 1] * f[1] + R[2, 2] * f[2]
    A[0, 0] = 0.0
    A[0, 1] = a2
    A[0, 2] = -a1
    A[1, 0] = -a2
    A[1, 1] = 0.0
    A[1, 2] = a0
    A[2, 0] = a1
    A[2, 1] = -a0
    A[2, 2] = 0.0
