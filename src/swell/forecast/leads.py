"""The leads a forecast evaluation is scored at: the thesis's default leads
(``THESIS_LEADS``, thinned to those a sampling rate can resolve by ``default_leads``) and the
whole numbers of samples given leads in seconds come to (``resolve_leads``, which rounds and
says so, or refuses).

Used by :func:`swell.forecast.evaluate.rolling_origin` (re-exported there).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from swell.errors import InvalidArgumentError
from swell.forecast.base import check_dt

__all__ = ["THESIS_LEADS", "default_leads", "resolve_leads"]

THESIS_LEADS = (0.02, 0.2) + tuple(round(0.2 * k, 2) for k in range(3, 26))
#: a lead within this fraction of a sample of a whole number of samples counts as whole
_WHOLE = 1e-6
_LISTED = 6  # leads listed in one note before "... and N more"


def _listing(pairs: list[str]) -> str:
    shown = ", ".join(pairs[:_LISTED])
    return shown if len(pairs) <= _LISTED else f"{shown} ... and {len(pairs) - _LISTED} more"


def resolve_leads(leads: Sequence[float], dt: float) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """The whole numbers of samples the forecast ``leads`` (seconds) are evaluated at, for
    samples ``dt`` seconds apart: ``(steps, leads computed, notes)``, the leads computed being
    ``steps * dt`` (a lead already a whole number of samples keeps the value given).

    A forecaster steps in whole samples, so a lead that is not a whole number of them is
    rounded to the nearest (within half a sample of what was asked), reported under the lead
    actually computed, and said so in a note; refusing it instead would refuse most leads on
    any log whose rate does not divide them (the default leads at the tank log's ~10.8 Hz).
    ``InvalidArgumentError`` (name ``leads``) for a lead that is not a positive, finite number,
    one shorter than half a sample (it would round to no forecast at all: labelling the
    one-sample forecast with it would misstate the lead many-fold), and two leads that round
    to the same sample.
    """
    check_dt(dt)
    leads = np.asarray(leads, dtype=float)
    if leads.ndim != 1 or leads.size == 0 or not np.all(np.isfinite(leads) & (leads > 0)):
        raise InvalidArgumentError(
            f"leads must be a non-empty list of positive, finite seconds, got {leads.tolist()}",
            name="leads",
        )
    exact = leads / dt
    steps = np.rint(exact).astype(int)
    rate = f"{1.0 / dt:.6g} Hz (one sample = {dt:.6g} s)"
    short = leads[steps < 1]
    if short.size:
        raise InvalidArgumentError(
            f"lead(s) {_listing([f'{v:g} s' for v in short])} are shorter than half a sample at "
            f"{rate}: the shortest lead is one sample",
            name="leads",
        )
    values, first, counts = np.unique(steps, return_index=True, return_counts=True)
    if np.any(counts > 1):
        k = values[counts > 1][0]
        same = [f"{v:g} s" for v in leads[steps == k]]
        raise InvalidArgumentError(
            f"leads {', '.join(same)} are all {k} samples at {rate}: give each lead once",
            name="leads",
        )
    rounded = np.abs(exact - steps) > _WHOLE * np.maximum(1.0, exact)
    computed = np.where(rounded, steps * dt, leads)  # a whole lead keeps the value asked for
    notes = []
    if rounded.any():
        pairs = [
            f"{a:g} -> {c:.6g} s" for a, c in zip(leads[rounded], computed[rounded], strict=True)
        ]
        notes.append(
            f"lead(s) not a whole number of samples at {rate}, evaluated and labelled at the "
            f"nearest whole number: {_listing(pairs)}"
        )
    return steps, computed, notes


def default_leads(dt: float) -> tuple[list[float], list[str]]:
    """The thesis's leads (``THESIS_LEADS``: 0.02, 0.2, 0.6 ... 5 s) that samples ``dt``
    seconds apart can resolve: those shorter than half a sample are left out, and of those that
    round to the same sample only the one nearest it is kept, each said in a note.
    ``resolve_leads`` then rounds the rest (with its own note)."""
    check_dt(dt)
    groups: dict[int, list[float]] = {}
    dropped: list[str] = []
    for lead in THESIS_LEADS:
        k = int(np.rint(lead / dt))
        if k < 1:
            dropped.append(f"{lead:g} s")
        else:
            groups.setdefault(k, []).append(lead)
    kept, merged = [], []
    for k, leads in groups.items():
        best = min(leads, key=lambda lead: abs(lead - k * dt))  # the first of equals
        kept.append(best)
        merged += [f"{lead:g} s (as {best:g} s)" for lead in leads if lead != best]
    rate = f"{1.0 / dt:.6g} Hz"
    notes = []
    if dropped:
        notes.append(
            f"default lead(s) {_listing(dropped)} are shorter than half a sample at {rate}: "
            "left out"
        )
    if merged:
        notes.append(
            f"default lead(s) {_listing(merged)} round to the same number of samples as another "
            f"at {rate}: left out"
        )
    if not kept:
        raise InvalidArgumentError(
            f"samples {dt:g} s apart are too sparse for any of the default leads (up to "
            f"{THESIS_LEADS[-1]:g} s): give --leads",
            name="leads",
        )
    return kept, notes
