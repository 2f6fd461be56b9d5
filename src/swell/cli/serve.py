"""``swell serve SCENARIO``: run a scenario's controller in real time through the runtime
(``swell.runtime``), against swell's own simulator (``--sim``, the default:
``swell.runtime.sim``) or a robot over ROS 2 (``--ros2``: ``swell.runtime.ros2``; joint states
and base pose in, commands out to a ros2_control forward velocity or effort controller; the
other end may be ``swell simnode SCENARIO``).

Prints a summary (ticks, overruns, jitter and latency percentiles, data ages, safety events,
the tracking error) and, with ``--stats FILE``, writes it as JSON (``RunSummary.as_dict``: at
least ``ticks``, ``overruns``, ``skipped``, ``jitter_us`` and ``latency_us`` {p50, p99, max},
``data_age_ms``, ``safety`` counts; plus the scenario, method, rate and the simulation's
tracking error; with ``--ros2``, the arm's and base's message counts instead: the true tracking
error is known only to the robot's side).

Exit status: 0 when the run completed; 130 when Ctrl-C stopped it (cleanly, at a tick
boundary: the summary is printed and the stats written); 2 for a usage error.

``--record DIR`` (with ``--sim``) records the run: a ROS 2 bag, MCAP storage
(``swell.runtime.recording``); ``swell replay DIR`` re-runs the controller on it. UR arms:
``swell.runtime.ur.build_ur`` from Python (no CLI flag yet).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import typer
from rich.markup import escape

from swell.cli import ros2_options as ro
from swell.cli.common import SCENARIO_HELP, check_seconds, console, fail, reports_errors

EXIT_INTERRUPTED = 130  # Ctrl-C (128 + SIGINT), as `swell run`


def _ms(summary: dict, scale: str = "us") -> str:
    if summary["p50"] is None:
        return "none"
    return f"p50 {summary['p50']:.1f}  p99 {summary['p99']:.1f}  max {summary['max']:.1f} {scale}"


def _print_summary(out, summary, result: dict) -> None:
    """The timing and safety part of a run's summary."""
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


def _write_stats(out, stats: Path | None, result: dict) -> None:
    if stats is not None:
        stats.parent.mkdir(parents=True, exist_ok=True)
        stats.write_text(json.dumps(result, indent=2) + "\n")
        out.print(f"wrote {stats}", markup=False)


def serve_sim(scenario_name: str, seconds: float, rate: float | None, method: str | None,
              stats: Path | None, record: Path | None = None, safety=None) -> int:  # fmt: skip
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
    runtime = rig.runtime(safety)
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
    _print_summary(out, summary, result)
    out.print(
        f"tracking: mean position error {result['sim']['mean_position_error_mm']:.3f} mm "
        f"(after the first {rig.scenario.skip:g} s)",
        markup=False,
    )
    _write_stats(out, stats, result)
    finish_recording(recorder, result, out)
    return EXIT_INTERRUPTED if summary.ended == "stopped: SIGINT" else 0


def serve_ros2(scenario_name: str, seconds: float, rate: float | None, method: str | None,
               stats: Path | None, config, timeout: float, safety=None) -> int:  # fmt: skip
    """Build the ROS 2 rig, warm up on the live base stream, run in real time, print and write
    the summary; the exit status."""
    from swell.runtime.clock import MonotonicClock
    from swell.runtime.ros2.rig import build_ros2
    from swell.runtime.ros2.transport import DdsNode
    from swell.sim.scenario import load_scenario

    out = console()
    clock = MonotonicClock()
    scenario = load_scenario(scenario_name)
    with DdsNode(config.domain, clock) as node:
        rig = build_ros2(scenario, node, config, clock, method=method, rate=rate,
                         seconds=seconds, timeout=timeout)  # fmt: skip
        hz = rig.scenario.rate
        out.print(
            f"{rig.scenario.name}: {rig.method.name} at {hz:g} Hz for {seconds:g} s over ROS 2 "
            f"(DDS domain {config.domain}; {config.joint_topic}, {config.base_topic} in; "
            f"{rig.arm.writer.topic.name.removeprefix('rt')} out); warming up on "
            f"{rig.warmup_steps} base samples; joint order {', '.join(rig.arm.joint_names)}",
            markup=False,
        )
        rig.warm_up(timeout)
        summary = rig.runtime(safety).run(seconds)
        result = summary.as_dict()
        result.update(
            scenario=rig.scenario.name,
            method=rig.method.name,
            rate_hz=hz,
            ros2={"arm": rig.arm.report(), "base": rig.base.report(), "domain": config.domain},
        )
    _print_summary(out, summary, result)
    out.print(f"ros2:     arm {result['ros2']['arm']}, base {result['ros2']['base']}",
              markup=False)  # fmt: skip
    _write_stats(out, stats, result)
    return EXIT_INTERRUPTED if summary.ended == "stopped: SIGINT" else 0


