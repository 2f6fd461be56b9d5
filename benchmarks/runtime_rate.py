"""The runtime at 500 Hz: PEEC L = 10 on Sawyer (ch4_unconstrained's ``peec_L10``) against the
simulator, on the wall clock.

Prints and writes (``--json FILE``) for each variant: the overrun fraction and the overruns'
causes (a tick whose own work took a period, ``long_tick``, or one that started so late that it
could not finish in time, ``late_start``: the scheduler running something else), the jitter
(sleep until the deadline: tick start minus deadline), a tick's work, the input-to-command
latency, and the cost of each part of a tick (base source, arm read, safety, forecaster,
controller, send, garbage collection) as p50 / p99 microseconds. The controller's step is
also given as a multiple of the kinematic floor (``floors.py``) timed beside it on every tick's
arm state, in the loop. The target (issue 12): fewer than 1% of ticks overrun on a 2-core
machine. The simulated base source and arm include the
simulator's own work (the plant step, the sensing, the tracking-error record), which a real
interface would not have.

Variants, run in the same process, alternating in rounds so that a change in the machine's
load falls on all of them alike (``--rounds`` rounds of ``--seconds`` each):

- ``--gc both``: the runtime's garbage-collector control (``Runtime(gc_control=True)``: frozen,
  disabled, young generations collected once a second) against Python's automatic collector;
- ``--nice N,M,...``: the process's nice values (negative ones need the privilege), each a
  variant;
- ``--spin S,T,...``: the wall clock's spin before each deadline (s; 0: sleep only), each a
  variant;
- ``--fifo P``: SCHED_FIFO at priority P for every variant.

    PYTHONPATH=src python benchmarks/runtime_rate.py --seconds 10 --rounds 3 --gc both --nice 0,-10
    PYTHONPATH=src python benchmarks/runtime_rate.py --seconds 20 --fifo 10
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import platform
import time
from pathlib import Path

from threadpoolctl import threadpool_limits

from floors import KINEMATIC_FLOOR, kinematic_floor
from swell.runtime.clock import MonotonicClock
from swell.runtime.priority import request_fifo
from swell.runtime.sim import build_sim
from swell.runtime.stats import PARTS, LogHistogram
from swell.sim.scenario import load_scenario


class CollectorPauses:
    """Python's collections during a run (``gc.callbacks``): how many, and their durations
    (``skip_full``: the first full collection is not counted: the gc control's, before the
    first tick)."""

    def __init__(self, skip_full: bool) -> None:
        self.pauses = LogHistogram()
        self.by_generation = [0, 0, 0]
        self._start = 0.0
        self._skip = skip_full
        self.full_pause: float | None = None  # s, the skipped one: what a full one costs

    def __call__(self, phase: str, info: dict) -> None:
        if phase == "start":
            self._start = time.perf_counter()
        elif self._skip and info["generation"] == 2:
            self._skip = False
            self.full_pause = time.perf_counter() - self._start
        else:
            self.pauses.add(time.perf_counter() - self._start)
            self.by_generation[info["generation"]] += 1


class FloorBeside:
    """The rig's controller with the kinematic floor (``floors.py``) timed on each tick's arm
    state right before its step, in the loop itself: the floor and the step meet the same
    caches, and their ratio survives the machine's changes of speed (issue 15). The runtime's
    ``controller`` part therefore includes the floor's 1-3 us; ``step`` alone is here."""

    def __init__(self, controller, robot) -> None:
        self._controller = controller
        self._floor = kinematic_floor(robot)
        self.floor = LogHistogram()
        self.step_alone = LogHistogram()

    def __getattr__(self, name: str):
        return getattr(self._controller, name)

    def step(self, arm, base, forecast, reference):
        start = time.perf_counter()
        self._floor(arm.q)
        middle = time.perf_counter()
        command = self._controller.step(arm, base, forecast, reference)
        self.step_alone.add(time.perf_counter() - middle)
        self.floor.add(middle - start)
        return command


