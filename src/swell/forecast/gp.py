"""Gaussian-process regression on a moving window (thesis Section 3.4, Eqs. 3.31-3.37).

The last ``window`` samples, indexed by their time relative to the newest sample, are the
training set of a GP with a constant mean (3.37) and one of three kernels:

``"matern"``  Matern, nu = 3/2 (3.34)
``"rq"``      rational quadratic (3.35)
``"prq"``     periodic rational quadratic: scikit-learn's ``ExpSineSquared * RationalQuadratic``,
              the quasi-periodic form of (3.36) (a periodic kernel whose shape may drift, with
              an RQ envelope)

each times a ``ConstantKernel`` amplitude ``h^2`` plus a ``WhiteKernel`` for sensor noise.
Hyperparameters maximise the log marginal likelihood (scikit-learn's L-BFGS with
``restarts`` random restarts) on the last ``fit_window`` samples (thesis: 600), after
normalising them to zero mean and unit variance.

Forecasts (3.32)-(3.33)
    The conditional mean and variance at leads ``h dt`` given the window, with the constant mean
    estimated by generalised least squares (and its uncertainty added to the variance). For a
    Gaussian process, iterating one-step forecasts while propagating their full uncertainty
    gives exactly this joint conditional at every lead, so all leads are computed in one solve.
    Because the training times relative to "now" are the same every tick, the predictor is a
    fixed linear map of the window and a fixed variance vector until the next hyperparameter
    refit: a forecast costs one matrix-vector product. Samples are assumed evenly spaced ``dt``
    apart (resample first otherwise). The variance is that of the next *measurement* (the
    white-noise term included).

Hyperparameter fitting costs seconds, so it is not done every tick: once when ``fit_window``
samples have arrived, then every ``refit_every`` samples if set (``None``: never again; call
:meth:`GaussianProcess.refit` yourself, e.g. from a background thread between control ticks).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from sklearn.gaussian_process.kernels import Kernel

from swell._extras import require
from swell.errors import InvalidArgumentError, NotReadyError
from swell.forecast.base import (
    RandomWalkWarmup,
    check_dt,
    check_nan_policy,
    check_positive_int,
    check_steps,
    logger,
    sample_is_missing,
)

__all__ = ["GaussianProcess", "make_kernel", "KERNELS"]

KERNELS = ("matern", "rq", "prq")


def make_kernel(name: str, dt: float, window: int, period: float | None = None) -> Kernel:
    """The scikit-learn kernel for ``name`` (Eqs. 3.34-3.36) on a normalised signal.

    ``period`` seeds the periodicity of ``"prq"`` (seconds), which is then bounded to
    ``[0.6, 1.6]`` times it (the periodogram finds the dominant period; the likelihood refines
    it). The white-noise level is bounded below by 1e-6 of the signal variance, which keeps the
    kernel matrix well conditioned on smooth, noise-free signals.
    """
    from sklearn.gaussian_process.kernels import (
        ConstantKernel,
        ExpSineSquared,
        Matern,
        RationalQuadratic,
        WhiteKernel,
    )

    span = window * dt
    ls_bounds = (max(dt, 1e-6), 1e3 * span)
    amp = ConstantKernel(1.0, (1e-3, 1e3))
    white = WhiteKernel(1e-3, (1e-6, 1.0))
    if name == "matern":
        return amp * Matern(length_scale=0.2 * span, length_scale_bounds=ls_bounds, nu=1.5) + white
    if name == "rq":
        rq = RationalQuadratic(
            length_scale=0.2 * span,
            alpha=1.0,
            length_scale_bounds=ls_bounds,
            alpha_bounds=(1e-3, 1e3),
        )
        return amp * rq + white
    if name == "prq":
        T = period if period is not None else 0.25 * span
        T = float(np.clip(T, 2.5 * dt, 2 * span))
        per = ExpSineSquared(
            length_scale=1.0,
            periodicity=T,
            length_scale_bounds=(1e-2, 1e2),
            periodicity_bounds=(max(2 * dt, 0.6 * T), 1.6 * T),
        )
        rq = RationalQuadratic(
            length_scale=span, alpha=1.0, length_scale_bounds=ls_bounds, alpha_bounds=(1e-3, 1e3)
        )
        return amp * per * rq + white
    raise InvalidArgumentError(f"unknown GP kernel {name!r}; known: {KERNELS}", name="kernel")


def _bounded_lbfgs(max_iter: int):
    """scikit-learn optimizer callable: L-BFGS-B on the log marginal likelihood, capped."""

    def optimizer(
        obj_func: Callable, initial_theta: np.ndarray, bounds: np.ndarray
    ) -> tuple[np.ndarray, float]:
        from scipy.optimize import minimize

        r = minimize(
            obj_func,
            initial_theta,
            method="L-BFGS-B",
            jac=True,
            bounds=bounds,
            options={"maxiter": max_iter},
        )
        return r.x, r.fun

    return optimizer


class GaussianProcess:
    """GP forecaster over time on a moving window (Eqs. 3.31-3.37).

    Parameters
    ----------
    kernel:
        ``"matern"``, ``"rq"`` or ``"prq"``.
    window:
        Training window l in samples (thesis: 100 = 2 s at 50 Hz).
    dt:
        Sample period (s).
    fit_window:
        Samples used to fit the hyperparameters (thesis: 600); at least ``window``.
    refit_every:
        Refit the hyperparameters every this many samples; ``None`` fits once.
    restarts:
        Random restarts of the marginal-likelihood optimiser.
    seed:
        Seed of the restarts.
    max_iter:
        L-BFGS-B iterations per optimisation (scikit-learn's default optimiser runs to
        convergence, which on quasi-periodic kernels can take minutes).
    nan_policy:
        ``"raise"`` or ``"predict"`` (the one-step forecast stands in for a missing sample).

    Not ``ready`` until ``fit_window`` samples have arrived and the first fit is done; before
    that, last value with random-walk variance.
    """

    def __init__(
        self,
        kernel: str = "matern",
        window: int = 100,
        dt: float = 0.02,
        fit_window: int | None = 600,
        refit_every: int | None = None,
        restarts: int = 2,
        seed: int = 0,
        nan_policy: str = "raise",
        max_iter: int = 60,
    ) -> None:
        require("sklearn", extra="gp", feature="the Gaussian-process forecaster (gp:...)")
        if kernel not in KERNELS:
            raise InvalidArgumentError(
                f"unknown GP kernel {kernel!r}; known: {KERNELS}", name="kernel"
            )
        check_dt(dt)
        if int(window) != window or window < 3:
            raise InvalidArgumentError(
                f"window must be an integer >= 3, got {window!r}", name="window"
            )
        fit_window = window if fit_window is None else int(fit_window)
        if fit_window < window:
            raise InvalidArgumentError(
                f"fit_window ({fit_window}) must be >= window ({window})", name="fit_window"
            )
        if refit_every is not None:
            check_positive_int(refit_every, "refit_every")
        self.kernel = kernel
        self.window = int(window)
        self.dt = float(dt)
        self.fit_window = fit_window
        self.refit_every = refit_every
        self.restarts = int(restarts)
        self.max_iter = int(max_iter)
        self.seed = int(seed)
        self.nan_policy = check_nan_policy(nan_policy)
        self._cap = max(self.window, self.fit_window)
        self.reset()

    def __repr__(self) -> str:
        return f"GaussianProcess({self.kernel!r}, window={self.window}, dt={self.dt})"

    def reset(self) -> None:
        self._buf = np.zeros(2 * self._cap)
        self._count = 0
        self._since_fit = 0
        self._warm = RandomWalkWarmup()
        self.kernel_ = None
        self._scale2 = 1.0
        self._plans: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self.n_missing = 0
        self.n_fits = 0
        self.log_marginal_likelihood_ = float("nan")

    @property
    def ready(self) -> bool:
        return self.kernel_ is not None

    def _recent(self, n: int) -> np.ndarray:
        n = min(n, self._count)
        end = self._count % self._cap + self._cap
        return self._buf[end - n : end]

    @property
    def kernel_params(self) -> dict:
        """Fitted hyperparameters (``k1__...`` names of scikit-learn), with time in seconds."""
        if self.kernel_ is None:
            raise NotReadyError("GaussianProcess has not been fitted yet (not ready)")
        return self.kernel_.get_params(deep=True)

    @property
    def period(self) -> float | None:
        """Fitted periodicity in seconds (``"prq"`` only)."""
        if self.kernel_ is None or self.kernel != "prq":
            return None
        for k, v in self.kernel_params.items():
            if k.endswith("periodicity"):
                return float(v)
        return None

    # ------------------------------------------------------------------ fitting
    def refit(self) -> None:
        """Fit the hyperparameters on the last ``fit_window`` samples (log marginal likelihood)."""
        import warnings

        from sklearn.exceptions import ConvergenceWarning
        from sklearn.gaussian_process import GaussianProcessRegressor

        y = self._recent(self.fit_window).copy()
        sd = float(np.std(y))
        if not sd > 0:
            raise InvalidArgumentError(
                f"GaussianProcess: the last {y.size} samples are constant; cannot fit kernel "
                "hyperparameters to a constant signal",
                name="y",
            )
        yn = (y - y.mean()) / sd
        tau = ((np.arange(y.size) - (y.size - 1)) * self.dt)[:, None]
        period = None
        if self.kernel == "prq":
            from swell.forecast.fourier import estimate_fundamental

            period = 2 * math.pi / estimate_fundamental(y, self.dt, 1)
        k0 = (
            self.kernel_
            if self.kernel_ is not None
            else make_kernel(self.kernel, self.dt, self.window, period)
        )
        gpr = GaussianProcessRegressor(
            k0,
            alpha=1e-10,
            optimizer=_bounded_lbfgs(self.max_iter),
            n_restarts_optimizer=self.restarts,
            random_state=self.seed,
        )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            gpr.fit(tau, yn)
        self.kernel_ = gpr.kernel_
        self.log_marginal_likelihood_ = float(gpr.log_marginal_likelihood_value_)
        self._scale2 = sd * sd
        self._plans = {}
        self._since_fit = 0
        self.n_fits += 1
        logger.debug("GP %s fitted: %s", self.kernel, self.kernel_)

    def _plan(self, steps: int) -> tuple[np.ndarray, np.ndarray]:
        """Linear predictor F (steps x window) and variance (steps,) for the current kernel."""
        plan = self._plans.get(steps)
        if plan is not None:
            return plan
        from scipy.linalg import cho_factor, cho_solve

        W, dt = self.window, self.dt
        tw = ((np.arange(W) - (W - 1)) * dt)[:, None]
        tf = (np.arange(1, steps + 1) * dt)[:, None]
        k = self.kernel_
        K = k(tw) + 1e-10 * np.eye(W)
        Ks = k(tw, tf)  # (W, L); the white-noise term is zero between distinct times
        kss = k.diag(tf)  # includes the white-noise (sensor) variance
        cf = cho_factor(K, lower=True, check_finite=False)
        one = np.ones(W)
        Ki1 = cho_solve(cf, one, check_finite=False)
        KiKs = cho_solve(cf, Ks, check_finite=False)
        s1 = float(one @ Ki1)
        g = Ki1 / s1  # GLS weights of the constant mean (Eq. 3.37)
        u = 1.0 - Ks.T @ Ki1  # (L,)
        F = KiKs.T + np.outer(u, g)  # Eq. 3.32 with the GLS mean
        var = kss - np.einsum("wl,wl->l", Ks, KiKs) + u * u / s1  # Eq. 3.33 + mean uncertainty
        var = np.maximum(var, 1e-12) * self._scale2
        self._plans[steps] = (F, var)
        return F, var

    # ------------------------------------------------------------------ update / forecast
    def update(self, y: float) -> None:
        y = float(y)
        if sample_is_missing(y, "GaussianProcess", self._count, self.nan_policy):
            self.n_missing += 1
            if self.kernel_ is not None:
                y = float(self.forecast(1)[0][0])
            elif self._warm.n:
                y = self._warm.last
            else:
                return
        i = self._count % self._cap
        self._buf[i] = y
        self._buf[i + self._cap] = y
        self._count += 1
        self._since_fit += 1
        if self.kernel_ is None:
            self._warm.push(y)
            if self._count >= self._cap:
                self.refit()
        elif self.refit_every is not None and self._since_fit >= self.refit_every:
            self.refit()

    def forecast(self, steps: int) -> tuple[np.ndarray, np.ndarray]:
        """Mean and variance for leads 1..steps (Eqs. 3.32-3.33)."""
        steps = check_steps(steps)
        if self.kernel_ is None:
            return self._warm.forecast(steps, "GaussianProcess")
        F, var = self._plan(steps)
        mean = F @ self._recent(self.window)
        return mean, var.copy()