def register(app: typer.Typer) -> None:
    """Add ``serve`` to the ``swell`` app."""

    @app.command("serve")
    @reports_errors
    def serve(
        scenario: str = typer.Argument(..., help=SCENARIO_HELP),
        sim: bool = typer.Option(
            True, "--sim/--no-sim", help="against swell's simulator (the default)"
        ),
        seconds: float = typer.Option(10.0, "--seconds", help="run time (s)"),
        rate: float | None = typer.Option(
            None, "--rate", help="control rate (Hz); default: the scenario's"
        ),
        stats: Path | None = typer.Option(None, "--stats", help="write the stats JSON here"),
        method: str | None = typer.Option(
            None, "--method", help="the method to run; default: the first predictive one"
        ),
        # ---- ROS 2 (--ros2)
        ros2: bool = typer.Option(
            False, "--ros2", help="against a robot over ROS 2 (DDS) instead of the simulator"
        ),
        timeout: float = typer.Option(
            30.0,
            "--timeout",
            help="--ros2: s to wait for the robot's topics, and for each warm-up sample",
        ),
        domain: int | None = ro.domain_option(),
        base_topic: str = ro.base_topic_option(),
        imu_topic: str | None = ro.imu_topic_option(
            "--ros2: sensor_msgs/Imu at the base, fused with the poses by the estimator"
        ),
        joint_topic: str = ro.joint_topic_option(),
        command_topic: str | None = ro.command_topic_option(),
        world_frame: str = ro.world_frame_option(),
        base_frame: str = ro.base_frame_option(),
        qos: str = ro.qos_option(),
        command_qos: str = ro.command_qos_option(),
        record: Path | None = typer.Option(
            None, "--record", help="--sim: record the run into this new directory (ROS 2 bag, MCAP)"
        ),
        stale_ms: float | None = typer.Option(
            None,
            "--stale-ms",
            help="stop the arm when base or arm data is older than this (ms); default 100 ms for "
            "the base, 50 ms for the arm (at least 5 periods over ROS 2)",
        ),
    ) -> None:
        """Run a scenario's controller in real time through the runtime, against the
        simulator (--sim) or a robot over ROS 2 (--ros2): fixed rate, safety at the output
        stage, timing stats; --record DIR writes a ROS 2 bag that `swell replay DIR` re-runs."""
        check_seconds(seconds, "--seconds")
        if ros2 and record is not None:
            fail("--record works with --sim only so far")
        safety = None
        if stale_ms is not None:
            from swell.runtime.safety import SafetyConfig

            if not (math.isfinite(stale_ms) and stale_ms > 0):
                fail(f"--stale-ms must be a positive number of milliseconds, got {stale_ms!r}")

            safety = SafetyConfig(stale_ms / 1e3, stale_ms / 1e3)
        if ros2:
            check_seconds(timeout, "--timeout")
            config = ro.ros2_config(domain, base_topic, imu_topic, joint_topic, command_topic,
                                    world_frame, base_frame, qos, command_qos)  # fmt: skip
            code = serve_ros2(scenario, seconds, rate, method, stats, config, timeout, safety)
        elif not sim:
            fail("choose --sim (the simulator) or --ros2 (a robot over ROS 2)")
        else:
            code = serve_sim(scenario, seconds, rate, method, stats, record, safety)
        if code:
            raise typer.Exit(code)