def one_run(scenario, method, rate, seconds, gc_control: bool, spin: float | None) -> dict:
    """One run of ``seconds``; its stats JSON with the tracking error and the collector's
    pauses."""
    clock = MonotonicClock() if spin is None else MonotonicClock(spin)
    rig = build_sim(scenario, clock, method=method, rate=rate, seconds=seconds)
    timed = rig.controller = FloorBeside(rig.controller, rig.world.robot)
    runtime = rig.runtime()
    runtime.gc_control = gc_control
    pauses = CollectorPauses(skip_full=gc_control)
    gc.callbacks.append(pauses)
    try:
        summary = runtime.run(seconds)
    finally:
        gc.callbacks.remove(pauses)
    out = summary.as_dict()
    out["_pauses"] = pauses
    out["mean_position_error_mm"] = 1e3 * rig.world.mean_error(rig.scenario.skip)
    out["_histograms"] = runtime.stats  # merged across rounds below
    out["_floor"] = (timed.floor, timed.step_alone)
    return out


def merge(runs: list[dict]) -> dict:
    """The rounds of one variant as one run: counts summed, histograms merged."""
    stats = [run.pop("_histograms") for run in runs]
    floors = [run.pop("_floor") for run in runs]
    floor, step = floors[0]
    for other_floor, other_step in floors[1:]:
        _add(floor, other_floor)
        _add(step, other_step)
    pauses = [run.pop("_pauses") for run in runs]
    for other in pauses[1:]:
        _add(pauses[0].pauses, other.pauses)
        pairs = zip(pauses[0].by_generation, other.by_generation, strict=True)
        pauses[0].by_generation = [a + b for a, b in pairs]
    total = stats[0]
    for other in stats[1:]:
        for name in ("jitter", "work", "latency", "base_age", "arm_age"):
            _add(getattr(total, name), getattr(other, name))
        for part in PARTS:
            _add(total.parts[part], other.parts[part])
        total.ticks += other.ticks
        total.overruns += other.overruns
        total.skipped += other.skipped
        for cause, n in other.overrun_causes.items():
            total.overrun_causes[cause] += n
    out = total.as_dict()
    out["rounds"] = [
        {k: run[k] for k in ("ticks", "overruns", "overrun_fraction", "ended")} for run in runs
    ]
    out["safety"] = {k: sum(run["safety"][k] for run in runs) for k in runs[0]["safety"]}
    out["mean_position_error_mm"] = sum(r["mean_position_error_mm"] for r in runs) / len(runs)
    out["kinematic_floor_us"] = floor.summary(1e6)
    out["controller_step_us"] = step.summary(1e6)
    out["controller_step_over_kinematic_floor"] = step.percentile(50) / floor.percentile(50)
    fulls = [1e6 * p.full_pause for p in pauses if p.full_pause is not None]
    out["collections"] = {
        "by_generation": pauses[0].by_generation,
        "pause_us": pauses[0].pauses.summary(1e6),
        "full_collection_before_run_us": max(fulls) if fulls else None,
    }
    return out


def _add(h: LogHistogram, other: LogHistogram) -> None:
    h.counts += other.counts
    h.n += other.n
    h.max = max(h.max, other.max)


def report(name: str, result: dict, period_us: float) -> None:
    causes = result["overrun_causes"]
    print(
        f"[{name}] {result['ticks']} ticks, {result['overruns']} overruns "
        f"({100 * result['overrun_fraction']:.2f}%: {causes['long_tick']} long ticks, "
        f"{causes['late_start']} late starts), {result['skipped']} skipped; per round "
        + ", ".join(f"{100 * r['overrun_fraction']:.2f}%" for r in result["rounds"])
    )
    for key, label in (("jitter_us", "jitter"), ("work_us", "tick work"),
                       ("latency_us", "latency")):  # fmt: skip
        s = result[key]
        print(f"  {label:<11} p50 {s['p50']:8.1f}  p99 {s['p99']:8.1f}  max {s['max']:8.1f} us")
    f, st = result["kinematic_floor_us"], result["controller_step_us"]
    print(
        f"  controller step {result['controller_step_over_kinematic_floor']:.2f}x the kinematic "
        f"floor timed beside it (p50 {st['p50']:.1f} / {f['p50']:.1f} us)"
    )
    total = 0.0
    for part in PARTS:
        s = result["part_us"][part]
        if s["p50"] is None:
            print(f"  {part:<11} (not run)")
            continue
        share = s["p50"] / period_us if part != "gc" else 0.0
        total += share
        print(
            f"  {part:<11} p50 {s['p50']:7.1f} us ({100 * share:4.1f}% of the period)  "
            f"p99 {s['p99']:7.1f} us  max {s['max']:8.1f} us"
        )
    c = result["collections"]
    if c["full_collection_before_run_us"] is not None:
        print(
            f"  a full collection (before the run, off the clock) took "
            f"{1e-3 * c['full_collection_before_run_us']:.1f} ms at most"
        )
    if not sum(c["by_generation"]):
        print("  collections during the run: none")
    else:
        p = c["pause_us"]
        print(
            f"  collections {c['by_generation']} (generations 0/1/2): pause p50 {p['p50']:.1f}"
            f"  p99 {p['p99']:.1f}  max {p['max']:.1f} us"
        )
    print(
        f"  sum of p50s (gc aside: {'once a second' if 'control' in name else 'none'}): "
        f"{100 * total:.1f}% of the {period_us:.0f} us period; tracking "
        f"{result['mean_position_error_mm']:.3f} mm; safety events: "
        f"{ {k: v for k, v in result['safety'].items() if v} or 'none' }"
    )


