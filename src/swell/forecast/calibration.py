"""Online calibration of forecast uncertainty: per-lead variance inflation (beyond the thesis).

The thesis found ARMA overconfident (sigma_SE > 3, Table 3.2) and noted its variance would have
to be inflated by hand (Section 3.6.4). :class:`Calibrated` does it online for any forecaster:
for every lead h it keeps recent normalised squared errors

    z^2 = (y(t+h) - y_hat(t+h|t))^2 / sigma^2(t+h|t)

of forecasts that have since been resolved, and multiplies the model's variance at lead h by the
factor that would have made the recent 95% intervals cover 95% of outcomes (or, with
``method="nees"``, by their mean: the NEES of Eq. 2.5 over the recent past). If the errors keep
the same scale, the calibrated coverage is then close to 95% and sigma_SE close to 1 on data
the calibration has not seen. Only past errors are used, so the calibration is causal: an error
enters once its outcome has been observed, and a forecast at origin t never uses errors that
resolve after t.

Long leads need more care than short ones, because errors of forecasts whose horizons overlap
are correlated: lead-h errors from origins less than about h apart are nearly copies of one
another, so 500 consecutive 5 s errors at 50 Hz hold only a handful of independent outcomes. Three
rules follow (measured on the synthetic presets, where ignoring them left 95% coverage at 79% and
62% at 5 s leads over 60 s records):

1. **Memory spans lead lengths.** Lead h keeps one error in every ``ceil(h / per_lead)``, so its
   ``memory`` slots span about ``memory * h / per_lead`` samples (at least ``memory``): the same
   number of lead lengths at every lead, for the same storage.
2. **A lead is calibrated once it has seen at least h errors** (and ``min_count``): one whole
   lead length of outcomes. Until then its factor is the nearest shorter calibrated lead's
   (1 if none is).
3. **Small-sample widening.** The quantile level is raised from ``coverage`` to
   ``coverage * (1 + decorrelation * h / n)``, ``n`` the errors the memory spans: a conformal
   correction ``q (1 + 1/n_eff)`` with ``n_eff = n / (decorrelation * h)`` independent errors.
   It fades as the memory fills.

The defaults ``per_lead = 50`` and ``decorrelation = 0.15`` were chosen on the synthetic presets
(four seeds of 60 s at 50 Hz, seven models, leads 0.02-5 s): they raised the share of calibrated
cells with sigma_SE in [0.7, 1.5] and coverage in [90%, 98%] from 66-87% to 71-96% per record.
The real tank and NMEA logs, not used to choose them, are the held-out check (``RESULTS.md``).
What no causal calibration fixes is a model whose errors jump within less than a lead length,
such as the Fourier EKF losing lock on a drifting DOF: the errors that would warn it have not
resolved yet.

Factors are clipped to ``[floor, ceil]``.
"""

from __future__ import annotations

import numpy as np

from swell.errors import InvalidArgumentError
from swell.forecast.base import ScalarForecaster, check_positive_int, check_steps

__all__ = ["Calibrated", "LeadCalibrator"]


