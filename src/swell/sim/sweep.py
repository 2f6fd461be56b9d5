"""Parameter sweeps: one scenario, some of its keys varied, every variant run (on Dask).

A sweep is a scenario plus one or more parameters, each a dotted key into the scenario's TOML
data (``methods[2].horizon``, ``methods[peec_L10].horizon``, ``base.hs``, ``sensor.latency``,
``duration``...) with a list of values. The variants are the Cartesian product of the value
lists (``mode="grid"``, first parameter slowest) or the lists taken side by side
(``mode="zip"``, equal lengths).

Each variant is a deep copy of the TOML data with the values set, re-parsed by
``parse_scenario``: every value is checked by the same loader as a scenario file, and a rejected
value is reported with the variant's parameters and the loader's message (the other variants
still run). A key the loader does not know (``base.hss``, ``methods[9].horizon``, ``horizon`` on
a PID method) is a ``SweepError`` naming it, raised before anything runs.

Nothing lost. A variant in which a method fails part-way is ``failed`` (its ``error`` names the
method, the error's type and message) and keeps the methods that finished. Ctrl-C stops the sweep
and raises ``RunInterrupted`` with the ``SweepResult`` of what finished: the variant that was
running in this process is ``interrupted`` (with the methods it finished), every other unfinished
one ``not run``, and ``SweepResult.interrupted`` and ``runner["interrupted"]`` are set.

Variants run in worker processes of a ``dask.distributed`` cluster: a ``LocalCluster`` of
``workers`` single-threaded processes by default, or an existing cluster given by its scheduler
address (whose workers must have swell installed). ``workers=1`` or ``scheduler="sync"`` runs
them one after the other in this process, without Dask. Workers return plain data (the metrics,
settings and labels of each method, as JSON types), never robot models or logs. Scenarios are
seeded and every run uses one BLAS thread (``swell.sim.study``), so a variant's metrics do not
depend on where it ran; only the wall-clock timings (``TIMING_METRICS``) do
(``tests/test_determinism.py``).

``methods=[NAME, ...]`` (``--methods``) runs only those methods of the scenario
(``select_methods``): each variant's data keeps only those ``[[methods]]`` (in the order given),
the ``[tuning]`` table only if a kept method is tuned, and drops any other key the kept methods
do not read (``[forecast]`` when none of them forecasts, say); if the scenario's baseline is
dropped, the first kept method becomes the baseline (a note says so). A parameter key is
resolved against the scenario file (``methods[2]`` is its third method) and must address a kept
method and a key the kept methods read.

This module runs the variants (``run_sweep``, ``run_variant``) and holds their results
(``VariantResult``, ``SweepResult``); the variants are built in ``swell.sim.sweep_variants``, the
``--methods`` selection in ``swell.sim.sweep_methods`` and the keys in ``swell.sim.sweep_params``
(their public names re-exported here).

``run_sweep`` returns a ``SweepResult``; its files (``sweep.csv``, ``sweep.md``, ``sweep.json``
and ``sweep_METRIC.png``) are written by ``swell.report.sweep.write_sweep``.
"""

from __future__ import annotations

import copy
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from swell.errors import RunInterrupted, SweepError
from swell.sim.result import TIMING_METRICS
from swell.sim.scenario import parse_scenario
from swell.sim.sweep_methods import MethodSelection, select_methods
from swell.sim.sweep_params import SweepParameter, check_key, parse_key, parse_set, set_key
from swell.sim.sweep_variants import MODES, SweepVariant, build_variants, scenario_data

__all__ = [
    "MODES",
    "MethodSelection",
    "SweepParameter",
    "SweepResult",
    "SweepVariant",
    "TIMING_METRICS",
    "VariantResult",
    "build_variants",
    "check_key",
    "parse_key",
    "parse_set",
    "run_sweep",
    "run_variant",
    "scenario_data",
    "select_methods",
    "set_key",
    "variant_outcome",
]

FAILED, INTERRUPTED, NOT_RUN = "failed", "interrupted", "not run"  # VariantResult.status
SYNC = "sync"  # scheduler value: run in this process, without Dask


