"""Which of a scenario's methods a runtime runs, and the scenario as that run sees it: one rule
for ``swell serve --sim`` (``swell.runtime.sim``), over ROS 2 (``swell.runtime.ros2``), on a UR
(``swell.runtime.ur``) and in replay (``swell.runtime.replay``), so that a recording rebuilds
exactly the controller that ran.
"""

from __future__ import annotations

import math
from dataclasses import replace

from swell.errors import InvalidArgumentError, ScenarioError
from swell.sim.scenario import MethodSpec, Scenario

__all__ = ["choose_method", "runtime_scenario"]


def choose_method(scenario: Scenario, name: str | None = None) -> MethodSpec:
    """The method ``name``, else the scenario's first predictive method (horizon > 0), else its
    first."""
    methods = scenario.methods
    if name is not None:
        for method in methods:
            if method.name == name:
                return method
        known = ", ".join(m.name for m in methods)
        raise ScenarioError(f"no method {name!r} in {scenario.name!r}; it has: {known}", "methods")
    for method in methods:
        if method.horizon > 0:
            return method
    return methods[0]


def runtime_scenario(
    scenario: Scenario,
    method: str | None = None,
    rate: float | None = None,
    seconds: float | None = None,
) -> tuple[Scenario, MethodSpec]:
    """``scenario`` at ``rate`` Hz (default: its own) for ``seconds`` of run time (default: its
    duration), and the method to run (``choose_method``). ``InvalidArgumentError`` for a rate
    that is not a positive, finite number."""
    if rate is not None:
        if not (rate > 0 and math.isfinite(rate)):
            raise InvalidArgumentError(f"rate must be > 0 Hz, got {rate}", "rate")
        scenario = replace(scenario, rate=float(rate))
    if seconds is not None:
        scenario = scenario.with_duration(float(seconds))
    return scenario, choose_method(scenario, method)