class LeadCalibrator:
    """Per-lead variance inflation factors from recent normalised squared errors.

    ``method="quantile"`` (default) picks the factor that puts a high quantile of the recent
    errors on the edge of the interval: ``f = quantile(z^2, level) / z_c^2`` (``z_c`` = 1.96 for
    95%), with ``level`` the target ``coverage`` widened for small samples (rule 3 of the module
    docstring), so the 95% interval covers about 95% of recent outcomes whatever the shape of
    the error distribution; sigma_SE then lands near 1 (below 1 for heavy tails, up to ~1.4 for
    bounded, sinusoid-like errors). ``method="nees"`` uses the mean of z^2 instead (sigma_SE
    exactly 1 in-sample, coverage depends on the tails; no widening).

    Parameters
    ----------
    n_leads:
        Number of leads tracked (lead index 0 = one step ahead).
    memory:
        Error slots per lead.
    min_count:
        Errors a lead must have seen before its own factor is used (it also needs one lead
        length of them, rule 2).
    method:
        ``"quantile"`` or ``"nees"``.
    coverage:
        Target coverage of the calibrated interval for ``"quantile"``.
    floor, ceil:
        Bounds of the inflation factor.
    lead_lengths:
        Length of each lead in observation intervals (the spacing of the errors fed to
        :meth:`observe`); default ``1, 2, ..., n_leads``. The rolling-origin evaluation passes
        lead steps divided by its origin stride.
    per_lead:
        Errors kept per lead length (rule 1); ``None`` keeps every error (memory spans
        ``memory`` errors at every lead).
    decorrelation:
        Fraction of a lead length after which errors count as independent, for the small-sample
        widening (rule 3); 0 turns the widening off.
    """

    def __init__(
        self,
        n_leads: int,
        memory: int = 500,
        min_count: int = 30,
        method: str = "quantile",
        coverage: float = 0.95,
        floor: float = 1e-3,
        ceil: float = 1e6,
        lead_lengths: np.ndarray | None = None,
        per_lead: float | None = 50.0,
        decorrelation: float = 0.15,
    ) -> None:
        check_positive_int(n_leads, "n_leads")
        check_positive_int(memory, "memory")
        if int(min_count) != min_count or not 1 <= min_count <= memory:
            raise InvalidArgumentError(
                f"min_count must be in [1, memory], got {min_count!r}", name="min_count"
            )
        if method not in ("quantile", "nees"):
            raise InvalidArgumentError(
                f"method must be 'quantile' or 'nees', got {method!r}", name="method"
            )
        if not 0.5 < coverage < 1:
            raise InvalidArgumentError(
                f"coverage must be in (0.5, 1), got {coverage!r}", name="coverage"
            )
        if per_lead is not None and not (np.isfinite(per_lead) and per_lead > 0):
            raise InvalidArgumentError(
                f"per_lead must be a positive number or None, got {per_lead!r}", name="per_lead"
            )
        if not (np.isfinite(decorrelation) and decorrelation >= 0):
            raise InvalidArgumentError(
                f"decorrelation must be >= 0, got {decorrelation!r}", name="decorrelation"
            )
        from scipy.stats import norm

        self.n_leads = int(n_leads)
        if lead_lengths is None:
            lengths = np.arange(1, self.n_leads + 1, dtype=float)
        else:
            lengths = np.asarray(lead_lengths, dtype=float)
            if lengths.shape != (self.n_leads,) or not np.all(np.isfinite(lengths) & (lengths > 0)):
                raise InvalidArgumentError(
                    f"lead_lengths must be {self.n_leads} positive numbers, got {lead_lengths!r}",
                    name="lead_lengths",
                )
        self.lead_lengths = lengths
        self.memory = int(memory)
        self.min_count = int(min_count)
        self.method = method
        self.coverage = float(coverage)
        self.per_lead = per_lead
        self.decorrelation = float(decorrelation)
        # rule 1: keep one error in every `stride` per lead
        if per_lead is None:
            self.stride = np.ones(self.n_leads, dtype=np.intp)
        else:
            self.stride = np.maximum(np.ceil(lengths / per_lead - 1e-9), 1).astype(np.intp)
        # rule 2: errors seen before a lead's own factor is used
        self.ready_count = np.maximum(self.min_count, np.ceil(lengths - 1e-9)).astype(np.intp)
        self._zc2 = float(norm.ppf(0.5 + coverage / 2)) ** 2
        self.floor, self.ceil = float(floor), float(ceil)
        self.reset()

    def reset(self) -> None:
        self._ring = np.full((self.n_leads, self.memory), np.inf)
        self._pos = np.zeros(self.n_leads, dtype=np.intp)
        self._cnt = np.zeros(self.n_leads, dtype=np.intp)  # slots filled
        self._seen = np.zeros(self.n_leads, dtype=np.int64)  # errors offered
        self._sum = np.zeros(self.n_leads)

    def observe(self, lead_index: np.ndarray, z2: np.ndarray) -> None:
        """Add normalised squared errors ``z2`` for the given lead indices (unique per call).

        Non-finite errors are ignored (not counted). Each lead stores one error in every
        ``stride[lead]`` it is offered (rule 1).
        """
        li = np.asarray(lead_index, dtype=np.intp)
        z2 = np.minimum(np.asarray(z2, dtype=float), 1e12)
        ok = np.isfinite(z2)
        li, z2 = li[ok], z2[ok]
        if li.size == 0:
            return
        keep = self._seen[li] % self.stride[li] == 0
        self._seen[li] += 1
        li, z2 = li[keep], z2[keep]
        if li.size == 0:
            return
        pos = self._pos[li]
        old = self._ring[li, pos]
        full = self._cnt[li] >= self.memory
        self._sum[li] += z2 - np.where(full, old, 0.0)
        self._ring[li, pos] = z2
        self._pos[li] = (pos + 1) % self.memory
        self._cnt[li] = np.minimum(self._cnt[li] + 1, self.memory)

    def levels(self, n: int | None = None) -> np.ndarray:
        """Quantile level used per lead (rule 3): ``coverage (1 + decorrelation h / n_h)``."""
        n = self.n_leads if n is None else min(n, self.n_leads)
        spanned = np.maximum(self._cnt[:n] * self.stride[:n], 1)
        lev = self.coverage * (1.0 + self.decorrelation * self.lead_lengths[:n] / spanned)
        return np.minimum(lev, 1.0)

    def factors(self, n: int | None = None) -> np.ndarray:
        """Inflation factor per lead, shape ``(n,)`` (default all leads)."""
        n = self.n_leads if n is None else min(n, self.n_leads)
        cnt = self._cnt[:n]
        if self.method == "nees":
            f = np.where(cnt > 0, self._sum[:n] / np.maximum(cnt, 1), 1.0)
        else:
            srt = np.sort(self._ring[:n], axis=1)  # unfilled slots are +inf, at the end
            k = np.ceil(self.levels(n) * cnt - 1e-9).astype(np.intp) - 1
            k = np.clip(k, 0, np.maximum(cnt - 1, 0))
            q = np.take_along_axis(srt, k[:, None], axis=1)[:, 0]
            f = np.where(cnt > 0, q / self._zc2, 1.0)
        ok = (self._seen[:n] >= self.ready_count[:n]) & (cnt > 0)
        if not ok.all():
            # forward-fill from the nearest shorter lead that is calibrated
            idx = np.where(ok, np.arange(n), -1)
            np.maximum.accumulate(idx, out=idx)
            f = np.where(idx >= 0, f[np.maximum(idx, 0)], 1.0)
        return np.clip(f, self.floor, self.ceil)

    @property
    def counts(self) -> np.ndarray:
        """Errors seen per lead (including those not stored, rule 1)."""
        return self._seen.copy()

    @property
    def ready(self) -> np.ndarray:
        """Which leads use their own factor (rule 2)."""
        return (self._seen >= self.ready_count) & (self._cnt > 0)


