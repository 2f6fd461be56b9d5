"""Online calibration of forecast uncertainty: per-lead variance inflation (beyond the thesis).

The thesis found ARMA overconfident (sigma_SE > 3, Table 3.2) and noted its variance would have
to be inflated by hand (Section 3.6.4). :class:`Calibrated` does it online for any forecaster:
for every lead h it keeps the last ``memory`` normalised squared errors

    z^2 = (y(t+h) - y_hat(t+h|t))^2 / sigma^2(t+h|t)

of forecasts that have since been resolved, and multiplies the model's variance at lead h by the
factor that would have made the recent 95% intervals cover 95% of outcomes (or, with
``method="nees"``, by their mean: the NEES of Eq. 2.5 over the recent past). If the errors keep
the same scale, the calibrated coverage is then close to 95% and sigma_SE close to 1 on data
the calibration has not seen. Only past errors are used, so the calibration is causal: an error
enters once its outcome has been observed, and a forecast at origin t never uses errors that
resolve after t.

Until a lead has ``min_count`` resolved errors its factor is taken from the nearest shorter
lead that has them (1 if none does). Factors are clipped to ``[floor, ceil]``.
"""

from __future__ import annotations

import numpy as np

from swell.forecast.base import ScalarForecaster, check_steps

__all__ = ["Calibrated", "LeadCalibrator"]


class LeadCalibrator:
    """Per-lead variance inflation factors from the last ``memory`` normalised squared errors.

    ``method="quantile"`` (default) picks the factor that puts the ``coverage`` quantile of the
    recent errors on the edge of the interval: ``f = quantile(z^2, coverage) / z_c^2`` (``z_c``
    = 1.96 for 95%), so the 95% interval covers 95% of recent outcomes whatever the shape of the
    error distribution; sigma_SE then lands near 1 (below 1 for heavy tails, up to ~1.4 for
    bounded, sinusoid-like errors). ``method="nees"`` uses the mean of z^2 instead (sigma_SE
    exactly 1 in-sample, coverage depends on the tails).

    Parameters
    ----------
    n_leads:
        Number of leads tracked (lead index 0 = one step ahead).
    memory:
        Errors kept per lead.
    min_count:
        Errors a lead needs before its own factor is used.
    method:
        ``"quantile"`` or ``"nees"``.
    coverage:
        Target coverage of the calibrated interval for ``"quantile"``.
    floor, ceil:
        Bounds of the inflation factor.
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
    ) -> None:
        if int(memory) != memory or memory < 1:
            raise ValueError(f"memory must be a positive integer, got {memory!r}")
        if int(min_count) != min_count or not 1 <= min_count <= memory:
            raise ValueError(f"min_count must be in [1, memory], got {min_count!r}")
        if method not in ("quantile", "nees"):
            raise ValueError(f"method must be 'quantile' or 'nees', got {method!r}")
        if not 0.5 < coverage < 1:
            raise ValueError(f"coverage must be in (0.5, 1), got {coverage!r}")
        from scipy.stats import norm

        self.n_leads = int(n_leads)
        self.memory = int(memory)
        self.min_count = int(min_count)
        self.method = method
        self.coverage = float(coverage)
        self._zc2 = float(norm.ppf(0.5 + coverage / 2)) ** 2
        self.floor, self.ceil = float(floor), float(ceil)
        self.reset()

    def reset(self) -> None:
        self._ring = np.full((self.n_leads, self.memory), np.inf)
        self._pos = np.zeros(self.n_leads, dtype=np.intp)
        self._cnt = np.zeros(self.n_leads, dtype=np.intp)
        self._sum = np.zeros(self.n_leads)

    def observe(self, lead_index: np.ndarray, z2: np.ndarray) -> None:
        """Add normalised squared errors ``z2`` for the given lead indices (unique per call)."""
        li = np.asarray(lead_index, dtype=np.intp)
        z2 = np.minimum(np.asarray(z2, dtype=float), 1e12)
        ok = np.isfinite(z2)
        li, z2 = li[ok], z2[ok]
        if li.size == 0:
            return
        pos = self._pos[li]
        old = self._ring[li, pos]
        full = self._cnt[li] >= self.memory
        self._sum[li] += z2 - np.where(full, old, 0.0)
        self._ring[li, pos] = z2
        self._pos[li] = (pos + 1) % self.memory
        self._cnt[li] = np.minimum(self._cnt[li] + 1, self.memory)

    def factors(self, n: int | None = None) -> np.ndarray:
        """Inflation factor per lead, shape ``(n,)`` (default all leads)."""
        n = self.n_leads if n is None else min(n, self.n_leads)
        cnt = self._cnt[:n]
        if self.method == "nees":
            f = np.where(cnt > 0, self._sum[:n] / np.maximum(cnt, 1), 1.0)
        else:
            srt = np.sort(self._ring[:n], axis=1)  # unfilled slots are +inf, at the end
            k = np.maximum(np.ceil(self.coverage * cnt).astype(np.intp) - 1, 0)
            q = np.take_along_axis(srt, k[:, None], axis=1)[:, 0]
            f = np.where(cnt > 0, q / self._zc2, 1.0)
        ok = cnt >= self.min_count
        if not ok.all():
            # forward-fill from the nearest shorter lead with enough errors
            idx = np.where(ok, np.arange(n), -1)
            np.maximum.accumulate(idx, out=idx)
            f = np.where(idx >= 0, f[np.maximum(idx, 0)], 1.0)
        return np.clip(f, self.floor, self.ceil)

    @property
    def counts(self) -> np.ndarray:
        return self._cnt.copy()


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
    memory, min_count, method, coverage:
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
    ) -> None:
        self.inner = forecaster
        self.max_steps = check_steps(max_steps)
        self.refresh_every = check_steps(refresh_every)
        self.calibrator = LeadCalibrator(
            self.max_steps, memory=memory, min_count=min_count, method=method, coverage=coverage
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
