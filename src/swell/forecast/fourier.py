"""Fourier series with EKF frequency tracking (thesis Section 3.3, Eqs. 3.13-3.30).

The signal is a constant plus ``m`` harmonics of a slowly varying fundamental (Eq. 3.13)::

    y(t) = c0 + sum_i r_i sin(theta_i),    theta_i advancing at i * omega   (Eq. 3.15)

Initialisation (Eqs. 3.16-3.17, 3.19)
    Once ``window`` samples have arrived, the fundamental ``omega`` is found from the
    periodogram peak of the window (zero-padded 8x), refined by a least-squares search over
    ``[0.7, 1.3] * omega``; the coefficients ``[c0, a_i, b_i]`` of the rectangular form (3.14)
    then come from the Best Linear Unbiased estimate (3.16) with white observation noise
    (``Sigma_z = s^2 I``, ``s^2`` the residual variance), whose covariance is (3.17). The
    polar state ``x = [c0, r_1..r_m, omega, theta_1..theta_m]`` (3.18) and its covariance follow
    by the Jacobian of ``r = |(a, b)|``, ``theta = atan2(b, a)`` (3.19); times are measured
    from the newest sample so ``theta_i`` is the current phase.

EKF (Eqs. 3.20-3.26, Appendix A)
    Prediction ``x <- B x`` with ``B`` of (3.22) (phases advance by ``i * omega * dt``),
    ``P <- B P B^T + Sigma_s`` (3.23); correction with the observation row ``C`` (3.25) and the
    innovation (3.26). ``Sigma_s`` is diagonal with per-step standard deviations
    ``q_level * s_y`` for c0 and each r_i, ``q_omega * omega0`` for omega and ``q_phase`` rad for
    each theta_i (``s_y`` the window's standard deviation); the thesis tuned it by hand and so
    may you.

Forecasts (Eqs. 3.27-3.30)
    ``x(t+h|t) = B^h x`` and ``Sigma(t+h|t) = B^h P B^hT + sum_{j<h} B^j Sigma_s B^jT``
    are evaluated in closed form for all leads at once (``B^h = I + h N`` with ``N^2 = 0``),
    then ``y(t+h|t) = f(x(t+h|t))`` (3.29) and
    ``var = C(t+h) Sigma(t+h|t) C(t+h)^T`` (3.30). swell adds the sensor noise variance to (3.30)
    so the interval is for the next *measurement*, which is what the evaluation compares with.
"""

from __future__ import annotations

import math

import numpy as np

from swell.errors import InvalidArgumentError, NotReadyError
from swell.forecast.base import (
    RandomWalkWarmup,
    check_dt,
    check_nan_policy,
    check_steps,
    sample_is_missing,
)

__all__ = ["FourierEKF", "estimate_fundamental", "blu_fit"]


def blu_fit(y: np.ndarray, omega: float, m: int, dt: float) -> tuple[np.ndarray, np.ndarray, float]:
    """BLU estimate of ``[c0, a_1..a_m, b_1..b_m]`` on samples ``y`` (Eqs. 3.14, 3.16, 3.17).

    Times run ``-(l-1) dt .. 0`` (the last sample is t = 0). With white observation noise the BLU
    estimate is ordinary least squares. Returns ``(beta, Sigma_beta, s2)`` with ``s2`` the
    residual variance used as ``Sigma_z = s2 I``.
    """
    y = np.asarray(y, dtype=float)
    n = y.size
    tau = (np.arange(n) - (n - 1)) * dt
    k = np.arange(1, m + 1)
    ph = np.outer(tau, k * omega)
    A = np.hstack([np.ones((n, 1)), np.sin(ph), np.cos(ph)])
    AtA = A.T @ A
    beta, *_ = np.linalg.lstsq(A, y, rcond=None)
    r = y - A @ beta
    dof = max(n - A.shape[1], 1)
    s2 = max(float(r @ r) / dof, 1e-12 * max(float(y @ y) / n, 1e-300))
    Sigma_beta = s2 * np.linalg.pinv(AtA)
    return beta, Sigma_beta, s2


def estimate_fundamental(y: np.ndarray, dt: float, m: int = 1) -> float:
    """Fundamental angular frequency (rad/s) of ``y``: periodogram peak, refined by least squares.

    The periodogram of the de-meaned window (zero-padded 8x, Hann-weighted) gives a first
    estimate; a 61-point search over ``[0.7, 1.3]`` times it then picks the frequency whose
    ``m``-harmonic least-squares fit leaves the smallest residual.
    """
    y = np.asarray(y, dtype=float)
    n = y.size
    yc = (y - y.mean()) * np.hanning(n)
    nfft = 8 * n
    spec = np.abs(np.fft.rfft(yc, nfft)) ** 2
    freqs = np.fft.rfftfreq(nfft, dt)
    lo = max(1, int(np.ceil(1.5 * nfft / n)))  # ignore periods longer than ~ the window
    k = lo + int(np.argmax(spec[lo:]))
    w0 = 2 * np.pi * freqs[k]
    grid = w0 * np.linspace(0.7, 1.3, 61)
    best, best_rss = w0, np.inf
    for w in grid:
        beta, _, s2 = blu_fit(y, w, m, dt)
        if s2 < best_rss:
            best, best_rss = w, s2
    return float(best)