class Calibrated:
    """Wrap any scalar forecaster with online per-lead variance inflation.

    ``update``/``forecast``/``ready``/``reset`` behave as the wrapped forecaster's, except that
    the variance returned by ``forecast`` is multiplied by the current per-lead factors. The
    wrapper records each forecast it returns (up to ``max_steps`` leads) and scores it as the
    samples arrive, so call ``forecast`` at the ticks whose forecasts you use (every tick in a
    controller). Forecasts made before the wrapped model is ``ready`` are not scored.

    Parameters
    ----------
    forecaster:
        The scalar forecaster to calibrate.
    memory, min_count, method, coverage, per_lead, decorrelation:
        See :class:`LeadCalibrator`.
    max_steps:
        Longest horizon calibrated; leads beyond it reuse the last factor. Default 500.
    refresh_every:
        Recompute the factors every this many ticks (sorting the error memory costs tens of
        microseconds per lead); in between the last factors are reused.
    """

    def __init__(
        self,
        forecaster: ScalarForecaster,
        memory: int = 500,
        min_count: int = 30,
        max_steps: int = 500,
        method: str = "quantile",
        coverage: float = 0.95,
        refresh_every: int = 1,
        per_lead: float | None = 50.0,
        decorrelation: float = 0.15,
    ) -> None:
        self.inner = forecaster
        self.max_steps = check_steps(max_steps)
        self.refresh_every = check_steps(refresh_every)
        self.calibrator = LeadCalibrator(
            self.max_steps,
            memory=memory,
            min_count=min_count,
            method=method,
            coverage=coverage,
            per_lead=per_lead,
            decorrelation=decorrelation,
        )
        self.window = getattr(forecaster, "window", None)
        self.reset()

    def __repr__(self) -> str:
        return f"Calibrated({self.inner!r})"

    def reset(self) -> None:
        self.inner.reset()
        self.calibrator.reset()
        S = self.max_steps
        self._tick = 0  # samples seen
        self._orig = np.full(S, -(10**9), dtype=np.int64)  # origin tick of each stored forecast
        self._mean = np.zeros((S, S))
        self._var = np.ones((S, S))
        self._len = np.zeros(S, dtype=np.intp)
        self._rows = np.arange(S)
        self._fac: np.ndarray | None = None
        self._fac_tick = -(10**9)

    @property
    def ready(self) -> bool:
        return self.inner.ready

    @property
    def factors(self) -> np.ndarray:
        """Current inflation factor per lead (index 0 = one step ahead)."""
        return self.calibrator.factors()

    def update(self, y: float) -> None:
        y = float(y)
        if np.isfinite(y):
            lead = self._tick - self._orig  # lead index of this sample for each stored forecast
            ok = (lead >= 0) & (lead < self._len)
            if ok.any():
                r = self._rows[ok]
                li = lead[ok]
                e = y - self._mean[r, li]
                self.calibrator.observe(li, e * e / self._var[r, li])
        self.inner.update(y)
        self._tick += 1

    def forecast(self, steps: int) -> tuple[np.ndarray, np.ndarray]:
        steps = check_steps(steps)
        mean, var = self.inner.forecast(steps)
        S = self.max_steps
        k = min(steps, S)
        if self.inner.ready:
            slot = self._tick % S
            self._orig[slot] = self._tick
            self._mean[slot, :k] = mean[:k]
            self._var[slot, :k] = np.maximum(var[:k], 1e-300)
            self._len[slot] = k
        if (
            self._fac is None
            or self._fac.size < k
            or self._tick - self._fac_tick >= self.refresh_every
        ):
            self._fac = self.calibrator.factors(k)
            self._fac_tick = self._tick
        f = self._fac[:k]
        if steps > k:
            f = np.concatenate([f, np.full(steps - k, f[-1])])
        return mean, var * f
