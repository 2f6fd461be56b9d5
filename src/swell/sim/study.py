"""Running a scenario: build everything from the file, tune the PID baselines, run each method
(and the latency sweep, if any) and gather a ``ScenarioResult``.

Fairness. Every ``*_tuned`` PID gets a grid search over (kp, ki, ko) on the scenario's own base
motion and task (the first ``tuning.duration`` seconds), scored by mean position error with
diverged runs discarded; the winning gains are reported with the result. The thesis's gains are
always run too (as ``pid``/``pid_feedforward``). In the latency sweep the tuned baseline is
re-tuned at every latency and noise level, so it is never handicapped by gains chosen for another
condition.

Nothing lost. ``run_scenario`` runs the entries (methods, then the ``@mismatch`` runs; in a
latency study each method at each latency and noise level) one by one and records what became of
each. A method that raises part-way (anything but a numerical divergence, which the loop already
ends as a diverged run with metrics) is recorded in ``ScenarioResult.failures`` with its error's
type and message and the stage (tuning or run), and the other entries still run; a
``ScenarioError`` (the scenario itself is wrong, so every method would fail alike) propagates.
Ctrl-C (``KeyboardInterrupt``) stops the run and raises ``RunInterrupted`` carrying the result of
the entries that finished, marked interrupted (``interrupted_during``, ``not_run``).

Determinism. Every run uses one BLAS/OpenMP thread (``ScenarioRunner.run``): OpenBLAS's results
depend in the last bits on its thread count, which differs between a Dask worker (one thread) and
an interactive process (one per core), so without the limit ``swell run`` and ``swell sweep`` of
one scenario gave metrics differing at about 1e-9 relative.
"""

from __future__ import annotations

import itertools
import logging
from collections.abc import Callable
from dataclasses import replace

import numpy as np
import pinocchio as pin
from threadpoolctl import threadpool_limits

from swell.control import PIDGains
from swell.errors import (
    DivergedError,
    RunInterrupted,
    ScenarioError,
    UnreachableError,
)
from swell.robots import load
from swell.robots.ik import solve_ik
from swell.sim import scenario_keys
from swell.sim.actuator import ActuatorConfig
from swell.sim.controllers import build_wrench, make_controller, method_settings
from swell.sim.kinematic_plant import KinematicPlantConfig
from swell.sim.latency_study import run_latency_study
from swell.sim.ledger import EntryLedger, gains_text, scenario_result
from swell.sim.loop import LoopConfig, run_closed_loop
from swell.sim.metrics import run_metrics
from swell.sim.plant_model import PlantModel
from swell.sim.result import MethodResult, ScenarioResult
from swell.sim.scenario import MethodSpec, Scenario
from swell.sim.sensing import ImuFixSensorConfig, sensor_config, with_estimator
from swell.sim.setup import build_base, build_reference, check_reachable, forecaster_factory
from swell.sim.torque_plant import TorquePlantConfig

logger = logging.getLogger(__name__)

Progress = Callable[[str, int, int], None]  # (label, done, total) per tick of a run


def _sweep_values(scenario: Scenario) -> list[float]:
    return [] if scenario.sweep is None else list(scenario.sweep.latency_ms)


