"""The latency study of a scenario's ``[sweep]`` table: each sweep method at each latency,
without and with sensor noise (or once, "as sensed", without ``[sweep.noise]``), each variant on
the parent's base motion and task; tuned baselines re-tuned at every condition
(``swell.sim.study``'s fairness rule).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from swell.errors import RunInterrupted, ScenarioError
from swell.sim.ledger import EntryLedger, gains_text, scenario_result
from swell.sim.result import ScenarioResult, Sweep
from swell.sim.scenario import Scenario, parse_scenario

if TYPE_CHECKING:
    from swell.sim.study import ScenarioRunner

__all__ = ["run_latency_study"]


def _latency_variants(scenario: Scenario, noise: dict[str, float]) -> list[Scenario]:
    """The scenario at each latency of its ``[sweep]`` table, with ``noise`` set on the sensor:
    variants built by the sweep machinery (``swell.sim.sweep``), so each is checked by the
    loader exactly as a ``swell sweep`` variant is."""
    from swell.sim.sweep import SweepParameter, build_variants

    latencies = SweepParameter(
        "sensor.latency", tuple(v / 1000.0 for v in scenario.sweep.latency_ms)
    )
    fixed = [SweepParameter(f"sensor.{key}", (value,)) for key, value in noise.items()]
    variants = build_variants(scenario.data, [latencies, *fixed], "grid", scenario.source)
    for v in variants:
        if v.error:
            raise ScenarioError(f"[sweep] variant {v.describe()}: {v.error}", "sweep")
    return [parse_scenario(v.data, scenario.source) for v in variants]


def run_latency_study(runner: ScenarioRunner) -> ScenarioResult:
    """The latency study: each sweep method at each latency, without and with sensor noise,
    each variant on the parent's base motion and task (built once, for the longest latency)."""
    scenario = runner.scenario
    sweep = scenario.sweep
    by_name = {m.name: m for m in scenario.methods}
    conditions = [("", "no noise", {}), ("+noise", "noise", sweep.noise)]
    if sweep.noise is None:  # one condition: the scenario's sensing as configured
        conditions = [("", "as sensed", {})]
    runners = {
        suffix: [
            type(runner)(variant, runner.progress, shared=runner)
            for variant in _latency_variants(scenario, noise)
        ]
        for suffix, _, noise in conditions
    }
    entries = [
        (f"{name}@{latency_ms:g}ms{suffix}", by_name[name], variant)
        for name in sweep.methods
        for suffix, _, _ in conditions
        for latency_ms, variant in zip(sweep.latency_ms, runners[suffix], strict=True)
    ]
    ledger = EntryLedger([key for key, _, _ in entries])
    try:
        for key, method, variant in entries:
            gains = None
            if method.tuned:
                ok, gains = ledger.attempt(key, "tuning", lambda v=variant, m=method: v.tune(m))
                if not ok:
                    continue
            ok, result = ledger.attempt(
                key, "run", lambda v=variant, m=method, g=gains, k=key: v.run(m, g, label=k)
            )
            if ok:
                ledger.finish(key, result)
            if gains is not None:
                ledger.notes.append(f"{key}: tuned gains {gains_text(gains)}")
    except KeyboardInterrupt:
        result = _sweep_result(runner, ledger, conditions)
        raise RunInterrupted(
            f"{scenario.name}: interrupted", ledger.mark(result, interrupted=True)
        ) from None
    return ledger.mark(_sweep_result(runner, ledger, conditions))


def _sweep_result(runner: ScenarioRunner, ledger: EntryLedger, conditions: list) -> ScenarioResult:
    """The latency study's result from the entries that finished: the series hold NaN where an
    entry diverged, failed or did not run, so they stay aligned with the latencies."""
    scenario = runner.scenario
    sweep = scenario.sweep
    series: dict[str, dict[str, list[float]]] = {}
    diverged: dict[str, dict[str, list[float]]] = {}
    for name in sweep.methods:
        series[name] = {condition: [] for _, condition, _ in conditions}
        diverged[name] = {condition: [] for _, condition, _ in conditions}
        for suffix, condition, _ in conditions:
            for latency_ms in sweep.latency_ms:
                result = ledger.methods.get(f"{name}@{latency_ms:g}ms{suffix}")
                mean = float("nan")
                if result is not None and result.metrics["diverged"]:
                    diverged[name][condition].append(latency_ms)
                elif result is not None:
                    mean = result.metrics["position_error_mm"]["mean"]
                series[name][condition].append(mean)
    baseline = sweep.methods[0]  # compared at the same latency and noise (baseline_for)
    settings = {"source": scenario.source, "noise": sweep.noise}
    result = scenario_result(runner, dict(ledger.methods), baseline, ledger.notes, settings)
    result.sweep = Sweep("latency_ms", list(sweep.latency_ms), series, diverged)
    return result
