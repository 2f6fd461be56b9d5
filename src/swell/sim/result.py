"""What a scenario run produces: one ``MethodResult`` per method, gathered in a ``ScenarioResult``.

``ScenarioResult.metrics_document()`` is the ``metrics.json`` schema (see ``METRICS_SCHEMA``):

    {"scenario": NAME,
     "methods": {METHOD: {"position_error_mm": {"mean", "min", "max", "rms"},
                          "angle_error_deg": {"mean", "min", "max", "rms"},
                          "max_joint_speed_ratio": x, "joint_speed_violations": n,
                          "qp_failures": n, "step_time_us": {"p50", "p99"}, ...}}}

A run that did not finish every method says so (the keys are absent from a complete run):

    "interrupted": true             Ctrl-C stopped the run (``RunInterrupted``); the methods
                                    under "methods" are the ones that finished
    "interrupted_during": METHOD    the entry that was running then (null: between entries)
    "not_run": [METHOD, ...]        planned entries that never started (after an interruption,
                                    or a ``@mismatch`` run whose method failed)
    "failed": {METHOD: {"error_type": "ValueError", "message": "...", "stage": "tuning"|"run"}}
                                    methods that raised part-way (anything but a numerical
                                    divergence, which is a diverged run with its own metrics)

Timings. ``TIMING_METRICS`` (``step_time_us``, per method) are wall-clock measurements: the only
fields that differ between two runs of one scenario and seed. ``without_timings(doc)`` drops them;
everything else is deterministic to the last bit, in one process, across processes and on Dask
workers (``tests/test_determinism.py``).

Method names: ``pid``, ``pid_feedforward``, ``pid_tuned``, ``pid_feedforward_tuned``,
``peec_L5``, ``peec_L10``, ``peec_unconstrained``, ``peec_constrained``; a sweep keys each entry
``METHOD@LATENCYms`` or ``METHOD@LATENCYms+noise``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from swell.robots import Robot
from swell.sim.log import RunLog

_STATS = {
    "type": "object",
    "required": ["mean", "min", "max", "rms"],
    "properties": {k: {"type": ["number", "null"]} for k in ("mean", "min", "max", "rms")},
}

TIMING_METRICS = ("step_time_us",)  # per method, wall-clock: differ from run to run

_FAILURE = {
    "type": "object",
    "required": ["error_type", "message", "stage"],
    "properties": {
        "error_type": {"type": "string"},
        "message": {"type": "string"},
        "stage": {"enum": ["tuning", "run"]},
    },
}

METRICS_SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "type": "object",
    "required": ["scenario", "methods"],
    "properties": {
        "scenario": {"type": "string"},
        "interrupted": {"type": "boolean"},
        "interrupted_during": {"type": ["string", "null"]},
        "not_run": {"type": "array", "items": {"type": "string"}},
        "failed": {"type": "object", "additionalProperties": _FAILURE},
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


@dataclass(frozen=True)
class MethodFailure:
    """A method that raised part-way through its tuning or its run: the exception's type name
    and message, and the ``stage`` it was in (``"tuning"`` or ``"run"``)."""

    error_type: str
    message: str
    stage: str

    @classmethod
    def from_exception(cls, exc: BaseException, stage: str) -> MethodFailure:
        return cls(type(exc).__name__, str(exc), stage)

    def describe(self) -> str:
        """``ValueError: message (in tuning)``."""
        return f"{self.error_type}: {self.message} (in {self.stage})"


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
    failures: dict[str, MethodFailure] = field(default_factory=dict)  # methods that raised
    not_run: list[str] = field(default_factory=list)  # planned entries that never started
    interrupted: bool = False  # Ctrl-C stopped the run: ``methods`` holds what finished
    interrupted_during: str | None = None  # the entry running at the interruption

    @property
    def complete(self) -> bool:
        """Every planned method ran (diverged runs count: they ran and have metrics)."""
        return not (self.interrupted or self.failures or self.not_run)

    def metrics_document(self) -> dict:
        """The ``metrics.json`` content (schema ``METRICS_SCHEMA``)."""
        doc: dict[str, Any] = {"scenario": self.scenario}
        if self.interrupted:
            doc["interrupted"] = True
            doc["interrupted_during"] = self.interrupted_during
        if self.interrupted or self.not_run:
            doc["not_run"] = list(self.not_run)
        if self.failures:
            doc["failed"] = {name: asdict(f) for name, f in self.failures.items()}
        doc["methods"] = {name: _jsonable(m.metrics) for name, m in self.methods.items()}
        doc["settings"] = {name: _jsonable(m.settings) for name, m in self.methods.items()}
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
        """Reduction of the mean ``metric`` against the baseline, as a fraction (0.6 = 60%);
        None without a baseline, for the baseline itself, or when either lacks the metric (a
        velocity-level baseline has no joint-torque metrics to compare a torque-level method's
        with)."""
        baseline = self.baseline_for(method)
        if baseline not in self.methods or method == baseline:
            return None
        base_metrics, metrics = self.methods[baseline].metrics, self.methods[method].metrics
        if metric not in base_metrics or metric not in metrics:
            return None
        base = base_metrics[metric]["mean"]
        value = metrics[metric]["mean"]
        if not (np.isfinite(base) and base > 0 and np.isfinite(value)):
            return None
        return 1.0 - value / base


def without_timings(doc: dict) -> dict:
    """A copy of a ``metrics.json`` document without the wall-clock ``TIMING_METRICS`` of its
    methods: what two runs of one scenario and seed must agree on exactly."""
    out = dict(doc)
    out["methods"] = {
        name: {k: v for k, v in metrics.items() if k not in TIMING_METRICS}
        for name, metrics in doc.get("methods", {}).items()
    }
    return out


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
