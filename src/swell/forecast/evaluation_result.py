"""The result of a rolling-origin forecast evaluation (``EvaluationResult``): its metric arrays
per model, DOF and lead, with the calibration check against target bands and a text digest.

Made by :func:`swell.forecast.evaluate.rolling_origin` (re-exported there); written as tables
and figures by :mod:`swell.forecast.outputs`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

__all__ = ["EvaluationResult"]


@dataclass
class EvaluationResult:
    """Metrics of a rolling-origin evaluation; arrays are ``(models, dofs, leads)``."""

    models: list[str]
    labels: list[str]
    dofs: list[str]
    leads: np.ndarray  # seconds: the leads computed, lead_steps * dt (see resolve_leads)
    lead_steps: np.ndarray
    dt: float
    theil: np.ndarray
    rmse: np.ndarray
    se_raw: np.ndarray
    se_cal: np.ndarray
    cov_raw: np.ndarray
    cov_cal: np.ndarray
    n_origins: int
    first_origin: int  # sample index of the first scored origin
    fans: dict = field(default_factory=dict)  # (model, dof) -> dict of fan-chart data
    signals: dict = field(default_factory=dict)  # dof -> series
    meta: dict = field(default_factory=dict)

    def lead_index(self, seconds: float) -> int:
        """Index of the lead nearest ``seconds``."""
        return int(np.argmin(np.abs(self.leads - seconds)))

    @property
    def independent_outcomes(self) -> np.ndarray:
        """Roughly independent held-out outcomes per lead: ``n_origins * stride / lead_steps``.

        Errors of forecasts whose horizons overlap are correlated, so a lead-h coverage figure
        rests on about one outcome per lead length; with few of them (long leads on short
        records) a well-calibrated forecaster's measured coverage scatters by several percent.
        """
        stride = int(self.meta.get("stride", 1))
        return self.n_origins * stride / np.maximum(self.lead_steps, stride)

    def calibration_check(
        self,
        se_band: tuple[float, float] = (0.7, 1.5),
        coverage_band: tuple[float, float] = (0.90, 0.98),
    ) -> dict:
        """Cells (model, DOF, lead) whose figures land in the target bands, raw and calibrated.

        Returns counts and fractions for sigma_SE in ``se_band``, 95% coverage in
        ``coverage_band``, and both, with the failing calibrated cells listed
        (``model``, ``dof``, ``lead_s``, ``se``, ``coverage``).
        """

        def inside(x: np.ndarray, band: tuple[float, float]) -> np.ndarray:
            return (x >= band[0]) & (x <= band[1])

        out: dict = {"se_band": list(se_band), "coverage_band": list(coverage_band)}
        n = int(self.se_cal.size)
        for tag, se, cov in (
            ("raw", self.se_raw, self.cov_raw),
            ("cal", self.se_cal, self.cov_cal),
        ):
            a, b = inside(se, se_band), inside(cov, coverage_band)
            out[tag] = {
                "cells": n,
                "se_in_band": int(a.sum()),
                "coverage_in_band": int(b.sum()),
                "both_in_band": int((a & b).sum()),
                "fraction_both": float((a & b).mean()),
            }
        bad = ~(inside(self.se_cal, se_band) & inside(self.cov_cal, coverage_band))
        out["failing_cal"] = [
            {
                "model": self.models[i],
                "dof": self.dofs[j],
                "lead_s": float(self.leads[k]),
                "se": float(self.se_cal[i, j, k]),
                "coverage": float(self.cov_cal[i, j, k]),
            }
            for i, j, k in zip(*np.nonzero(bad), strict=True)
        ]
        return out

    def summary(self, leads: Sequence[float] = (0.2, 1.0, 2.0)) -> str:
        """A plain-text digest: U, sigma_SE and coverage (raw -> calibrated) at the evaluated
        leads nearest ``leads``, each labelled with the lead it shows."""
        idx = list(dict.fromkeys(self.lead_index(s) for s in leads))
        lines = []
        for i, lab in enumerate(self.labels):
            for j, d in enumerate(self.dofs):
                parts = []
                for k in idx:
                    parts.append(
                        f"{self.leads[k]:.6g}s U={self.theil[i, j, k]:.2f} "
                        f"SE={self.se_raw[i, j, k]:.2f}->{self.se_cal[i, j, k]:.2f} "
                        f"cov={100 * self.cov_raw[i, j, k]:.0f}->{100 * self.cov_cal[i, j, k]:.0f}%"
                    )
                lines.append(f"{lab:18s} {d:6s} " + " | ".join(parts))
        return "\n".join(lines)
