"""Calibration of :class:`~swell.estimate.pose_filter.PoseFixFilter` on a log: each measured
DOF's jerk density ``q`` and (unless given) fix variance ``r`` by maximum likelihood of the
filter's innovations (prediction-error decomposition, thesis App. A Eqs. (1)-(6) per DOF), with
``scipy.optimize`` on (log q, log r) from the best point of a coarse grid; standard errors of
the logs from the numerical Hessian. See :mod:`swell.estimate.pose_filter` for the filter.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np
from scipy import optimize

from swell.errors import InvalidArgumentError, MotionDataError
from swell.estimate.pose_filter import _ANGULAR, PoseFilterConfig
from swell.estimate.white_jerk import log_likelihood
from swell.motion.trajectory import DOF_NAMES

if TYPE_CHECKING:
    from swell.motion import BaseTrajectory

__all__ = ["DEFAULT_UNFITTED", "fit_pose_filter"]


#: q and r of DOFs a log does not measure, unless ``base`` gives them
DEFAULT_UNFITTED = PoseFilterConfig(jerk_psd=(1.0,) * 6, fix_variance=(1.0,) * 6)


def _fit_dof(
    t: np.ndarray,
    z: np.ndarray,
    x0: np.ndarray,
    P0: np.ndarray,
    wrap: bool,
    burn: int,
    r_fixed: float | None,
    name: str,
) -> dict:
    """ML fit of (log q[, log r]) for one DOF; returns q, r and the report."""
    good = np.isfinite(z)
    if good.sum() < burn + 10:
        raise MotionDataError(
            f"DOF {name!r} has {int(good.sum())} finite samples; the fit needs at least "
            f"{burn + 10}",
            source="fit_pose_filter",
        )
    zg, tg = z[good], t[good]
    if np.ptp(zg) == 0:
        raise MotionDataError(
            f"DOF {name!r} is constant in the log: there is nothing to fit (leave it out of dofs)",
            source="fit_pose_filter",
        )
    dt = float(np.median(np.diff(tg)))
    d1 = np.diff(zg)
    d3 = np.diff(zg, 3)
    # scales: all of the third differences explained by jerk; all of the first by noise
    q_scale = max(float(np.var(d3)) / dt**5, 1e-300)
    r_scale = max(0.5 * float(np.var(d1)), 1e-300)

    def nll(theta: np.ndarray) -> float:
        q = math.exp(theta[0])
        r = r_fixed if r_fixed is not None else math.exp(theta[1])
        v = -log_likelihood(t, z, q, r, x0, P0, wrap=wrap, burn=burn)
        return v if math.isfinite(v) else 1e300

    lq = math.log(q_scale) + np.arange(-12.0, 2.5, 1.0)
    lr = [math.log(r_fixed)] if r_fixed is not None else math.log(r_scale) + np.arange(-14, 1.0)
    grid = [(a, b) for a in lq for b in lr]
    start = min(grid, key=lambda p: nll(np.array(p)))
    lo_q, hi_q = math.log(q_scale) - 40.0, math.log(q_scale) + 10.0
    if r_fixed is None:
        x_start = np.array(start)
        bounds = [(lo_q, hi_q), (math.log(r_scale) - 40.0, math.log(r_scale) + 3.0)]
    else:
        x_start = np.array(start[:1])
        bounds = [(lo_q, hi_q)]
    res = optimize.minimize(nll, x_start, method="L-BFGS-B", bounds=bounds)
    theta = res.x
    # standard errors of the logs from the numerical Hessian of -log L
    k = theta.size
    hstep = 1e-3
    H = np.empty((k, k))
    f0 = nll(theta)
    for a in range(k):
        for b in range(k):
            ea, eb = hstep * np.eye(k)[a], hstep * np.eye(k)[b]
            H[a, b] = (
                nll(theta + ea + eb)
                - nll(theta + ea - eb)
                - nll(theta - ea + eb)
                + nll(theta - ea - eb)
            ) / (4 * hstep * hstep)
    try:
        cov = np.linalg.inv(H)
        se = np.sqrt(np.where(np.diag(cov) > 0, np.diag(cov), np.nan))
    except np.linalg.LinAlgError:
        se = np.full(k, np.nan)
    at_bound = any(
        abs(theta[j] - bounds[j][0]) < 1e-6 or abs(theta[j] - bounds[j][1]) < 1e-6 for j in range(k)
    )
    q = math.exp(theta[0])
    r = r_fixed if r_fixed is not None else math.exp(theta[1])
    return {
        "q": q,
        "r": r,
        "r_fitted": r_fixed is None,
        "log_likelihood": -f0,
        "samples": int(good.sum()),
        "std_log_q": float(se[0]),
        "std_log_r": float(se[1]) if r_fixed is None else None,
        "converged": bool(res.success),
        "at_bound": bool(at_bound),
        "message": str(res.message),
    }


def fit_pose_filter(
    trajectory: BaseTrajectory,
    *,
    dofs: Sequence[str] | None = None,
    fix_variance: Mapping[str, float] | None = None,
    base: PoseFilterConfig | None = None,
    burn: int | None = None,
) -> PoseFilterConfig:
    """Fit ``q`` (and ``r``) of each DOF by maximum likelihood of the innovations over a log.

    The samples of ``trajectory`` are taken as the fixes, at their own times (read the log
    without resampling, e.g. ``read(path, "tank-pose-csv", rate=None)``, so the filter sees the
    real intervals and no interpolated values). ``dofs`` defaults to
    ``metadata["measured_dofs"]``; asking for a DOF the log does not measure is an error.
    ``fix_variance`` fixes ``r`` for the DOFs it names (m^2, rad^2) and only ``q`` is fitted
    there. DOFs not fitted take ``q``, ``r`` from ``base`` (default ``q = 1``, ``r = 1`` in SI),
    as do the priors, ``rewind_depth`` and (unless ``burn`` is given) ``likelihood_burn``.

    Returns the config, with ``fit_report`` holding per DOF: ``q``, ``r``, the maximised
    log-likelihood, samples, standard errors of ``log q`` and ``log r`` (numerical Hessian),
    ``converged`` and ``at_bound``.

    A limit worth knowing: the white-noise-jerk model is not the motion (waves are narrow-band),
    and where a DOF moves no more than its fix noise the likelihood hardly sees the motion and
    can drive ``q`` towards zero; the filter is then overconfident on that DOF (on the
    ``antarctic_auv`` preset's yaw, 0.003 rad rms, with 0.003 rad fix noise, the fitted q was
    4e-15 and the NEES about 90 instead of 1). The report flags it: ``std_log_q`` is then of
    order 1 or more (about 0.04 for a well-determined q on a few thousand fixes).
    """
    base = base or DEFAULT_UNFITTED
    burn = base.likelihood_burn if burn is None else int(burn)
    measured = list(trajectory.metadata.get("measured_dofs", DOF_NAMES))
    dofs = list(measured if dofs is None else dofs)
    unknown = [d for d in dofs if d not in DOF_NAMES]
    if unknown:
        raise InvalidArgumentError(f"unknown DOF(s) {unknown}; DOFs are {DOF_NAMES}", name="dofs")
    missing = [d for d in dofs if d not in measured]
    if missing:
        raise InvalidArgumentError(
            f"DOF(s) {missing} are not measured in this log (measured: {measured})", name="dofs"
        )
    fix_variance = dict(fix_variance or {})
    stray = [d for d in fix_variance if d not in dofs]
    if stray:
        raise InvalidArgumentError(
            f"fix_variance names DOF(s) {stray} that are not fitted (dofs: {dofs})",
            name="fix_variance",
        )
    series = trajectory.dof_series()
    t = np.asarray(trajectory.t, dtype=float)
    q = list(base.jerk_psd)
    r = list(base.fix_variance)
    report: dict = {}
    for d in dofs:
        i = DOF_NAMES.index(d)
        x0, P0 = base.prior(i)
        rf = fix_variance.get(d)
        if rf is not None and not (math.isfinite(rf) and rf > 0):
            raise InvalidArgumentError(
                f"fix_variance[{d!r}] = {rf!r}; must be a positive variance", name="fix_variance"
            )
        rep = _fit_dof(t, series[d], x0, P0, bool(_ANGULAR[i]), burn, rf, d)
        q[i], r[i] = rep["q"], rep["r"]
        report[d] = rep
    return PoseFilterConfig(
        jerk_psd=tuple(q),
        fix_variance=tuple(r),
        initial_std_linear=base.initial_std_linear,
        initial_std_angular=base.initial_std_angular,
        rewind_depth=base.rewind_depth,
        likelihood_burn=burn,
        fit_report={
            "dofs": report,
            "source": str(trajectory.metadata.get("source", "")),
            "t_range_s": [float(t[0]), float(t[-1])],
            "burn": burn,
        },
    )