class ScenarioRunner:
    """Runs the methods of one scenario on a shared robot, base motion and task.

    ``shared``: another runner of a variant of the same scenario (a latency study's), whose
    robot, base motion and task this one reuses instead of building and checking them again.
    """

    def __init__(
        self,
        scenario: Scenario,
        progress: Progress | None = None,
        shared: ScenarioRunner | None = None,
    ) -> None:
        self.scenario = scenario
        self.progress = progress
        self.sensor = sensor_config(scenario.sensor)
        self.forecaster = forecaster_factory(scenario)
        if shared is not None:
            self.robot, self.base, self.reference = shared.robot, shared.base, shared.reference
            return
        self.robot = load(scenario.robot)
        horizon = max((m.horizon for m in scenario.methods), default=0)
        latency = max([self.sensor.latency, *[v / 1000 for v in _sweep_values(scenario)]])
        latency += getattr(self.sensor, "total_latency", latency) - self.sensor.latency
        needed = scenario.warmup + scenario.duration + (horizon + 5) * scenario.dt + latency + 0.5
        self.base = build_base(scenario, needed)
        self.reference = build_reference(scenario)
        check_reachable(scenario, self.robot, self.base)

    def loop_config(
        self, method: MethodSpec, duration: float, model: dict | None = None
    ) -> LoopConfig:
        """The loop of one run of ``method``: the scenario's sensor (both levels), and the
        kinematic plant or the torque plant (with the scenario's wrench and actuators). Only an
        online forecaster needs the warm-up, so torque-level runs of a scenario without one
        start at once (velocity-level runs always spend it: the shipped Chapter 4 scenarios are
        defined on that timing)."""
        scenario = self.scenario
        sensor = with_estimator(self.sensor, method.sensing == "estimated")
        if not method.torque_level:
            plant = KinematicPlantConfig(scenario.plant_lag, scenario.plant_delay_steps)
            return LoopConfig(scenario.dt, duration, scenario.warmup, sensor=sensor,
                              plant=plant)  # fmt: skip
        options = scenario.plant
        actuator = ActuatorConfig(
            options.get("torque_delay_steps", 0),
            options.get("torque_lag", 0.0),
            options.get("torque_noise", 0.0),
            options.get("seed", 0),
        )
        model = scenario.plant_model if model is None else model
        plant = TorquePlantConfig(
            substeps=scenario.plant_substeps,
            wrench=build_wrench(scenario),
            actuator=actuator,
            end_stops=options.get("end_stops", True),
            model=PlantModel(**model),
        )
        # the warm-up fills an online forecaster's window, and lets a base state estimator settle
        estimated = isinstance(sensor, ImuFixSensorConfig) and sensor.estimator
        warmup = scenario.warmup if scenario.online_forecast or estimated else 0.0
        return LoopConfig(scenario.dt, duration, warmup, sensor=sensor, plant=plant)

    def initial_configuration(self, config: LoopConfig) -> np.ndarray | None:
        """The scenario's ``[initial]`` start: its ``q``, or for a ``seed`` the inverse
        kinematics of the reference's first pose from seeded random configurations (the same
        end-effector pose, another joint configuration), the first whose joints are all at least
        ``START_MARGIN`` of their range clear of their limits (a start on a limit would measure
        the start, not the method); None: the loop's default (inverse kinematics from the
        robot's home configuration)."""
        initial, robot = self.scenario.initial, self.robot
        if initial.get("q") is not None:
            q = np.asarray(initial["q"], dtype=float)  # joint positions (continuous: angles)
            if q.shape != (robot.nv,):
                raise ScenarioError(
                    f"'initial.q' must give {robot.nv} joint positions for {robot.name!r}, "
                    f"got {q.size}",
                    "initial.q",
                )
            outside = np.flatnonzero((q < robot.lower) | (q > robot.upper))
            if outside.size:
                raise ScenarioError(
                    f"'initial.q': joints {(outside + 1).tolist()} (1-based) are outside their "
                    "position limits",
                    "initial.q",
                )
            return robot.configuration(q)
        if initial.get("seed") is None:
            return None
        rng = np.random.default_rng(initial["seed"])
        T_world_base = self.base.pose(self.base.t[0] + config.warmup)
        p, R, _ = self.reference.sample(np.zeros(1))
        target = T_world_base.actInv(pin.SE3(R[0], p[0]))
        room = START_MARGIN * (robot.upper - robot.lower)
        room = np.where(np.isfinite(room), room, 0.0)
        last: Exception | None = None
        for _ in range(START_ATTEMPTS):  # the first start clear of every limit
            start = robot.random_configuration(rng, margin=0.1)
            seed = int(rng.integers(2**31))  # the restarts, if the start does not converge
            try:
                q = solve_ik(robot, target, q_init=start, seed=seed, what="reference pose at t = 0")
            except UnreachableError as exc:
                last = exc
                continue
            positions = robot.joint_positions(q)
            if np.all(positions >= robot.lower + room) and np.all(positions <= robot.upper - room):
                return q
        why = f" (last: {last})" if last is not None else ""
        raise ScenarioError(
            f"'initial.seed' {initial['seed']}: no start with the end-effector on the reference "
            f"and every joint {START_MARGIN:.0%} of its range clear of its limits in "
            f"{START_ATTEMPTS} tries{why}",
            "initial.seed",
        )

    def run(
        self,
        method: MethodSpec,
        gains: PIDGains | None = None,
        duration: float | None = None,
        label: str | None = None,
        quiet: bool = False,
        model: dict | None = None,
    ) -> MethodResult:
        """One closed-loop run of ``method`` (optionally with other PID gains or length, or on a
        plant ``model`` other than the scenario's: the ``[plant.model]`` keys), on one BLAS
        thread (see the module docstring: results then do not depend on where it ran)."""
        with threadpool_limits(limits=1):
            return self._run(method, gains, duration, label, quiet, model)

    def _run(
        self,
        method: MethodSpec,
        gains: PIDGains | None,
        duration: float | None,
        label: str | None,
        quiet: bool,
        model: dict | None,
    ) -> MethodResult:
        scenario = self.scenario
        controller = make_controller(self.robot, scenario, method, gains)
        config = self.loop_config(method, duration or scenario.duration, model)
        name = label or method.name
        progress = None
        if self.progress is not None and not quiet:
            report = self.progress

            def progress(done: int, total: int) -> None:
                report(name, done, total)

        forecaster = "perfect" if scenario.forecast_model == "perfect" else self.forecaster
        log = run_closed_loop(
            self.robot,
            controller,
            self.base,
            self.reference,
            config,
            forecaster=forecaster,
            q0=self.initial_configuration(config),
            name=name,
            progress=progress,
        )
        metrics = run_metrics(log, skip=run_skip(scenario, config.duration))
        sensor = with_estimator(self.sensor, method.sensing == "estimated")
        settings = method_settings(scenario, method, controller, sensor)
        if model is not None:
            settings["plant_model"] = dict(model)
        return MethodResult(name, log, metrics, settings, method.label)

    def tune_gamma(self, method: MethodSpec) -> tuple[float, list[tuple[float, float]]]:
        """Best null-space damping gamma for a tuned WLN on the ``tuning.gamma`` grid.

        Each gamma runs the first ``tuning.duration`` seconds; its score is the mean sum of
        absolute joint torques (Table 5.2's measure). Runs that diverge, hit a joint limit or
        track worse than three times the untuned method's mean position error are discarded, so
        torque is not bought with tracking. Returns the best gamma and every (gamma, score).
        """
        tuning = self.scenario.tuning
        if tuning is None or not tuning.gamma:
            raise ScenarioError(f"method {method.name!r} is tuned but 'tuning.gamma' is empty")
        reference = self.run(method, duration=tuning.duration, quiet=True).metrics
        max_error = 3.0 * max(reference["position_error_mm"]["mean"], 1e-3)
        best, best_score, scores = None, np.inf, []
        for i, gamma in enumerate(tuning.gamma):
            candidate = replace(method, gamma=gamma)
            metrics = self.run(candidate, duration=tuning.duration, quiet=True).metrics
            if self.progress is not None:
                self.progress(f"tuning {method.name}", i + 1, len(tuning.gamma))
            score = metrics["sum_abs_torque_Nm"]["mean"]
            ok = (
                not metrics["diverged"]
                and metrics["joint_limit_violations"] == 0
                and metrics["position_error_mm"]["mean"] <= max_error
                and np.isfinite(score)
            )
            scores.append((gamma, float(score) if ok else float("nan")))
            if ok and score < best_score:
                best, best_score = gamma, score
        if best is None:
            raise DivergedError(f"every gamma on the tuning grid failed for {method.name!r}")
        return float(best), scores

    def tune(self, method: MethodSpec) -> PIDGains:
        """Best (kp, ki, ko) on the grid of the scenario's [tuning] table.

        Each gain set runs the first ``tuning.duration`` seconds; its score is the mean position
        error plus the mean angle error, each relative to the thesis-gain PID's on the same run
        (so neither error is traded away unseen). Diverged runs are discarded.
        """
        tuning = self.scenario.tuning
        if tuning is None:
            raise ScenarioError(f"method {method.name!r} is tuned but there is no [tuning] table")
        reference = self.run(method, None, tuning.duration, quiet=True).metrics
        pos_ref = max(reference["position_error_mm"]["mean"], 1e-3)
        ang_ref = max(reference["angle_error_deg"]["mean"], 1e-3)
        best, best_score = None, np.inf
        grid = list(itertools.product(tuning.kp, tuning.ki, tuning.ko))
        for i, (kp, ki, ko) in enumerate(grid):
            gains = PIDGains(
                kp=kp, ki=ki, ko=ko, ki_orientation=self.scenario.pid["ki_orientation"]
            )
            metrics = self.run(method, gains, tuning.duration, quiet=True).metrics
            if self.progress is not None:
                self.progress(f"tuning {method.name}", i + 1, len(grid))
            score = (
                metrics["position_error_mm"]["mean"] / pos_ref
                + metrics["angle_error_deg"]["mean"] / ang_ref
            )
            if not metrics["diverged"] and np.isfinite(score) and score < best_score:
                best, best_score = gains, score
        if best is None:
            raise DivergedError(f"every gain set on the tuning grid diverged for {method.name!r}")
        return best


