"""The torque-level steps and the torque plant for Sawyer against the dynamic floor, in one run.

    python benchmarks/torque_step.py [--json FILE] [--ticks N]

Each controller (WLN, PJTM L = 0 and L = 30, EJTM, EJTM + PJTM L = 30) first runs its own closed
loop on `spir` motion at 100 Hz (the ch5_pjtm task, perfect forecast of the base rotations;
the EJTM runs hold a 3 kg payload, applied by the plant too), and every tick's inputs are
recorded; the plant's calls are recorded in the PJTM L = 30 runs, with 10 RK4 substeps per tick
(1 kHz) and with the 3 the shipped scenarios use. Then, round-robin on each tick
(``timing.interleave``), all in one group:

- ``dynamic_floor``: what Pinocchio must compute for a torque-level step, ``computeAllTerms``
  plus the end-effector's frame Jacobian (``floors.py``), on the recorded WLN states;
- ``<controller>``: its ``step`` on its recorded arm state, base measurement, forecast and
  reference (the per-tick dynamics from Pinocchio, the PD law of Eq. 5.20, the resolution of
  Eq. 5.12 or 5.14 and, for PJTM, the predicted gravity of Eq. 5.17 and dM/dt; for EJTM the
  wrench torque, the cost gradient of Eqs. 6.9-6.10 and the weighting of Eqs. 6.17-6.18);
- ``plant_rk4x10``, ``plant_rk4x3``: ``TorquePlant.step`` from the recorded state with the
  recorded torque and base samples: one 10 ms tick of work.

- ``plant_floor_rk4xN``: the plant's floor, the dynamic floor once per dynamics evaluation (4 per
  RK4 substep: 4 N calls back to back on the recorded plant state, as the plant makes its own;
  ``computeAllTerms`` gives M and the nonlinear effects a forward-dynamics evaluation needs).

The single dynamic floor runs cold, right after another callable's work (as a controller's own
Pinocchio calls do, once a tick), and the plant's floor hot, call after call (as the plant's
evaluations run): the same calls differ about 3x between the two.

Also the wall time of a 60 s torque-level run (PJTM L = 30, 3 substeps as shipped, on
`antarctic_auv`: on `spir` the task diverges after about 50 s) against its simulated time, three
runs (wall time, and against the CPU time the process got, as in ``control_step.py``).

Targets (issue 15, ratios in one run): WLN at most 8x the dynamic floor, PJTM L = 30 at most 10x,
EJTM at most 12x, the plant's work per 10 ms tick at most 15x its floor; the 60 s run at least
50x faster than real time.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from floors import DYNAMIC_FLOOR, dynamic_floor
from swell.control.ejtm import EJTM
from swell.control.pjtm import PJTM
from swell.control.wln import WLN
from swell.motion import generate
from swell.robots import ExternalWrench, load
from swell.sim.loop import LoopConfig, run_closed_loop
from swell.sim.reference import straight_line
from swell.sim.torque_plant import TorquePlant, TorquePlantConfig
from timing import Report, arguments, interleave

DT = 0.01
DOWN = np.diag([1.0, -1.0, -1.0])
PAYLOAD = ExternalWrench.payload(3.0)
WARMUP = 50  # replayed ticks not timed: first calls load caches
SEA_60S = "antarctic_auv"  # the 60 s run's sea (see realtime_factor)
METHODS = {
    "wln": (lambda r: WLN(r, DT, gamma=0.5), None),
    "pjtm_L0": (lambda r: PJTM(r, DT, horizon=0, gamma=0.5), None),
    "pjtm_L30": (lambda r: PJTM(r, DT, horizon=30, gamma=0.5), None),
    "ejtm": (lambda r: EJTM(r, DT, PAYLOAD, 0.8, 1.0, 0.2), PAYLOAD),
    "ejtm_pjtm_L30": (lambda r: EJTM(r, DT, PAYLOAD, 0.8, 1.0, 0.2, horizon=30), PAYLOAD),
}


class _Recorder:
    """A controller that keeps the inputs of every ``step`` and otherwise is the one it wraps
    (``run_closed_loop`` reads its horizon, limits and diagnostics)."""

    def __init__(self, controller) -> None:
        self.inner = controller
        self.inputs: list[tuple] = []

    def __getattr__(self, name: str):
        return getattr(self.inner, name)

    def step(self, arm, base, forecast, reference):
        self.inputs.append((arm, base, forecast, reference))
        return self.inner.step(arm, base, forecast, reference)


@dataclass
class Run:
    """One recorded closed loop: the step inputs, the plant's calls, the loop's figures."""

    inputs: list[tuple]
    plant: TorquePlant | None = None
    plant_calls: list[tuple] = field(default_factory=list)  # (q, dq, args, kwargs) per tick
    plant_s: float = 0.0  # wall time in TorquePlant.step
    step_s: float = 0.0  # wall time in the controller's step (the loop's own log)
    wall_s: float = 0.0
    cpu_s: float = 0.0  # CPU time of the process over the run
    ticks: int = 0

    def per_tick(self) -> dict[str, float]:
        """Mean wall time per tick (us): controller step, plant, the rest of the loop."""
        n = self.ticks
        rest = self.wall_s - self.step_s - self.plant_s
        return {
            "controller_step_us": self.step_s / n * 1e6,
            "plant_us": self.plant_s / n * 1e6,
            "rest_of_loop_us": rest / n * 1e6,
        }


def closed_loop(make, ticks: int, wrench=None, substeps: int = 10, sea: str = "spir") -> Run:
    """Run ``make(robot)``'s closed loop for ``ticks`` ticks, recording its inputs and the
    plant's (``TorquePlant.step`` is wrapped for the run's duration and restored after)."""
    robot = load("sawyer")
    duration = ticks * DT
    base = generate(sea, duration=duration + 2.0, rate=100, seed=1)
    line = straight_line([0.6, -0.2, 0.3], [0.6, 0.2, 0.3], DOWN, 1.0, max(duration - 1.0, 0.5))
    plant_config = TorquePlantConfig(substeps=substeps, wrench=wrench)
    config = LoopConfig(DT, duration, warmup=0.0, plant=plant_config)
    recorder = _Recorder(make(robot))
    run = Run(recorder.inputs)
    untimed = TorquePlant.step

    def recording(self, *args, **kwargs):
        run.plant = self
        run.plant_calls.append((self.q, self.dq, args, kwargs))
        start = time.perf_counter()
        out = untimed(self, *args, **kwargs)
        run.plant_s += time.perf_counter() - start
        return out

    TorquePlant.step = recording
    try:
        start, cpu = time.perf_counter(), time.process_time()
        log = run_closed_loop(robot, recorder, base, line, config, name="bench")
        run.wall_s = time.perf_counter() - start
        run.cpu_s = time.process_time() - cpu
    finally:
        TorquePlant.step = untimed
    if log.n < ticks:
        raise RuntimeError(
            f"the closed loop stopped after {log.n} of {ticks} ticks: {log.divergence}"
        )
    run.ticks = log.n
    run.step_s = float(log.step_time[: log.n].sum())
    return run


def replay_step(make, run: Run):
    """``step(i)``: a fresh controller's step on tick i of ``run`` (in order, as recorded)."""
    controller = make(load("sawyer"))
    controller.reset()
    inputs = run.inputs
    return lambda i: controller.step(*inputs[i])


