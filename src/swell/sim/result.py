"""What a scenario run produces: one ``MethodResult`` per method, gathered in a ``ScenarioResult``.

``ScenarioResult.metrics_document()`` is the ``metrics.json`` schema (see ``METRICS_SCHEMA``):

    {"scenario": NAME,
     "methods": {METHOD: {"position_error_mm": {"mean", "min", "max", "rms"},
                          "angle_error_deg": {"mean", "min", "max", "rms"},
                          "max_joint_speed_ratio": x, "joint_speed_violations": n,
                          "qp_failures": n, "step_time_us": {"p50", "p99"}, ...}}}

Method names: ``pid``, ``pid_feedforward``, ``pid_tuned``, ``pid_feedforward_tuned``,
``peec_L5``, ``peec_L10``, ``peec_unconstrained``, ``peec_constrained``; a sweep keys each entry
``METHOD@LATENCYms`` or ``METHOD@LATENCYms+noise``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from swell.robots import Robot
from swell.sim.log import RunLog

_STATS = {
    "type": "object",
    "required": ["mean", "min", "max", "rms"],
    "properties": {k: {"type": ["number", "null"]} for k in ("mean", "min", "max", "rms")},
}

METRICS_SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "type": "object",
    "required": ["scenario", "methods"],
    "properties": {
        "scenario": {"type": "string"},
        "methods": {
            "type": "object",
            "additionalProperties": {
                "type": "object",
                "required": [
                    "position_error_mm",
                    "angle_error_deg",
                    "max_joint_speed_ratio",
                    "joint_speed_violations",
                    "qp_failures",
                    "step_time_us",
                ],
                "properties": {
                    "position_error_mm": _STATS,
                    "angle_error_deg": _STATS,
                    "max_joint_speed_ratio": {"type": "number"},
                    "joint_speed_violations": {"type": "integer"},
                    "qp_failures": {"type": "integer"},
                    "step_time_us": {
                        "type": "object",
                        "required": ["p50", "p99"],
                        "properties": {"p50": {"type": "number"}, "p99": {"type": "number"}},
                    },
                },
            },
        },
    },
}


@dataclass
class MethodResult:
    """One method's run: its log, its metrics and the settings it ran with (gains, horizon...)."""

    name: str
    log: RunLog
    metrics: dict
    settings: dict = field(default_factory=dict)
    label: str = ""  # human-readable, e.g. "PEEC (L = 10)"


@dataclass
class Sweep:
    """A parameter sweep (the latency study): mean position error per method and condition.

    ``series[method][condition]`` is a list aligned with ``values`` (NaN where the run
    diverged); ``diverged[method][condition]`` lists the values at which it diverged.
    """

    parameter: str  # e.g. "latency_ms"
    values: list[float]
    series: dict[str, dict[str, list[float]]]
    diverged: dict[str, dict[str, list[float]]] = field(default_factory=dict)


@dataclass
class ScenarioResult:
    """Everything one ``swell run`` produced, ready for the report and ``metrics.json``."""

    scenario: str
    description: str
    robot: Robot
    dt: float
    methods: dict[str, MethodResult]
    baseline: str = "pid"  # the method improvements are measured against (see baseline_for)
    notes: list[str] = field(default_factory=list)
    sweep: Sweep | None = None
    settings: dict = field(default_factory=dict)

    def metrics_document(self) -> dict:
        """The ``metrics.json`` content (schema ``METRICS_SCHEMA``)."""
        doc: dict[str, Any] = {
            "scenario": self.scenario,
            "methods": {name: _jsonable(m.metrics) for name, m in self.methods.items()},
            "settings": {name: _jsonable(m.settings) for name, m in self.methods.items()},
        }
        if self.notes:
            doc["notes"] = list(self.notes)
        if self.sweep is not None:
            doc["sweep"] = _jsonable(
                {
                    "parameter": self.sweep.parameter,
                    "values": self.sweep.values,
                    "mean_position_error_mm": self.sweep.series,
                    "diverged": self.sweep.diverged,
                }
            )
        return doc

    def baseline_for(self, method: str) -> str:
        """The baseline entry ``method`` is compared with: in a sweep, the baseline method at the
        same condition (``pid_feedforward_tuned@20ms+noise`` for ``peec_L10@20ms+noise``)."""
        if "@" in method and "@" not in self.baseline:
            return f"{self.baseline}@{method.split('@', 1)[1]}"
        return self.baseline

    def improvement(self, method: str, metric: str = "position_error_mm") -> float | None:
        """Reduction of the mean ``metric`` against the baseline, as a fraction (0.6 = 60%)."""
        baseline = self.baseline_for(method)
        if baseline not in self.methods or method == baseline:
            return None
        base = self.methods[baseline].metrics[metric]["mean"]
        value = self.methods[method].metrics[metric]["mean"]
        if not (np.isfinite(base) and base > 0 and np.isfinite(value)):
            return None
        return 1.0 - value / base


def _jsonable(obj: Any) -> Any:
    """Plain JSON types: numpy scalars and arrays become numbers and lists; NaN becomes None."""
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.bool_ | bool):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        return None if not np.isfinite(obj) else float(obj)
    return obj
