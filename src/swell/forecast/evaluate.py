"""Rolling-origin evaluation of forecasters on any series (thesis Section 3.5, Tables 3.1-3.4).

Every model runs online over each DOF's series exactly as it would in a controller: one
``update`` per sample, and at each *origin* a forecast up to the longest lead. Origins start
after a common burn-in (the longest warm-up of the models compared, so all are scored on the
same origins) and are ``stride`` samples apart. For each model, DOF and lead the evaluation
reports Theil's U (Eq. 2.4), RMSE (2.1), sigma_SE (2.5) and the empirical coverage of the 95%
interval, before and after online calibration.

Calibration (:mod:`swell.forecast.calibration`) is applied causally to the recorded forecasts:
the variance at origin t and lead h is inflated by a factor computed from the recent lead-h
forecasts whose outcomes were known at t (origins <= t - h), with the memory, readiness and
small-sample rules of that module. Metrics are computed on the *held-out* origins only: those at
which every lead was already calibrated (had seen ``cal_min_count`` resolved errors, and at
least one lead length of them). Raw and calibrated figures are reported on the same held-out
origins, so the before/after comparison is fair and the calibrated numbers are out-of-sample.

GP hyperparameters are refit every ``gp_refit_every`` origins (default 1000) on the last
``gp_fit_window`` samples (default 300; the thesis used 600) with ``gp_restarts`` random restarts
(default 1), not every tick: a quasi-periodic marginal-likelihood fit costs seconds. Between
refits the GP forecast is a fixed linear map of the window (see :mod:`swell.forecast.gp`).

The leads are resolved by :mod:`swell.forecast.leads` and the result is an
:class:`~swell.forecast.evaluation_result.EvaluationResult` (both re-exported here).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np

from swell.errors import InvalidArgumentError
from swell.forecast import metrics
from swell.forecast.base import check_dt, check_positive_int
from swell.forecast.calibration import LeadCalibrator
from swell.forecast.evaluation_result import EvaluationResult
from swell.forecast.leads import THESIS_LEADS, default_leads, resolve_leads
from swell.forecast.specs import DEFAULT_WINDOWS, make_forecaster, parse_spec

if TYPE_CHECKING:
    from swell.motion import BaseTrajectory

__all__ = [
    "EvaluationResult",
    "THESIS_LEADS",
    "rolling_origin",
    "evaluate_trajectory",
    "warmup_samples",
    "resolve_leads",
    "default_leads",
]


def warmup_samples(spec: str, window: int | None = None, gp_fit_window: int = 300) -> int:
    """Samples a model needs before it is ``ready``."""
    ms = parse_spec(spec)
    w = window if window is not None else DEFAULT_WINDOWS[ms.family]
    if ms.family == "gp":
        return max(w, gp_fit_window)
    if ms.family == "last":
        return 2
    return w


def _check_series(name: str, y: np.ndarray) -> np.ndarray:
    y = np.asarray(y, dtype=float)
    if y.ndim != 1:
        raise InvalidArgumentError(
            f"series {name!r} must be 1-D, got shape {y.shape}", name="series"
        )
    bad = np.flatnonzero(~np.isfinite(y))
    if bad.size:
        raise InvalidArgumentError(
            f"series {name!r} has {bad.size} non-finite samples (first at index {bad[0]}); "
            "fill or drop them before evaluating",
            name="series",
        )
    if np.ptp(y) == 0:
        raise InvalidArgumentError(
            f"series {name!r} is constant ({y[0]!r}); there is nothing to forecast", name="series"
        )
    return y


def _causal_calibration(
    z2: np.ndarray,
    origins: np.ndarray,
    lead_steps: np.ndarray,
    stride: int,
    options: Mapping[str, object],
) -> np.ndarray:
    """Inflation factors ``(n_origins, K)`` computed causally with a :class:`LeadCalibrator`.

    Before the forecast at origin ``t`` is calibrated, the calibrator has seen exactly the
    errors resolved by then: lead ``h`` of origin ``j`` once ``j + h <= t``. Errors of one lead
    arrive ``stride`` samples apart, so the calibrator measures lead lengths in origins.
    """
    n, K = z2.shape
    cal = LeadCalibrator(K, lead_lengths=lead_steps / stride, **options)
    # event list: (resolution time, origin index, lead index), fed in time order
    res_t = origins[:, None] + lead_steps[None, :]
    order = np.argsort(res_t, axis=None, kind="stable")
    rt = res_t.ravel()[order]
    oi_all, k_all = np.unravel_index(order, res_t.shape)
    fac = np.ones((n, K))
    e = 0
    for i in range(n):
        t = origins[i]
        e2 = int(np.searchsorted(rt, t, side="right"))
        if e2 > e:
            oi, kk = oi_all[e:e2], k_all[e:e2]
            # several origins can resolve one lead at once when stride < 1 lead; feed per lead
            for k in np.unique(kk):
                for o in oi[kk == k]:
                    cal.observe(np.array([k]), z2[o, k : k + 1])
            e = e2
        fac[i] = cal.factors()
    return fac


def _run_model_dof(
    spec: str,
    y: np.ndarray,
    dt: float,
    lead_steps: np.ndarray,
    origins: np.ndarray,
    fan_origins: set[int],
    window: int | None,
    options: dict,
    tick: Callable[[int], None] | None,
) -> tuple[np.ndarray, np.ndarray, dict]:
    f = make_forecaster(spec, window=window, dt=dt, **options)
    Lmax = int(lead_steps.max())
    li = lead_steps - 1
    F = np.empty((origins.size, lead_steps.size))
    V = np.empty_like(F)
    fans: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    oi = 0
    last = int(origins[-1])
    chunk = 0
    for t in range(last + 1):
        f.update(y[t])
        if t == origins[oi]:
            m, v = f.forecast(Lmax)
            F[oi] = m[li]
            V[oi] = v[li]
            if t in fan_origins:
                fans[t] = (m.copy(), v.copy())
            oi += 1
            if oi == origins.size:
                break
        chunk += 1
        if tick is not None and chunk == 250:
            tick(chunk)
            chunk = 0
    if tick is not None and chunk:
        tick(chunk)
    if not (np.isfinite(F).all() and np.isfinite(V).all()):
        raise FloatingPointError(f"{spec}: non-finite forecast during evaluation")
    return F, np.maximum(V, 1e-300), fans


def rolling_origin(
    series: Mapping[str, np.ndarray],
    dt: float,
    models: Sequence[str],
    leads: Sequence[float] | None = None,
    *,
    stride: int = 1,
    burn_in: int | None = None,
    windows: Mapping[str, int] | None = None,
    gp_refit_every: int = 1000,
    gp_fit_window: int = 300,
    gp_restarts: int = 1,
    cal_memory: int = 500,
    cal_min_count: int = 30,
    cal_method: str = "quantile",
    cal_coverage: float = 0.95,
    cal_per_lead: float | None = 50.0,
    cal_decorrelation: float = 0.15,
    n_fans: int = 3,
    model_options: Mapping[str, dict] | None = None,
    progress: Callable[[int], None] | None = None,
) -> EvaluationResult:
    """Rolling-origin evaluation of ``models`` on each series in ``series``.

    Parameters
    ----------
    series:
        DOF name -> evenly sampled 1-D series (``dt`` seconds apart).
    dt:
        Sample period (s).
    models:
        Model spec strings (see :mod:`swell.forecast.specs`).
    leads:
        Forecast leads in seconds (default: ``default_leads(dt)``, the thesis's); each is
        evaluated at a whole number of samples and reported under the lead computed
        (``resolve_leads``: rounded with a note in ``meta["notes"]``, or refused when shorter
        than half a sample). ``meta["requested_leads"]`` keeps the leads asked for.
    stride:
        Samples between origins.
    burn_in:
        Samples before the first origin; default the longest model warm-up.
    windows:
        Optional spec -> moving window override.
    gp_refit_every:
        GP hyperparameters are refit every this many origins.
    gp_fit_window, gp_restarts:
        Samples and random restarts of each GP hyperparameter fit.
    cal_memory, cal_min_count, cal_method, cal_coverage, cal_per_lead, cal_decorrelation:
        Calibration memory (error slots per lead), errors needed before a lead is calibrated
        (scored origins begin once every lead is), method, target coverage, errors kept per
        lead length and decorrelation fraction (see
        :class:`~swell.forecast.calibration.LeadCalibrator`).
    n_fans:
        Number of origins (evenly spread over the scored ones) whose full forecasts are kept
        for fan charts.
    model_options:
        Optional spec -> extra constructor options.
    progress:
        Called with the number of samples processed since its last call.
    """
    if not models:
        raise InvalidArgumentError("no models to evaluate", name="models")
    if not series:
        raise InvalidArgumentError("no series to evaluate", name="series")
    check_dt(dt)
    check_positive_int(stride, "stride")
    specs = [parse_spec(m) for m in models]  # validates every spec up front
    windows = dict(windows or {})
    model_options = dict(model_options or {})
    ys = {d: _check_series(d, y) for d, y in series.items()}
    n = {y.size for y in ys.values()}
    if len(n) != 1:
        raise InvalidArgumentError(
            f"all series must have the same length, got {sorted(n)}", name="series"
        )
    N = n.pop()
    notes: list[str] = []
    if leads is None:
        leads, notes = default_leads(dt)
    requested = [float(v) for v in np.asarray(leads, dtype=float).ravel()]
    lead_steps, leads, rounding = resolve_leads(leads, dt)
    notes += rounding
    Lmax = int(lead_steps.max())
    warm = max(warmup_samples(m, windows.get(m), gp_fit_window) for m in models)
    start = warm if burn_in is None else int(burn_in)
    if start < warm:
        raise InvalidArgumentError(
            f"burn_in={start} is shorter than the longest model warm-up ({warm})", name="burn_in"
        )
    origins = np.arange(start, N - Lmax, stride)
    cal_options = dict(
        memory=cal_memory,
        min_count=cal_min_count,
        method=cal_method,
        coverage=cal_coverage,
        per_lead=cal_per_lead,
        decorrelation=cal_decorrelation,
    )
    # validates the options up front; its ready_count says when each lead is calibrated
    probe = LeadCalibrator(lead_steps.size, lead_lengths=lead_steps / stride, **cal_options)
    need = int(probe.ready_count.max())  # origins whose longest-lead errors must be resolved
    # scored origins: every lead is calibrated
    if origins.size <= need:
        raise InvalidArgumentError(
            f"series of {N} samples is too short: {origins.size} origins after a burn-in of "
            f"{start} and a longest lead of {Lmax} samples; calibration needs more than {need}",
            name="series",
        )
    first_scored = origins[need - 1] + Lmax
    scored = origins >= first_scored
    if scored.sum() < 10:
        raise InvalidArgumentError(
            f"series of {N} samples is too short to score: only {int(scored.sum())} held-out "
            f"origins (burn-in {start}, longest lead {Lmax}, calibration warm-up "
            f"{need} origins)",
            name="series",
        )
    so = origins[scored]
    fan_origins = set(int(so[i]) for i in np.linspace(0, so.size - 1, n_fans + 2)[1:-1].astype(int))
    M, D, K = len(models), len(ys), lead_steps.size
    out = {k: np.full((M, D, K), np.nan) for k in ("theil", "rmse", "se_raw", "se_cal", "cr", "cc")}
    fans: dict = {}
    for i, (spec, ms) in enumerate(zip(models, specs, strict=True)):
        opts = dict(model_options.get(spec, {}))
        if ms.family == "gp":
            opts.setdefault("refit_every", gp_refit_every * stride)
            opts.setdefault("fit_window", gp_fit_window)
            opts.setdefault("restarts", gp_restarts)
        for j, (dof, y) in enumerate(ys.items()):
            F, V, fan = _run_model_dof(
                spec, y, dt, lead_steps, origins, fan_origins, windows.get(spec), opts, progress
            )
            A = y[origins[:, None] + lead_steps[None, :]]
            base = y[origins]
            z2 = (A - F) ** 2 / V
            fac = _causal_calibration(z2, origins, lead_steps, stride, cal_options)
            Vc = V * fac
            a, f, v, vc = A[scored].T, F[scored].T, V[scored].T, Vc[scored].T
            b = np.broadcast_to(base[scored], a.shape)
            out["theil"][i, j] = metrics.theil_u(a, f, b)
            out["rmse"][i, j] = metrics.rmse(a, f)
            out["se_raw"][i, j] = metrics.standard_error(a, f, v)
            out["se_cal"][i, j] = metrics.standard_error(a, f, vc)
            out["cr"][i, j] = metrics.coverage(a, f, v)
            out["cc"][i, j] = metrics.coverage(a, f, vc)
            for t0, (m, v_full) in fan.items():
                oi = int(np.searchsorted(origins, t0))
                # calibrated variance at every step: interpolate the lead factors over steps
                steps = np.arange(1, m.size + 1)
                fac_full = np.interp(steps, lead_steps, fac[oi])
                fans.setdefault((spec, dof), []).append(
                    {"origin": t0, "mean": m, "var": v_full, "var_cal": v_full * fac_full}
                )
    return EvaluationResult(
        models=list(models),
        labels=[s.label for s in specs],
        dofs=list(ys),
        leads=leads,
        lead_steps=lead_steps,
        dt=float(dt),
        theil=out["theil"],
        rmse=out["rmse"],
        se_raw=out["se_raw"],
        se_cal=out["se_cal"],
        cov_raw=out["cr"],
        cov_cal=out["cc"],
        n_origins=int(scored.sum()),
        first_origin=int(so[0]),
        fans=fans,
        signals={d: y for d, y in ys.items()},
        meta={
            "stride": stride,
            "burn_in": start,
            "cal_memory": cal_memory,
            "cal_min_count": cal_min_count,
            "cal_method": cal_method,
            "cal_coverage": cal_coverage,
            "cal_per_lead": cal_per_lead,
            "cal_decorrelation": cal_decorrelation,
            "gp_refit_every_origins": gp_refit_every,
            "gp_fit_window": gp_fit_window,
            "samples": N,
            "requested_leads": requested,
            "notes": notes,
        },
    )


def evaluate_trajectory(
    trajectory: BaseTrajectory,
    models: Sequence[str],
    leads: Sequence[float] | None = None,
    dofs: Sequence[str] | None = None,
    rate: float | None = None,
    **kwargs,
) -> EvaluationResult:
    """Run :func:`rolling_origin` on the DOF series of a :class:`swell.motion.BaseTrajectory`.

    ``dofs`` defaults to ``metadata["measured_dofs"]``. The trajectory is resampled to ``rate``
    Hz if given, or to its mean rate if its sampling is uneven (more than 1% jitter; said in
    ``meta["notes"]``, with the notes of ``rolling_origin``).
    """
    tr = trajectory
    notes = []
    if rate is not None:
        tr = tr.resample(rate)
    else:
        d = np.diff(tr.t)
        if d.size and (np.max(np.abs(d - np.median(d))) > 0.01 * np.median(d)):
            tr = tr.resample(round(1.0 / float(np.mean(d)), 6))
            notes.append(f"unevenly sampled data resampled to its mean rate, {tr.rate:.6g} Hz")
    dt = float(np.median(np.diff(tr.t)))
    allseries = tr.dof_series()
    measured = list(tr.metadata.get("measured_dofs", list(allseries)))
    if dofs is None:
        dofs = measured
    unknown = [d for d in dofs if d not in allseries]
    if unknown:
        raise InvalidArgumentError(
            f"unknown DOF(s) {unknown}; available: {list(allseries)}", name="dofs"
        )
    unmeasured = [d for d in dofs if d not in measured]
    if unmeasured:
        raise InvalidArgumentError(
            f"DOF(s) {unmeasured} are not measured in this data (measured: {measured})", name="dofs"
        )
    res = rolling_origin({d: allseries[d] for d in dofs}, dt, models, leads, **kwargs)
    res.meta["notes"] = notes + res.meta["notes"]
    res.meta["source"] = str(tr.metadata.get("source", ""))
    res.meta["rate"] = 1.0 / dt
    return res
