"""Summary statistics of base motion: standard deviation and dominant period per DOF."""

from __future__ import annotations

import numpy as np
from scipy.signal import welch

from swell.errors import InvalidArgumentError
from swell.motion.trajectory import DOF_NAMES, BaseTrajectory

__all__ = ["dominant_period", "summarize"]


def dominant_period(
    x: np.ndarray,
    rate: float,
    segment_seconds: float = 120.0,
    band: tuple[float, float] | None = None,
) -> float:
    """Period (s) of the highest peak of the Welch spectrum of ``x`` (uniform, ``rate`` Hz).

    Linear detrend per segment, Hann window, segments of ``segment_seconds`` (or the whole record
    if shorter); the zero-frequency bin is excluded and the peak refined by parabolic
    interpolation of the log power. ``band=(min_period, max_period)`` restricts the search to
    periods in that range (e.g. to look past drift or a resonance outside the wave band).
    """
    x = np.asarray(x, dtype=float)
    if x.size < 8:
        raise InvalidArgumentError(
            f"need at least 8 samples for a spectrum, got {x.size}", name="x"
        )
    nper = int(min(x.size, max(8, round(segment_seconds * rate))))
    f, p = welch(x, fs=rate, nperseg=nper, detrend="linear")
    allowed = f > 0
    if band is not None:
        lo, hi = band
        allowed &= (f >= 1.0 / hi) & (f <= 1.0 / lo)
        if not allowed.any():
            raise InvalidArgumentError(f"no spectral bins in the period band {band} s", name="band")
    k = int(np.flatnonzero(allowed)[np.argmax(p[allowed])])
    if 1 < k < len(p) - 1 and np.all(p[k - 1 : k + 2] > 0):
        la, lb, lc = np.log(p[k - 1 : k + 2])
        denom = la - 2 * lb + lc
        shift = 0.5 * (la - lc) / denom if denom != 0 else 0.0
        fk = f[k] + float(np.clip(shift, -0.5, 0.5)) * (f[1] - f[0])
    else:
        fk = f[k]
    if band is not None:
        fk = float(np.clip(fk, 1.0 / band[1], 1.0 / band[0]))
    return float(1.0 / fk) if fk > 0 else float("inf")


WAVE_BAND: tuple[float, float] = (1.0, 25.0)
"""Periods (s) of wind-sea and tank waves, used for the wave-band period in :func:`summarize`."""


def summarize(trajectory: BaseTrajectory) -> dict[str, dict[str, float | bool]]:
    """Per DOF: ``std`` (m or rad), ``dominant_period`` (s), ``measured`` (bool) and
    ``record_limited`` (bool: the peak is at the lowest resolvable frequency, i.e. the DOF is
    dominated by drift or trend longer than the analysis segment) and ``wave_band_period`` (s):
    the spectral peak restricted to :data:`WAVE_BAND` periods, NaN if the record is too short.

    A trajectory with non-uniform timestamps is resampled at its nominal rate first.
    """
    traj = trajectory
    dt = np.diff(traj.t)
    if np.max(np.abs(dt - np.median(dt))) > 1e-6 * np.median(dt):
        traj = traj.resample(traj.rate)
    measured = set(traj.metadata.get("measured_dofs", DOF_NAMES))
    out: dict[str, dict[str, float | bool]] = {}
    for name, series in traj.dof_series().items():
        std = float(np.std(series))
        period = dominant_period(series, traj.rate) if std > 0 else float("nan")
        wave = float("nan")
        if std > 0 and traj.duration >= 2 * WAVE_BAND[0]:
            try:
                wave = dominant_period(series, traj.rate, band=WAVE_BAND)
            except (
                InvalidArgumentError
            ):  # no spectral bins in the band (record too short or too coarse)
                wave = float("nan")
        segment = min(120.0, traj.duration)
        out[name] = {
            "std": std,
            "dominant_period": period,
            "measured": name in measured,
            "record_limited": bool(np.isfinite(period) and period >= 0.9 * segment),
            "wave_band_period": wave,
        }
    return out
