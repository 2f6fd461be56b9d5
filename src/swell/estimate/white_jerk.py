"""The constant-acceleration (white-noise jerk) Kalman filter for one DOF, at irregular times.

State ``x = [y, dy/dt, d^2y/dt^2]`` of one scalar coordinate ``y`` (a position in m or an angle
in rad), driven by a continuous white-noise jerk of power spectral density ``q``
(``E[j(t) j(s)] = q delta(t - s)``; units m^2/s^5 or rad^2/s^5) and observed directly,
``z = y + v`` with ``v ~ N(0, r)``.

Over an interval ``dt`` (any positive value: fixes arrive at irregular times) the exact
discretisation of that model is (Bar-Shalom, Li & Kirubarajan, *Estimation with Applications
to Tracking and Navigation*, 2001, Section 6.2.3)

    A(dt) = [[1, dt, dt^2/2],          Q(dt) = q [[dt^5/20, dt^4/8, dt^3/6],
             [0,  1, dt    ],                     [dt^4/8,  dt^3/3, dt^2/2],
             [0,  0, 1     ]],                    [dt^3/6,  dt^2/2, dt    ]],

and one filter step is the Kalman filter of thesis Appendix A with ``C = [1, 0, 0]`` and
``Sigma_s = r``:

    x(k+1|k)   = A x(k|k)                                      (1)
    P(k+1|k)   = A P(k|k) A^T + Q(dt)                          (2), plus the process noise
    nu         = z(k+1) - C x(k+1|k),  s = C P(k+1|k) C^T + r  (3), the innovation
    K          = P(k+1|k) C^T / s                              (4)
    x(k+1|k+1) = x(k+1|k) + K nu                               (5)
    P(k+1|k+1) = P(k+1|k) - K s K^T                            (6), equal to (I - K C) P(k+1|k)

The thesis's Eq. (2) carries no process-noise term (its ARMA states are deterministic between
samples); a motion model needs one, and Q(dt) is it. Eq. (6) is written as ``P - K s K^T``,
which equals ``(I - K C) P`` and stays symmetric in floating point.

The exact Gaussian log-likelihood of the innovations (prediction-error decomposition; Harvey,
*Forecasting, Structural Time Series Models and the Kalman Filter*, 1989, Eq. 3.4.7) is

    log L = -1/2 sum_k ( log(2 pi s_k) + nu_k^2 / s_k ),

summed over the measured samples after the first ``burn`` of them (the first innovations
mostly measure the broad prior, not the model). A NaN measurement is "not measured": the
filter predicts through it and it adds nothing to the likelihood. With ``wrap`` the innovation
is wrapped to [-pi, pi) (for angles: the state stays continuous, unwrapped, whatever the
measurement's branch).

The loops are compiled with numba (the likelihood is evaluated hundreds of times by
:func:`swell.estimate.pose_filter_fit.fit_pose_filter`); :class:`swell.estimate.PoseFixFilter`
calls the same :func:`step` per DOF. ``tests/test_estimate_pose_filter.py`` checks states,
covariances and log-likelihood against statsmodels' state-space Kalman filter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from swell.errors import InvalidArgumentError

__all__ = [
    "SeriesFilterResult",
    "filter_series",
    "log_likelihood",
    "process_noise",
    "step",
    "transition",
]

TWO_PI = 2.0 * math.pi


def transition(dt: float) -> np.ndarray:
    """``A(dt)``, the constant-acceleration state transition (module docstring), (3, 3)."""
    return np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])


def process_noise(dt: float, q: float) -> np.ndarray:
    """``Q(dt)``, the discrete process noise of a white-noise jerk of PSD ``q`` over ``dt``."""
    d2, d3 = dt * dt, dt * dt * dt
    return q * np.array(
        [
            [d3 * d2 / 20.0, d2 * d2 / 8.0, d3 / 6.0],
            [d2 * d2 / 8.0, d3 / 3.0, d2 / 2.0],
            [d3 / 6.0, d2 / 2.0, dt],
        ]
    )


@njit(cache=True, nogil=True)
def _predict(x: np.ndarray, P: np.ndarray, dt: float, q: float) -> None:
    """Eqs. (1)-(2) with Q(dt), in place."""
    if dt == 0.0:
        return
    h2 = 0.5 * dt * dt
    x[0] = x[0] + dt * x[1] + h2 * x[2]
    x[1] = x[1] + dt * x[2]
    # A P A^T with the upper-triangular A, on the symmetric P's six entries
    a, b, c = P[0, 0], P[0, 1], P[0, 2]
    d, e, f = P[1, 1], P[1, 2], P[2, 2]
    # T = A P (rows of A applied to P's columns)
    t00, t01, t02 = a + dt * b + h2 * c, b + dt * d + h2 * e, c + dt * e + h2 * f
    t11, t12 = d + dt * e, e + dt * f
    # A P A^T = T A^T
    P[0, 0] = t00 + dt * t01 + h2 * t02
    P[0, 1] = t01 + dt * t02
    P[0, 2] = t02
    P[1, 1] = t11 + dt * t12
    P[1, 2] = t12
    P[2, 2] = f
    P[1, 0] = P[0, 1]
    P[2, 0] = P[0, 2]
    P[2, 1] = P[1, 2]
    d2 = dt * dt
    d3 = d2 * dt
    P[0, 0] += q * d3 * d2 / 20.0
    P[0, 1] += q * d2 * d2 / 8.0
    P[1, 0] += q * d2 * d2 / 8.0
    P[0, 2] += q * d3 / 6.0
    P[2, 0] += q * d3 / 6.0
    P[1, 1] += q * d3 / 3.0
    P[1, 2] += q * d2 / 2.0
    P[2, 1] += q * d2 / 2.0
    P[2, 2] += q * dt


@njit(cache=True, nogil=True)
def _correct(x: np.ndarray, P: np.ndarray, z: float, r: float, wrap: bool) -> tuple[float, float]:
    """Eqs. (3)-(6) in place; returns the innovation and its variance."""
    nu = z - x[0]
    if wrap:
        nu = nu - TWO_PI * math.floor((nu + math.pi) / TWO_PI)
    s = P[0, 0] + r
    k0, k1, k2 = P[0, 0] / s, P[1, 0] / s, P[2, 0] / s
    x[0] += k0 * nu
    x[1] += k1 * nu
    x[2] += k2 * nu
    p00, p01, p02 = P[0, 0], P[0, 1], P[0, 2]
    P[0, 0] -= k0 * p00
    P[0, 1] -= k0 * p01
    P[0, 2] -= k0 * p02
    P[1, 1] -= k1 * p01
    P[1, 2] -= k1 * p02
    P[2, 2] -= k2 * p02
    P[1, 0] = P[0, 1]
    P[2, 0] = P[0, 2]
    P[2, 1] = P[1, 2]
    return nu, s


@njit(cache=True, nogil=True)
def step(
    x: np.ndarray, P: np.ndarray, dt: float, q: float, z: float, r: float, wrap: bool
) -> tuple[float, float]:
    """One predict (over ``dt`` >= 0) and, unless ``z`` is NaN, one correction, in place.

    Returns the innovation and its variance (NaN and the predicted ``P[0, 0] + r`` when ``z``
    is NaN).
    """
    _predict(x, P, dt, q)
    if math.isnan(z):
        return math.nan, P[0, 0] + r
    return _correct(x, P, z, r, wrap)


@njit(cache=True, nogil=True)
def _run(t, z, q, r, x0, P0, wrap, xs, Ps, nus, ss):
    x = x0.copy()
    P = P0.copy()
    for k in range(t.size):
        dt = t[k] - t[k - 1] if k > 0 else 0.0
        nu, s = step(x, P, dt, q, z[k], r, wrap)
        xs[k] = x
        Ps[k] = P
        nus[k] = nu
        ss[k] = s


@njit(cache=True, nogil=True)
def _loglik(t, z, q, r, x0, P0, wrap, burn):
    x = x0.copy()
    P = P0.copy()
    total = 0.0
    seen = 0
    for k in range(t.size):
        dt = t[k] - t[k - 1] if k > 0 else 0.0
        nu, s = step(x, P, dt, q, z[k], r, wrap)
        if math.isnan(nu):
            continue
        seen += 1
        if seen > burn:
            total -= 0.5 * (math.log(TWO_PI * s) + nu * nu / s)
    return total


@dataclass(frozen=True)
class SeriesFilterResult:
    """The filter run over one series: filtered states ``x(k|k)`` (N, 3), covariances
    ``P(k|k)`` (N, 3, 3), innovations ``nu`` and their variances ``s`` (N,; NaN innovation where
    the sample was NaN), and the log-likelihood (module docstring) after ``burn`` samples."""

    states: np.ndarray
    covariances: np.ndarray
    innovations: np.ndarray
    innovation_variances: np.ndarray
    log_likelihood: float


def _inputs(t, z, q, r, x0, P0):
    t = np.ascontiguousarray(t, dtype=float)
    z = np.ascontiguousarray(z, dtype=float)
    if t.ndim != 1 or z.shape != t.shape or t.size == 0:
        raise InvalidArgumentError(
            f"t and z must be 1-D of one length, got shapes {t.shape} and {z.shape}", name="z"
        )
    if not np.isfinite(t).all() or np.any(np.diff(t) < 0):
        raise InvalidArgumentError("t must be finite and non-decreasing", name="t")
    if np.isinf(z).any():
        raise InvalidArgumentError("z has infinite values (NaN marks 'not measured')", name="z")
    if not (math.isfinite(q) and q >= 0 and math.isfinite(r) and r > 0):
        raise InvalidArgumentError(f"need q >= 0 and r > 0, finite; got q={q}, r={r}", name="q")
    x0 = np.ascontiguousarray(x0, dtype=float)
    P0 = np.ascontiguousarray(P0, dtype=float)
    if x0.shape != (3,) or P0.shape != (3, 3):
        raise InvalidArgumentError(
            f"x0 must be (3,) and P0 (3, 3), got {x0.shape} and {P0.shape}", name="x0"
        )
    return t, z, float(q), float(r), x0, P0


def filter_series(
    t: np.ndarray,
    z: np.ndarray,
    q: float,
    r: float,
    x0: np.ndarray,
    P0: np.ndarray,
    *,
    wrap: bool = False,
    burn: int = 0,
) -> SeriesFilterResult:
    """Run the filter over measurements ``z`` (NaN = not measured) at times ``t`` (s,
    non-decreasing). ``x0``, ``P0`` are the prior of the state at ``t[0]``, before ``z[0]``."""
    t, z, q, r, x0, P0 = _inputs(t, z, q, r, x0, P0)
    n = t.size
    xs, Ps, nus, ss = np.empty((n, 3)), np.empty((n, 3, 3)), np.empty(n), np.empty(n)
    _run(t, z, q, r, x0, P0, wrap, xs, Ps, nus, ss)
    measured = np.flatnonzero(np.isfinite(nus))[burn:]
    ll = -0.5 * float(np.sum(np.log(TWO_PI * ss[measured]) + nus[measured] ** 2 / ss[measured]))
    return SeriesFilterResult(xs, Ps, nus, ss, ll)


def log_likelihood(
    t: np.ndarray,
    z: np.ndarray,
    q: float,
    r: float,
    x0: np.ndarray,
    P0: np.ndarray,
    *,
    wrap: bool = False,
    burn: int = 0,
) -> float:
    """The exact Gaussian log-likelihood of the innovations (module docstring), without storing
    the states: what a maximum-likelihood fit evaluates."""
    t, z, q, r, x0, P0 = _inputs(t, z, q, r, x0, P0)
    return float(_loglik(t, z, q, r, x0, P0, wrap, int(burn)))