class FourierEKF:
    """Fourier series with ``m`` harmonics and EKF frequency tracking (Eqs. 3.13-3.30).

    Parameters
    ----------
    m:
        Number of harmonics.
    window:
        Samples for the BLU initialisation (thesis: 400 = 8 s at 50 Hz).
    dt:
        Sample period (s).
    omega0:
        Initial fundamental (rad/s); by default estimated from the window
        (:func:`estimate_fundamental`).
    q_level, q_omega, q_phase:
        Process noise per step (see module docstring).
    sensor_var:
        Observation noise variance; default the BLU residual variance.
    omega_init_std:
        Initial standard deviation of omega as a fraction of omega0.
    nan_policy:
        ``"raise"`` or ``"predict"`` (EKF prediction without correction).

    Not ``ready`` until ``window`` samples; before that, last value with random-walk variance.
    """

    def __init__(
        self,
        m: int,
        window: int = 400,
        dt: float = 0.02,
        omega0: float | None = None,
        q_level: float = 2e-3,
        q_omega: float = 2e-4,
        q_phase: float = 2e-3,
        sensor_var: float | None = None,
        omega_init_std: float = 0.02,
        nan_policy: str = "raise",
    ) -> None:
        if int(m) != m or m < 1:
            raise InvalidArgumentError(
                f"number of harmonics m must be an integer >= 1, got {m!r}", name="m"
            )
        check_dt(dt)
        need = 2 * (2 * m + 1) + 1
        if int(window) != window or window < need:
            raise InvalidArgumentError(
                f"window={window!r} too short for m={m} harmonics: need >= {need}", name="window"
            )
        if omega0 is not None and not (omega0 > 0 and math.isfinite(omega0)):
            raise InvalidArgumentError(
                f"omega0 must be a positive angular frequency, got {omega0!r}", name="omega0"
            )
        if omega0 is not None and omega0 * m * dt >= math.pi:
            raise InvalidArgumentError(
                f"harmonic {m} of omega0={omega0} rad/s is above the Nyquist rate for dt={dt}",
                name="omega0",
            )
        self.m = int(m)
        self.window = int(window)
        self.dt = float(dt)
        self.omega0 = omega0
        self.q_level, self.q_omega, self.q_phase = float(q_level), float(q_omega), float(q_phase)
        self.sensor_var = sensor_var
        self.omega_init_std = float(omega_init_std)
        self.nan_policy = check_nan_policy(nan_policy)
        self._k = np.arange(1, self.m + 1, dtype=float)
        self.reset()

    def __repr__(self) -> str:
        return f"FourierEKF(m={self.m}, window={self.window}, dt={self.dt})"

    def reset(self) -> None:
        self._warm = RandomWalkWarmup()
        self._buf: list[float] = []
        self._x: np.ndarray | None = None
        self._P: np.ndarray | None = None
        self._Q: np.ndarray | None = None
        self._R = 0.0
        self._tick = 0
        self.n_missing = 0

    @property
    def ready(self) -> bool:
        return self._x is not None

    @property
    def omega(self) -> float:
        """Current estimate of the fundamental angular frequency (rad/s)."""
        if self._x is None:
            raise NotReadyError("FourierEKF has not been initialised yet (not ready)")
        return float(self._x[self.m + 1])

    @property
    def state(self) -> np.ndarray:
        """``[c0, r_1..r_m, omega, theta_1..theta_m]`` (Eq. 3.18)."""
        if self._x is None:
            raise NotReadyError("FourierEKF has not been initialised yet (not ready)")
        return self._x.copy()

    # ------------------------------------------------------------------ init
    def _initialise(self) -> None:
        y = np.asarray(self._buf, dtype=float)
        m, dt = self.m, self.dt
        sy = float(np.std(y))
        if sy == 0.0:
            raise InvalidArgumentError(
                f"FourierEKF: the first {self.window} samples are constant ({y[0]!r}); a Fourier "
                "series cannot be initialised on a constant signal",
                name="y",
            )
        w = self.omega0 if self.omega0 is not None else estimate_fundamental(y, dt, m)
        w = min(w, 0.99 * math.pi / (m * dt))  # keep the top harmonic below Nyquist
        beta, Sb, s2 = blu_fit(y, w, m, dt)
        c0, a, b = beta[0], beta[1 : m + 1], beta[m + 1 :]
        r = np.hypot(a, b)
        r_safe = np.maximum(r, 1e-12 * sy)
        theta = np.arctan2(b, a)
        n = 2 * m + 2
        # Jacobian d x / d beta (Eq. 3.19); omega is not part of beta
        J = np.zeros((n, 2 * m + 1))
        J[0, 0] = 1.0
        for i in range(m):
            J[1 + i, 1 + i] = a[i] / r_safe[i]
            J[1 + i, 1 + m + i] = b[i] / r_safe[i]
            J[m + 2 + i, 1 + i] = -b[i] / r_safe[i] ** 2
            J[m + 2 + i, 1 + m + i] = a[i] / r_safe[i] ** 2
        P = J @ Sb @ J.T
        Sw = np.zeros(n)
        Sw[m + 1] = (self.omega_init_std * w) ** 2
        Sw[1 : m + 1] = s2
        Sw[0] = s2
        Sw[m + 2 :] = (self.q_phase * 10) ** 2
        P += np.diag(Sw)
        # phase uncertainty from the omega uncertainty is already zero at t = 0 (newest sample)
        self._x = np.concatenate([[c0], r, [w], theta])
        self._P = 0.5 * (P + P.T)
        q = np.zeros(n)
        q[0] = (self.q_level * sy) ** 2
        q[1 : m + 1] = (self.q_level * sy) ** 2
        q[m + 1] = (self.q_omega * w) ** 2
        q[m + 2 :] = self.q_phase**2
        self._Q = np.diag(q)
        self._qdiag = q
        self._R = float(self.sensor_var) if self.sensor_var is not None else s2
        self._buf = []

    # ------------------------------------------------------------------ update
    def _predict(self) -> None:
        m = self.m
        x, P = self._x, self._P
        dth = self._k * (x[m + 1] * self.dt)
        x[m + 2 :] += dth
        x[m + 2 :] = (x[m + 2 :] + np.pi) % (2 * np.pi) - np.pi
        # B P B^T with B = I + N, N[theta_i, omega] = i dt (Eq. 3.22-3.23)
        P[m + 2 :, :] += np.outer(self._k * self.dt, P[m + 1, :])  # N P
        P[:, m + 2 :] += np.outer(P[:, m + 1], self._k * self.dt)  # (P + N P) N^T
        P += self._Q

    def update(self, y: float) -> None:
        y = float(y)
        missing = sample_is_missing(y, "FourierEKF", self._tick, self.nan_policy)
        self._tick += 1
        if self._x is None:
            if missing:
                self.n_missing += 1
                if self._warm.n == 0:
                    return
                y = self._warm.last
            self._warm.push(y)
            self._buf.append(y)
            if len(self._buf) >= self.window:
                self._initialise()
            return
        self._predict()
        if missing:
            self.n_missing += 1
            return
        m = self.m
        x, P = self._x, self._P
        r, th = x[1 : m + 1], x[m + 2 :]
        s, c = np.sin(th), np.cos(th)
        Cr = np.concatenate([[1.0], s, [0.0], r * c])  # Eq. 3.25
        innov = y - (x[0] + r @ s)  # Eq. 3.26
        PC = P @ Cr
        S = Cr @ PC + self._R
        K = PC / S
        x += K * innov
        P -= np.outer(K, PC)
        self._P = 0.5 * (P + P.T)

    # ------------------------------------------------------------------ forecast
    def forecast(self, steps: int) -> tuple[np.ndarray, np.ndarray]:
        """Mean and variance for leads 1..steps (Eqs. 3.27-3.30, closed form over leads)."""
        steps = check_steps(steps)
        if self._x is None:
            return self._warm.forecast(steps, "FourierEKF")
        m, dt = self.m, self.dt
        x, P = self._x, self._P
        h = np.arange(1, steps + 1, dtype=float)
        w = x[m + 1]
        r = x[1 : m + 1]
        th = x[m + 2 :][None, :] + np.outer(h, self._k * w * dt)  # (L, m) Eq. 3.27
        s, c = np.sin(th), np.cos(th)
        mean = x[0] + s @ r  # Eq. 3.29
        n = 2 * m + 2
        U = np.zeros((steps, n))  # C(t+h) of Eq. 3.25
        U[:, 0] = 1.0
        U[:, 1 : m + 1] = s
        U[:, m + 2 :] = r * c
        sh = (r * c) @ (self._k * dt)  # d y_h / d theta . d theta / d omega per unit lead
        G = U.copy()
        G[:, m + 1] = h * sh  # gradient through B^h = I + h N
        var = np.einsum("li,ij,lj->l", G, P, G)
        q = self._qdiag
        var += h * ((U * U) @ q)
        var += sh * sh * q[m + 1] * (h - 1) * h * (2 * h - 1) / 6.0  # Eq. 3.28 sum, closed form
        var += self._R
        np.maximum(var, 0.0, out=var)
        if not math.isfinite(float(mean.sum() + var.sum())):
            raise FloatingPointError("FourierEKF forecast is not finite; the EKF diverged")
        return mean, var