def run_scenario(scenario: Scenario, progress: Progress | None = None) -> ScenarioResult:
    """Run every method of ``scenario`` (tuning the ``tuned`` ones first), or its sweep.

    A method that fails part-way is recorded in the result's ``failures`` and the others run;
    Ctrl-C raises ``RunInterrupted`` with the result of what finished (module docstring).
    """
    with threadpool_limits(limits=1):  # building the base motion and the reachability check too
        runner = ScenarioRunner(scenario, progress)
        if scenario.sweep is not None:
            return run_latency_study(runner)
        return _run_methods(runner)


def _run_methods(runner: ScenarioRunner) -> ScenarioResult:
    scenario = runner.scenario
    names = [m.name for m in scenario.methods]
    mismatch = [] if scenario.mismatch is None else list(scenario.mismatch["methods"])
    ledger = EntryLedger(names + [f"{name}@mismatch" for name in mismatch if name in names])
    ran: dict[str, tuple[MethodSpec, PIDGains | None]] = {}
    notes = ledger.notes
    settings = {"source": scenario.source}
    try:
        for method in scenario.methods:
            ok, tuned = ledger.attempt(
                method.name, "tuning", lambda m=method: _tuned(runner, m, notes)
            )
            if not ok:
                continue
            method, gains = tuned
            ok, result = ledger.attempt(
                method.name, "run", lambda m=method, g=gains: runner.run(m, g)
            )
            if gains is not None:  # after the run, as the notes have always been ordered
                notes.append(f"{method.name}: best gains on the tuning grid {gains_text(gains)} "
                             f"(first {scenario.tuning.duration:g} s, position + angle error "
                             "relative to the thesis gains)")  # fmt: skip
            if ok:
                ledger.finish(method.name, result)
                ran[method.name] = (method, gains)
        if scenario.mismatch is not None:
            _run_mismatch(runner, ledger, ran)
    except KeyboardInterrupt:
        result = scenario_result(runner, ledger.methods, scenario.baseline, notes, settings)
        raise RunInterrupted(
            f"{scenario.name}: interrupted", ledger.mark(result, interrupted=True)
        ) from None
    return ledger.mark(scenario_result(runner, ledger.methods, scenario.baseline, notes, settings))


