"""The horizon's matrices and PEEC's precomputed gains (Eqs. 4.18-4.27, 4.33).

A (Eq. 4.18) and B (Eq. 4.22) in dense form, the dense closed form of Eq. 4.33 (for reference and
tests), the (L, 6) diagonal weights G and Q, and ``HorizonGains``: the per-DOF gains of the
structured solution described in ``swell.control.peec``'s docstring. Re-exported by
``swell.control.peec``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swell.errors import InvalidArgumentError


def _weights(value: float | np.ndarray, horizon: int, name: str) -> np.ndarray:
    """A weight given as a scalar, 6 per-DOF values, or 6L diagonal values, as an (L, 6) array."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        out = np.full((horizon, 6), float(arr))
    elif arr.shape == (6,):
        out = np.tile(arr, (horizon, 1))
    elif arr.shape in ((6 * horizon,), (horizon, 6)):
        out = arr.reshape(horizon, 6).copy()
    else:
        raise InvalidArgumentError(
            f"{name} must be a scalar, 6 per-DOF weights or {6 * horizon} diagonal weights "
            f"(horizon {horizon}); got shape {arr.shape}. Full (non-diagonal) weight matrices "
            "are not supported.",
            name=name,
        )
    if not np.all(np.isfinite(out)):
        raise InvalidArgumentError(f"{name} contains NaN or inf", name=name)
    return out


def horizon_matrices(horizon: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Dense A (Eq. 4.18) and B (Eq. 4.22), each 6L x 6L (for reference and tests)."""
    ones = np.tril(np.ones((horizon, horizon)))
    diff = np.eye(horizon) - np.eye(horizon, k=-1)
    return dt * np.kron(ones, np.eye(6)), np.kron(diff, np.eye(6))


def closed_form(
    errors: np.ndarray, u0: np.ndarray, G: np.ndarray, Q: np.ndarray, dt: float
) -> np.ndarray:
    """u* = (A^T G A + B^T Q B)^-1 (A^T G e + B^T Q u0) (Eq. 4.33), dense, 6L-vector.

    ``errors`` is (L, 6) (or the stacked 6L-vector e), ``u0`` the 6L-vector of Eq. 4.23 (or the
    6-vector of the current twist), G and Q are 6L x 6L matrices.
    """
    e = np.asarray(errors, dtype=float).reshape(-1)
    horizon = e.size // 6
    u0 = np.asarray(u0, dtype=float).reshape(-1)
    if u0.size == 6:
        u0 = np.concatenate([u0, np.zeros(6 * (horizon - 1))])
    A, B = horizon_matrices(horizon, dt)
    hessian = A.T @ G @ A + B.T @ Q @ B
    return np.linalg.solve(hessian, A.T @ G @ e + B.T @ Q @ u0)


@dataclass(frozen=True)
class HorizonGains:
    """Precomputed per-DOF gains of the structured solution (see module docstring)."""

    K: np.ndarray  # (L, 6)
    k0: np.ndarray  # (6,)
    S: np.ndarray  # (6,) diagonal of the reduced Hessian

    @classmethod
    def build(cls, horizon: int, dt: float, G: np.ndarray, Q: np.ndarray) -> HorizonGains:
        """The gains for (L, 6) weights G and Q, one DOF at a time: the Hessian
        H_d = dt^2 T^T diag(G_d) T + D^T diag(Q_d) D and the first row r_d of its inverse (H_d
        is symmetric), from which K, k0 and S follow (module docstring)."""
        ones = np.tril(np.ones((horizon, horizon)))
        diff = np.eye(horizon) - np.eye(horizon, k=-1)
        K = np.empty((horizon, 6))
        k0 = np.empty(6)
        S = np.empty(6)
        for d in range(6):
            hessian = dt**2 * ones.T @ (G[:, d, None] * ones) + diff.T @ (Q[:, d, None] * diff)
            r = np.linalg.solve(hessian, np.eye(horizon)[:, 0])  # first row of H^-1 (symmetric)
            K[:, d] = dt * G[:, d] * (ones @ r)
            k0[d] = r[0] * Q[0, d]
            S[d] = 1.0 / r[0]
        return cls(K, k0, S)
