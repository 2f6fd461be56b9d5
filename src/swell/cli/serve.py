"""``swell serve SCENARIO --sim``: run a scenario's controller in real time through the runtime
(``swell.runtime``), against swell's own simulator (``swell.runtime.sim``).

Prints a summary (ticks, overruns, jitter and latency percentiles, data ages, safety events,
the tracking error) and, with ``--stats FILE``, writes it as JSON (``RunSummary.as_dict``: at
least ``ticks``, ``overruns``, ``skipped``, ``jitter_us`` and ``latency_us`` {p50, p99, max},
``data_age_ms``, ``safety`` counts; plus the scenario, method, rate and the simulation's
tracking error).

Exit status: 0 when the run completed; 130 when Ctrl-C stopped it (cleanly, at a tick
boundary: the summary is printed and the stats written); 2 for a usage error.

``--record DIR`` records the run (a ROS 2 bag, MCAP storage, ``swell.runtime.recording``;
``swell replay DIR`` re-runs the controller on it). Not yet: interfaces to a real arm (ROS 2,
UR); ``--sim`` is the only mode.
"""

from __future__ import annotations

import json
from pathlib import Path

import typer
from rich.markup import escape

from swell.cli.common import SCENARIO_HELP, check_seconds, console, fail, reports_errors

EXIT_INTERRUPTED = 130  # Ctrl-C (128 + SIGINT), as `swell run`


def _ms(summary: dict, scale: str = "us") -> str:
    if summary["p50"] is None:
        return "none"
    return f"p50 {summary['p50']:.1f}  p99 {summary['p99']:.1f}  max {summary['max']:.1f} {scale}"


def serve_sim(scenario_name: str, seconds: float, rate: float | None, method: str | None,
              stats: Path | None, record: Path | None = None) -> int:  # fmt: skip
    """Build the simulated rig, run it in real time, print and write the summary; the exit
    status."""
    from swell.cli.recording import finish_recording, new_recorder, run_recorded, start_recording
    from swell.runtime.clock import MonotonicClock
    from swell.runtime.sim import build_sim
    from swell.sim.scenario import load_scenario

    out = console()
    recorder = new_recorder(record)  # refuses an existing DIR before the build
    scenario = load_scenario(scenario_name)
    rig = build_sim(scenario, MonotonicClock(), method=method, rate=rate, seconds=seconds)
    hz = rig.scenario.rate
    out.print(
        f"[bold]{escape(rig.scenario.name)}[/]: {escape(rig.method.name)} at {hz:g} Hz for "
        f"{seconds:g} s against the simulator (Ctrl-C stops)"
    )
    runtime = rig.runtime()
    start_recording(recorder, runtime, scenario_name, rig, seconds)
    summary = run_recorded(runtime, seconds, recorder)
    result = summary.as_dict()
    result.update(
        scenario=rig.scenario.name,
        method=rig.method.name,
        rate_hz=hz,
        sim={
            "mean_position_error_mm": 1e3 * rig.world.mean_error(rig.scenario.skip),
            "grid_ticks": rig.world.k,
            "ticks_held": rig.world.ticks_held,
        },
    )
    ticks = result["ticks"]
    out.print(f"ended: {summary.ended}; {ticks} ticks in {summary.seconds:.2f} s", markup=False)
    out.print(
        f"overruns: {result['overruns']} ({100 * result['overrun_fraction']:.2f}%), skipped "
        f"grid points: {result['skipped']}",
        markup=False,
    )
    out.print(f"jitter:   {_ms(result['jitter_us'])}", markup=False)
    out.print(f"latency:  {_ms(result['latency_us'])}", markup=False)
    for part in ("base", "arm"):
        out.print(f"{part} age: {_ms(result['data_age_ms'][part], 'ms')}", markup=False)
    events = {k: v for k, v in result["safety"].items() if v}
    out.print(f"safety:   {events or 'no events'}", markup=False)
    for kind, message in result["safety_first"].items():
        out.print(f"  {kind}: {message}", markup=False)
    out.print(
        f"tracking: mean position error {result['sim']['mean_position_error_mm']:.3f} mm "
        f"(after the first {rig.scenario.skip:g} s)",
        markup=False,
    )
    if stats is not None:
        stats.parent.mkdir(parents=True, exist_ok=True)
        stats.write_text(json.dumps(result, indent=2) + "\n")
        out.print(f"wrote {stats}", markup=False)
    finish_recording(recorder, result, out)
    return EXIT_INTERRUPTED if summary.ended == "stopped: SIGINT" else 0


def register(app: typer.Typer) -> None:
    """Add ``serve`` to the ``swell`` app."""

    @app.command("serve")
    @reports_errors
    def serve(
        scenario: str = typer.Argument(..., help=SCENARIO_HELP),
        sim: bool = typer.Option(
            True, "--sim/--no-sim", help="against swell's simulator (the only mode so far)"
        ),
        seconds: float = typer.Option(10.0, "--seconds", help="run time (s)"),
        rate: float | None = typer.Option(
            None, "--rate", help="control rate (Hz); default: the scenario's"
        ),
        stats: Path | None = typer.Option(None, "--stats", help="write the stats JSON here"),
        method: str | None = typer.Option(
            None, "--method", help="the method to run; default: the first predictive one"
        ),
        record: Path | None = typer.Option(
            None, "--record", help="record the run into this new directory (ROS 2 bag, MCAP)"
        ),
    ) -> None:
        """Run a scenario's controller in real time through the runtime, against the
        simulator: fixed rate, safety at the output stage, timing stats; --record DIR writes a
        ROS 2 bag that `swell replay DIR` re-runs. Not yet: real arms (ROS 2, UR)."""
        if not sim:
            fail("only --sim exists so far: the ROS 2 and UR interfaces are not written yet")
        check_seconds(seconds, "--seconds")
        code = serve_sim(scenario, seconds, rate, method, stats, record)
        if code:
            raise typer.Exit(code)