def _tuned(
    runner: ScenarioRunner, method: MethodSpec, notes: list[str]
) -> tuple[MethodSpec, PIDGains | None]:
    """``method`` ready to run: a tuned torque-level method with its best gamma (noted), a tuned
    PID with its best gains; others as they are."""
    scenario = runner.scenario
    if not method.tuned:
        return method, None
    if method.torque_level:
        gamma, scores = runner.tune_gamma(method)
        grid = ", ".join(f"{g:g}: {s:.2f}" for g, s in scores)
        notes.append(
            f"{method.name}: best null-space damping on the tuning grid gamma={gamma:g} "
            f"(first {scenario.tuning.duration:g} s, mean sum |tau| in N m per gamma: {grid}; "
            "nan = diverged, hit a joint limit or tracked > 3x worse)"
        )
        return replace(method, gamma=gamma), None
    return method, runner.tune(method)


def _run_mismatch(
    runner: ScenarioRunner, ledger: EntryLedger, ran: dict[str, tuple[MethodSpec, PIDGains | None]]
) -> None:
    """The ``[mismatch]`` runs: each listed method (as tuned) on the mismatched plant model."""
    scenario = runner.scenario
    model = {k: v for k, v in scenario.mismatch.items() if k != "methods"}
    described = ", ".join(
        f"{k} {np.asarray(v).tolist()}"
        for k, v in model.items()
        if not np.array_equal(np.asarray(v), np.asarray(_MODEL_DEFAULTS[k]))
    )
    ledger.notes.append(f"@mismatch: the plant differs from the controllers' model: {described}")
    for name in scenario.mismatch["methods"]:
        key = f"{name}@mismatch"
        if key not in ledger.pending:  # the scenario's methods were narrowed after loading
            ledger.notes.append(f"{key} not run: {name} is not among the methods run")
            continue
        if name not in ran:
            ledger.notes.append(f"{key} not run: {name} failed")
            continue
        method, gains = ran[name]
        ok, result = ledger.attempt(
            key, "run", lambda m=method, g=gains, k=key: runner.run(m, g, label=k, model=model)
        )
        if ok:
            ledger.finish(key, result)


def run_skip(scenario: Scenario, duration: float) -> float:
    """The start-up transient a run of ``duration`` seconds leaves out of its metrics: the
    scenario's ``skip``, or for a shorter run (a tuning run) at most 20% of it, the rule of
    ``Scenario.with_duration``."""
    if duration >= scenario.duration:
        return scenario.skip
    return min(scenario.skip, 0.2 * duration)


START_MARGIN = 0.1  # of each joint's range: how far a random start must be from the limits
START_ATTEMPTS = 50

_MODEL_DEFAULTS = {
    k.name: (tuple(k.default) if isinstance(k.default, list) else k.default)
    for k in scenario_keys.PLANT_MODEL.keys
}