# ---------------------------------------------------------------------------- running
def run_variant(data: dict, source: str = "", duration: float | None = None) -> dict:
    """Run one variant (in a worker): plain, picklable results, or the error that stopped it.

    ``{"status": "ok", "methods": {NAME: {"metrics", "settings", "label"}}, "baseline",
    "notes", "elapsed_s"}``; ``{"status": "failed", "error": "...", "elapsed_s"}`` if it could
    not run, or the same with the ``methods`` that finished if some method failed part-way
    (``error`` names each failed method). Ctrl-C raises ``RunInterrupted`` (from
    ``run_scenario``, with the partial ``ScenarioResult``).
    """
    from swell.sim.study import run_scenario

    start = time.perf_counter()
    try:
        scenario = parse_scenario(copy.deepcopy(data), source)
        if duration is not None:
            scenario = scenario.shortened(duration)
        result = run_scenario(scenario)  # on one BLAS thread: results do not depend on where
    except Exception as exc:  # noqa: BLE001 - the variant failed; the sweep goes on
        return {
            "status": "failed",
            "error": f"{type(exc).__name__}: {exc}",
            "elapsed_s": time.perf_counter() - start,
        }
    outcome = variant_outcome(result)
    outcome["elapsed_s"] = time.perf_counter() - start
    return outcome


def variant_outcome(result) -> dict:
    """A ``ScenarioResult`` as a variant's plain outcome (``run_variant``): ``ok``, ``failed``
    if a method failed, ``interrupted`` if Ctrl-C stopped it; the finished methods either way."""
    from swell.sim.result import _jsonable

    methods = {
        name: {
            "metrics": _jsonable(m.metrics),
            "settings": _jsonable(m.settings),
            "label": m.label,
            "torque_level": "sum_abs_torque_Nm" in m.metrics,
        }
        for name, m in result.methods.items()
    }
    outcome = {
        "status": "ok",
        "methods": methods,
        "baseline": result.baseline,
        "notes": list(result.notes),
    }
    errors = [f"method {name} failed: {f.describe()}" for name, f in result.failures.items()]
    if result.failures:
        outcome["status"] = FAILED
    if result.interrupted:
        outcome["status"] = INTERRUPTED
        during = f" during {result.interrupted_during}" if result.interrupted_during else ""
        errors.append(f"interrupted (Ctrl-C){during}; not run: {', '.join(result.not_run)}")
    if errors:
        outcome["error"] = "; ".join(errors)
    return outcome


@dataclass
class VariantResult:
    """What one variant produced: ``status`` is ``ok``, ``invalid`` (the loader rejected a
    value; it did not run), ``failed`` (it raised while running, or one of its methods did:
    ``methods`` holds those that finished), ``interrupted`` (Ctrl-C while it ran here; the
    methods it finished) or ``not run`` (Ctrl-C before it finished elsewhere or started)."""

    index: int
    params: dict[str, Any]
    status: str
    error: str = ""
    methods: dict[str, dict] = field(default_factory=dict)
    baseline: str = ""
    notes: list[str] = field(default_factory=list)
    elapsed_s: float = 0.0

    def describe(self) -> str:
        return ", ".join(f"{k}={v!r}" for k, v in self.params.items())


@dataclass
class SweepResult:
    """Every variant's result, in grid order, with the sweep's settings."""

    scenario: str
    source: str
    parameters: list[SweepParameter]
    mode: str
    duration: float | None
    variants: list[VariantResult]
    runner: dict = field(default_factory=dict)  # where it ran, workers, wall time
    methods: list[str] | None = None  # --methods: the methods kept (None: all)
    method_notes: list[str] = field(default_factory=list)  # what --methods changed
    interrupted: bool = False  # Ctrl-C: the unfinished variants are ``not run``

    @property
    def failures(self) -> list[VariantResult]:
        return [v for v in self.variants if v.status != "ok"]

    @property
    def torque_level(self) -> bool:
        return any(m.get("torque_level") for v in self.variants for m in v.methods.values())


VariantProgress = Callable[[int, int, VariantResult], None]  # (done, total, the one just done)