def replay_plant(run: Run):
    """``tick(i)``: the plant's step i of ``run`` from its recorded state (q, dq set first)."""
    plant, calls = run.plant, run.plant_calls
    untimed = TorquePlant.step

    def tick(i: int) -> None:
        q, dq, args, kwargs = calls[i]
        plant.q, plant.dq = q, dq
        untimed(plant, *args, **kwargs)

    return tick


def plant_floor(run: Run, substeps: int):
    """``floor(i)``: the dynamic floor 4 * substeps times on the plant's state before tick i."""
    floor, calls, evaluations = dynamic_floor(load("sawyer")), run.plant_calls, 4 * substeps

    def tick(i: int) -> None:
        q, dq = calls[i][0], calls[i][1]
        for _ in range(evaluations):
            floor(q, dq)

    return tick


def realtime_factor(runs: int = 3) -> dict:
    """Wall time of 60 s PJTM L = 30 runs (3 RK4 substeps, as the shipped scenarios).

    On `antarctic_auv` motion: on `spir` (seed 1) this task leaves the 0.5 m divergence bound
    after 49-56 s (WLN too), which ends the run early; 30 s, the shipped scenarios' length, is
    fine there.
    """
    make = METHODS["pjtm_L30"][0]
    closed_loop(make, 150, substeps=3, sea=SEA_60S)  # first-call costs, once per process
    done = [closed_loop(make, 6000, substeps=3, sea=SEA_60S) for _ in range(runs)]
    factors = [6000 * DT / run.wall_s for run in done]
    cpu_factors = [6000 * DT / run.cpu_s for run in done]
    middle = done[int(np.argsort(factors)[len(factors) // 2])]
    return {
        "controller": f"pjtm_L30, RK4 3 substeps, {SEA_60S}, perfect forecast",
        "simulated_s": 60.0,
        "realtime_factors": factors,
        "realtime_factor_median": float(np.median(factors)),
        "cpu_realtime_factors": cpu_factors,  # against the CPU time the process got
        "cpu_realtime_factor_median": float(np.median(cpu_factors)),
        "median_run_per_tick": middle.per_tick(),
    }


def main() -> None:
    args = arguments(__doc__, "torque_step", ticks=1000)
    n = WARMUP + args.ticks
    report = Report("torque_step", robot="sawyer", rate_hz=1 / DT, dynamic_floor=DYNAMIC_FLOOR)
    closed_loop(METHODS["wln"][0], 100)  # imports, caches, first-call costs: not reported
    runs = {name: closed_loop(make, n, wrench) for name, (make, wrench) in METHODS.items()}
    plant3 = closed_loop(METHODS["pjtm_L30"][0], n, substeps=3)
    floor = dynamic_floor(load("sawyer"))
    states = [(arm.q, arm.dq) for arm, *_ in runs["wln"].inputs]
    calls = {"dynamic_floor": lambda i: floor(*states[i])}
    for name, (make, _) in METHODS.items():
        calls[name] = replay_step(make, runs[name])
    calls["plant_rk4x10"] = replay_plant(runs["pjtm_L30"])
    calls["plant_floor_rk4x10"] = plant_floor(runs["pjtm_L30"], 10)
    calls["plant_rk4x3"] = replay_plant(plant3)
    calls["plant_floor_rk4x3"] = plant_floor(plant3, 3)
    group = interleave(calls, args.ticks, reference="dynamic_floor", warmup=WARMUP)
    report.add_group("steps", group, f"torque-level steps and plant, Sawyer, {args.ticks} ticks")
    for what, name, bound in (
        ("WLN / dynamic floor", "wln", 8.0),
        ("PJTM L=30 / dynamic floor", "pjtm_L30", 10.0),
        ("EJTM / dynamic floor", "ejtm", 12.0),
    ):
        report.target(what, group.ratio(name), at_most=bound)
    for n_sub in (3, 10):
        report.target(
            f"plant tick (RK4 x{n_sub}) / its floor ({4 * n_sub} dynamic floors)",
            group.ratio(f"plant_rk4x{n_sub}", over=f"plant_floor_rk4x{n_sub}"),
            at_most=15.0,
        )
    report.figures["ejtm_pjtm_L30_over_dynamic_floor"] = group.ratio("ejtm_pjtm_L30")
    for n_sub in (3, 10):
        report.figures[f"plant_rk4x{n_sub}_over_one_cold_dynamic_floor"] = group.ratio(
            f"plant_rk4x{n_sub}"
        )
    rt = realtime_factor()
    report.figures["run_60s_torque"] = rt
    report.target(
        "60 s torque-level run (PJTM L=30, RK4 x3), x real time",
        rt["realtime_factor_median"],
        at_least=50.0,
    )
    report.target(
        "60 s torque-level run, x real time in CPU time",
        rt["cpu_realtime_factor_median"],
        at_least=50.0,
    )
    report.finish(args.json)


if __name__ == "__main__":
    main()
