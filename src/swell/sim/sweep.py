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

``run_sweep`` returns a ``SweepResult``; its files (``sweep.csv``, ``sweep.md``, ``sweep.json``
and ``sweep_METRIC.png``) are written by ``swell.report.sweep.write_sweep``.
"""

from __future__ import annotations

import copy
import itertools
import os
import re
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from swell.errors import RunInterrupted, SweepError
from swell.sim.result import TIMING_METRICS
from swell.sim.scenario import load_scenario_data, parse_scenario, unused_keys
from swell.sim.sweep_params import SweepParameter, check_key, parse_key, parse_set, set_key

__all__ = [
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
    "select_methods",
    "set_key",
]

MODES = ("grid", "zip")
FAILED, INTERRUPTED, NOT_RUN = "failed", "interrupted", "not run"  # VariantResult.status
SYNC = "sync"  # scheduler value: run in this process, without Dask


# ---------------------------------------------------------------------------- variants
@dataclass
class SweepVariant:
    """One point of the sweep: its parameter values, its edited TOML data, or why the loader
    rejected it."""

    index: int
    params: dict[str, Any]
    data: dict | None
    error: str = ""

    def describe(self) -> str:
        return ", ".join(f"{k}={v!r}" for k, v in self.params.items())


def scenario_data(scenario: str | Path | dict) -> tuple[dict, str]:
    """The TOML data and source of a shipped scenario name, a .toml path or a data dict."""
    if isinstance(scenario, dict):
        return copy.deepcopy(scenario), str(scenario.get("name", "scenario data"))
    return load_scenario_data(scenario)


# ---------------------------------------------------------------------------- --methods
@dataclass
class MethodSelection:
    """The scenario data cut down to some of its methods (``select_methods``)."""

    data: dict  # the edited TOML data
    methods: list[str]  # the kept methods, in the order given
    baseline: str  # the baseline of the kept methods
    notes: list[str]  # what changed besides the methods (baseline, dropped tables or keys)
    dropped: list[str]  # dotted paths of the tables and keys removed


def _method_names(data: dict) -> list[str]:
    methods = data.get("methods", [])
    return [m.get("name") if isinstance(m, dict) else None for m in methods]


def select_methods(data: dict, methods: Sequence[str], source: str = "") -> MethodSelection:
    """``data`` (a valid scenario's TOML data, not edited) with only ``methods`` kept.

    ``SweepError`` for an empty list, a repeated name or a name the scenario does not have (the
    message lists its methods). The kept ``[[methods]]`` tables come in the order given; the
    scenario's baseline stays if kept, else the first kept method is the baseline; ``[tuning]``
    stays only if a kept method is tuned; ``sweep.methods`` (a latency study) keeps the kept
    ones (the ``[sweep]`` table goes if none is left); any other key the kept methods do not
    read (``unused_reason``: ``[forecast]`` without a forecasting method, a kinematic-level key
    without kinematic methods...) is removed, so the loader accepts the result.
    """

    names = [str(m).strip() for m in methods]
    if not names or not all(names):
        raise SweepError("--methods needs at least one method name (NAME,NAME,...)")
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise SweepError(f"--methods: {repeated} given more than once")
    scenario = parse_scenario(copy.deepcopy(data), source)
    available = [m.name for m in scenario.methods]
    unknown = [n for n in names if n not in available]
    if unknown:
        raise SweepError(
            f"--methods: {unknown} not in the scenario {scenario.name!r}; its methods: {available}"
        )
    edited = copy.deepcopy(data)
    by_name = dict(zip(_method_names(edited), edited["methods"], strict=True))
    edited["methods"] = [by_name[n] for n in names]
    notes: list[str] = []
    dropped: list[str] = []
    baseline = scenario.baseline
    if baseline not in names:
        notes.append(
            f"the scenario's baseline {baseline!r} is not among --methods: {names[0]!r} is the "
            "baseline instead"
        )
        baseline = names[0]
    edited["baseline"] = baseline  # explicit: the first method may have changed
    specs = [m for m in scenario.methods if m.name in names]
    if "tuning" in edited and not any(m.tuned for m in specs):
        del edited["tuning"]
        dropped.append("tuning")
        notes.append("no kept method is tuned: [tuning] dropped")
    _keep_listed(edited, "sweep", names, "the [sweep] latency study", notes, dropped)
    _keep_listed(edited, "mismatch", names, "the [mismatch] runs", notes, dropped)
    emptied = set()
    for path, node, key, why in unused_keys(edited, specs, scenario.forecast_model):
        del node[key]
        where = f"{path}.{key}" if path else key
        dropped.append(where)
        notes.append(f"'{where}' dropped: {why}")
        emptied.add(path)
    for path in sorted(emptied, key=len, reverse=True):  # an emptied table goes too
        head, _, sub = path.partition(".")
        container, name = (edited.get(head), sub) if sub else (edited, head)
        if path and isinstance(container, dict) and container.get(name) == {}:
            del container[name]
    parse_scenario(copy.deepcopy(edited), source)  # the loader accepts the result
    return MethodSelection(edited, names, baseline, notes, dropped)


def _keep_listed(
    edited: dict, table: str, names: list[str], what: str, notes: list[str], dropped: list[str]
) -> None:
    """Keep only the kept methods in ``[table] methods``; drop the table if none is left."""
    node = edited.get(table)
    if not (isinstance(node, dict) and isinstance(node.get("methods"), list)):
        return
    kept = [m for m in node["methods"] if m in names]
    if kept:
        node["methods"] = kept
        return
    del edited[table]
    dropped.append(table)
    notes.append(f"no method of {what} is kept: [{table}] dropped")


_BY_INDEX = re.compile(r"^\s*methods\[\s*(\d+)\s*\]")


def _selected_key(data: dict, selection: MethodSelection, key: str, source: str) -> str:
    """``key`` of the full scenario ``data`` as a key of ``selection.data``: a method index
    becomes the method's name; ``SweepError`` if it addresses a method or key ``--methods``
    dropped (its value would be ignored)."""
    check_key(data, key, source)  # exists in the scenario itself
    path = parse_key(key)
    if path[0] == "methods" and len(path) > 1:
        index = path[1]
        name = _method_names(data)[index] if isinstance(index, int) else index[1:]
        if name not in selection.methods:
            raise SweepError(
                f"parameter key {key!r} sets method {name!r}, which --methods leaves out "
                f"(kept: {selection.methods})",
                key,
            )
        key = _BY_INDEX.sub(f"methods[{name}]", key)
    for gone in selection.dropped:
        if key == gone or key.startswith(gone + "."):
            raise SweepError(
                f"parameter key {key!r}: --methods {','.join(selection.methods)} drops "
                f"{gone!r} (the kept methods do not read it)",
                key,
            )
    check_key(selection.data, key, source)
    return key


def build_variants(
    data: dict,
    parameters: Sequence[SweepParameter],
    mode: str = "grid",
    source: str = "",
    methods: Sequence[str] | None = None,
) -> list[SweepVariant]:
    """The variants of a sweep, each parsed by the scenario loader.

    ``SweepError`` (before anything runs) for no parameters, a repeated key, an unknown key
    path, an unknown mode or zip lists of different lengths; ``ScenarioError`` if the scenario
    itself is invalid. A value the loader rejects makes that variant's ``error``. ``methods``:
    run only these (``select_methods``; each variant's data holds only them, and a key is
    resolved against the full scenario, ``methods[2]`` being its third method).
    """
    if mode not in MODES:
        raise SweepError(f"unknown sweep mode {mode!r}; modes: {MODES}")
    if not parameters:
        raise SweepError("a sweep needs at least one parameter (--set KEY=V1,V2,...)")
    keys = [p.key for p in parameters]
    repeated = sorted({k for k in keys if keys.count(k) > 1})
    if repeated:
        raise SweepError(f"parameter(s) {repeated} given more than once")
    parse_scenario(copy.deepcopy(data), source)  # the scenario itself must be valid
    if methods is not None:
        selection = select_methods(data, methods, source)
        set_keys = [_selected_key(data, selection, p.key, source) for p in parameters]
        data = selection.data
    else:
        for p in parameters:
            check_key(data, p.key, source)
        set_keys = keys
    if mode == "zip":
        lengths = {p.key: len(p.values) for p in parameters}
        if len(set(lengths.values())) > 1:
            raise SweepError(f"--zip needs value lists of one length, got {lengths}")
        combos = list(zip(*(p.values for p in parameters), strict=True))
    else:
        combos = list(itertools.product(*(p.values for p in parameters)))
    variants = []
    for i, combo in enumerate(combos):
        params = dict(zip(keys, combo, strict=True))
        edited = copy.deepcopy(data)
        for key, value in zip(set_keys, combo, strict=True):
            set_key(edited, key, value)
        variant = SweepVariant(i, params, edited)
        try:
            parse_scenario(copy.deepcopy(edited), source)
        except Exception as exc:  # noqa: BLE001 - reported with the variant, not raised
            variant.error = f"{type(exc).__name__}: {exc}"
            variant.data = None
        variants.append(variant)
    return variants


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