def run_sweep(
    scenario: str | Path | dict,
    parameters: Sequence[SweepParameter],
    *,
    mode: str = "grid",
    workers: int | None = None,
    scheduler: str | None = None,
    duration: float | None = None,
    progress: VariantProgress | None = None,
    variants: list[SweepVariant] | None = None,
    source: str | None = None,
    methods: Sequence[str] | None = None,
) -> SweepResult:
    """Run every variant of a sweep and gather their results (see the module docstring).

    ``workers``: local worker processes (default: one per core, at most one per variant);
    ``workers=1`` or ``scheduler="sync"`` runs in this process without Dask. ``scheduler``: the
    address of an existing Dask scheduler (``tcp://host:8786``) to run on instead. ``duration``
    shortens every variant (``Scenario.shortened``). ``progress(done, total, result)`` is called
    as each variant completes, in completion order. ``variants``: already built by
    ``build_variants`` (to report rejected ones before running). ``source``: the name the
    scenario is reported under when ``scenario`` is a data dict. ``methods``: run only these
    methods of the scenario (``select_methods``; give the same list to ``build_variants`` when
    passing ``variants``).
    """
    if duration is not None and not duration > 0:
        raise SweepError(f"duration must be > 0 s, got {duration}")
    if workers is not None and workers < 1:
        raise SweepError(f"workers must be >= 1, got {workers}")
    data, found = scenario_data(scenario)
    source = source or found
    selection = None if methods is None else select_methods(data, methods, source)
    if variants is None:
        variants = build_variants(data, parameters, mode, source, methods)
    name = str(data.get("name", source))
    results: dict[int, VariantResult] = {}
    total = len(variants)

    def record(variant: SweepVariant, outcome: dict) -> VariantResult:
        result = VariantResult(
            variant.index,
            dict(variant.params),
            outcome["status"],
            outcome.get("error", ""),
            outcome.get("methods", {}),
            outcome.get("baseline", ""),
            outcome.get("notes", []),
            float(outcome.get("elapsed_s", 0.0)),
        )
        results[variant.index] = result
        return result

    def finish(variant: SweepVariant, outcome: dict) -> None:
        result = record(variant, outcome)
        if progress is not None:
            progress(len(results), total, result)

    def gathered(runner: dict) -> SweepResult:
        return SweepResult(
            scenario=name,
            source=source,
            parameters=list(parameters),
            mode=mode,
            duration=duration,
            variants=[results[v.index] for v in variants],
            runner=runner,
            methods=None if selection is None else list(selection.methods),
            method_notes=[] if selection is None else list(selection.notes),
        )

    for v in variants:
        if v.error:
            finish(v, {"status": "invalid", "error": v.error})
    runnable = [v for v in variants if not v.error]
    start = time.perf_counter()
    sequential = scheduler == SYNC or (scheduler is None and workers == 1)
    runner: dict[str, Any] = {}
    running: SweepVariant | None = None  # the variant running in this process
    try:
        if sequential or not runnable:
            runner.update(scheduler="in-process", workers=1)
            for v in runnable:
                running = v
                outcome = run_variant(v.data, source, duration)
                running = None
                finish(v, outcome)
        else:
            _run_dask(runnable, source, duration, workers, scheduler, finish, runner)
    except KeyboardInterrupt as stop:
        partial = stop.result if isinstance(stop, RunInterrupted) else None
        if running is not None and running.index not in results and partial is not None:
            record(running, variant_outcome(partial))  # the methods it finished
        for v in runnable:
            if v.index not in results:
                record(v, {"status": NOT_RUN, "error": "interrupted (Ctrl-C) before it finished"})
        runner.update(interrupted=True, wall_time_s=time.perf_counter() - start)
        result = gathered(runner)
        result.interrupted = True
        done = sum(v.status == "ok" for v in result.variants)
        raise RunInterrupted(
            f"sweep of {name}: interrupted after {done} of {total} variant(s)", result
        ) from None
    runner["wall_time_s"] = time.perf_counter() - start
    return gathered(runner)


def _run_dask(
    runnable: list[SweepVariant],
    source: str,
    duration: float | None,
    workers: int | None,
    scheduler: str | None,
    finish: Callable[[SweepVariant, dict], None],
    runner: dict,
) -> None:
    """Submit the variants to a Dask cluster (a new LocalCluster, or ``scheduler``'s); where
    they ran goes in ``runner``."""
    import contextlib
    import logging

    from swell._extras import require

    feature = "swell sweep on worker processes or a Dask cluster (--workers 1 needs neither)"
    require("distributed", extra="sweep", feature=feature)
    from distributed import Client, LocalCluster, as_completed

    with contextlib.ExitStack() as stack:
        if scheduler:
            client = stack.enter_context(Client(scheduler, timeout="20s"))
            info = client.scheduler_info()
            runner.update(scheduler=scheduler, workers=len(info.get("workers", {})))
        else:
            n = min(workers or os.cpu_count() or 1, len(runnable))
            cluster = stack.enter_context(
                LocalCluster(
                    n_workers=n,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=":0",  # any free port: never clash with a dashboard
                    silence_logs=logging.ERROR,
                )
            )
            client = stack.enter_context(Client(cluster))
            runner.update(scheduler="local processes (dask LocalCluster)", workers=n)
        futures = {}
        for v in runnable:
            future = client.submit(
                run_variant, v.data, source, duration, key=f"swell-variant-{v.index}", pure=False
            )
            futures[future.key] = (future, v)
        for future in as_completed([f for f, _ in futures.values()]):
            variant = futures[future.key][1]
            if future.status == "error":
                exc = future.exception()
                outcome = {"status": "failed", "error": f"{type(exc).__name__}: {exc}"}
            elif future.status == "cancelled":
                outcome = {"status": "failed", "error": "cancelled by the Dask scheduler"}
            else:
                outcome = future.result()
            finish(variant, outcome)