def _name(gc_control: bool, nice: int | None, spin: float | None) -> str:
    name = "gc control" if gc_control else "python gc"
    if nice is not None:
        name += f", nice {nice}"
    return name if spin is None else f"{name}, spin {1e6 * spin:g} us"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="s per round")
    parser.add_argument("--rounds", type=int, default=1)
    parser.add_argument("--rate", type=float, default=500.0)
    parser.add_argument("--scenario", default="ch4_unconstrained")
    parser.add_argument("--method", default="peec_L10")
    parser.add_argument(
        "--gc",
        choices=("on", "off", "both"),
        default="on",
        help="the runtime's collector control (on), Python's (off), or both",
    )
    parser.add_argument("--nice", default="", help="nice values, comma-separated (variants)")
    parser.add_argument("--spin", default="", help="clock spins (s), comma-separated (variants)")
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument(
        "--fifo", type=int, default=0, help="run under SCHED_FIFO at this priority (0: no)"
    )
    args = parser.parse_args()
    refused = request_fifo(args.fifo) if args.fifo else "not asked"
    gcs = {"on": [True], "off": [False], "both": [True, False]}[args.gc]
    nices = [int(v) for v in args.nice.split(",") if v.strip()] or [None]
    spins = [float(v) for v in args.spin.split(",") if v.strip()] or [None]
    variants = [(g, n, sp) for sp in spins for n in nices for g in gcs]
    scenario = load_scenario(args.scenario)
    runs: dict[tuple, list[dict]] = {v: [] for v in variants}
    started = time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime())
    load_before = os.getloadavg()
    refusals = {}
    with threadpool_limits(limits=1):  # one BLAS thread: the loop is one thread
        for _ in range(args.rounds):
            for gc_control, nice, spin in variants:
                if nice is not None:
                    try:
                        os.setpriority(os.PRIO_PROCESS, 0, nice)
                    except OSError as exc:
                        refusals[nice] = str(exc)
                runs[gc_control, nice, spin].append(
                    one_run(scenario, args.method, args.rate, args.seconds, gc_control, spin)
                )
    period_us = 1e6 / args.rate
    result = {
        "scenario": args.scenario,
        "method": args.method,
        "rate_hz": args.rate,
        "seconds_per_round": args.seconds,
        "rounds": args.rounds,
        "sched_fifo": args.fifo if refused is None else f"no: {refused}",
        "nice_refused": refusals,
        "started": started,
        "load_average_before": load_before,
        "load_average_after": os.getloadavg(),
        "machine": {"python": platform.python_version(), "cpus": os.cpu_count()},
        "kinematic_floor": KINEMATIC_FLOOR,
        "variants": {_name(*v): merge(runs[v]) for v in variants},
    }
    print(
        f"{args.method} on {args.scenario} at {args.rate:g} Hz, {args.rounds} x {args.seconds:g} s "
        f"per variant (SCHED_FIFO: {result['sched_fifo']}); started {started}, "
        f"load average {load_before[0]:.1f} -> {result['load_average_after'][0]:.1f} on "
        f"{os.cpu_count()} CPUs"
    )
    for name, variant in result["variants"].items():
        report(name, variant, period_us)
    if args.json is not None:
        args.json.write_text(json.dumps(result, indent=2) + "\n")
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
