"""``swell simnode SCENARIO``: swell's simulator as a ROS 2 robot (``swell.runtime.ros2.simnode``):
it publishes the scenario's measured base pose and joint states (and an ideal IMU) and applies
the joint velocity or torque commands it receives, on the simulation's grid against the wall
clock, after the warm-up and the first command. The other end is ``swell serve SCENARIO
--ros2`` (or any controller on the same topics).

Prints the tracking error of the run (as ``swell serve --sim`` does) and, with ``--json FILE``,
writes the report (``SimNode.report``). Exit status 0; 2 for a usage error or a timeout
(nothing subscribed, no command).
"""

from __future__ import annotations

import json
from pathlib import Path

import typer

from swell.cli import ros2_options as ro
from swell.cli.common import SCENARIO_HELP, check_seconds, console, reports_errors


def run_simnode(scenario_name: str, seconds: float, rate: float | None, method: str | None,
                config, imu: bool, timeout: float, out_json: Path | None,
                lead: float = 0.4) -> dict:  # fmt: skip
    """Build the simulated rig, serve it over ROS 2 until its run ends; the report."""
    from swell.runtime.clock import MonotonicClock
    from swell.runtime.ros2.simnode import SimNode, check_servable
    from swell.runtime.ros2.transport import DdsNode
    from swell.runtime.sim import build_sim
    from swell.sim.scenario import load_scenario

    out = console()
    clock = MonotonicClock()
    scenario = load_scenario(scenario_name)
    check_servable(scenario)
    rig = build_sim(scenario, clock, method=method, rate=rate, seconds=seconds)
    with DdsNode(config.domain, clock) as node:
        sim = SimNode(rig, node, config, imu=imu, lead=lead)
        out.print(
            f"{rig.scenario.name}: simulating {rig.method.name}'s arm at {rig.scenario.rate:g} "
            f"Hz for {seconds:g} s on DDS domain {config.domain}; waiting for a controller on "
            f"{sim.commands.topic}",
            markup=False,
        )
        report = sim.run(discovery_timeout=timeout, command_timeout=timeout)
    error = report["mean_position_error_mm"]
    out.print(
        f"ticks {report['grid_ticks']}, held (no new command in time) {report['ticks_held']}, "
        f"commands applied {report['commands_applied']}, refused {report['commands_refused']}",
        markup=False,
    )
    shown = "none" if error is None else f"{error:.3f} mm"
    out.print(f"tracking: mean position error {shown} (after the first "
              f"{rig.scenario.skip:g} s)", markup=False)  # fmt: skip
    if out_json is not None:
        out_json.parent.mkdir(parents=True, exist_ok=True)
        out_json.write_text(json.dumps(report, indent=2) + "\n")
        out.print(f"wrote {out_json}", markup=False)
    return report


def register(app: typer.Typer) -> None:
    """Add ``simnode`` to the ``swell`` app."""

    @app.command("simnode")
    @reports_errors
    def simnode(
        scenario: str = typer.Argument(..., help=SCENARIO_HELP),
        seconds: float = typer.Option(10.0, "--seconds", help="controlled run time (s)"),
        rate: float | None = typer.Option(
            None, "--rate", help="simulation rate (Hz); default: the scenario's"
        ),
        method: str | None = typer.Option(
            None, "--method", help="whose arm (velocity or torque level); default: as serve"
        ),
        json_out: Path | None = typer.Option(None, "--json", help="write the report here"),
        timeout: float = typer.Option(
            30.0, "--timeout", help="s to wait for a controller to appear, and to answer"
        ),
        lead: float = typer.Option(
            0.4, "--lead", help="periods the simulator's ticks precede the controller's, (0, 1)"
        ),
        domain: int | None = ro.domain_option(),
        base_topic: str = ro.base_topic_option(),
        imu_topic: str | None = ro.imu_topic_option("also publish an ideal IMU here"),
        joint_topic: str = ro.joint_topic_option(),
        command_topic: str | None = ro.command_topic_option(),
        world_frame: str = ro.world_frame_option(),
        base_frame: str = ro.base_frame_option(),
        qos: str = ro.qos_option(),
        command_qos: str = ro.command_qos_option(),
    ) -> None:
        """Serve a scenario's simulated arm and base as a ROS 2 robot: publish the base pose
        and joint states, apply the commands received (the other end: swell serve --ros2)."""
        check_seconds(seconds, "--seconds")
        check_seconds(timeout, "--timeout")
        config = ro.ros2_config(domain, base_topic, imu_topic, joint_topic, command_topic,
                                world_frame, base_frame, qos, command_qos)  # fmt: skip
        run_simnode(scenario, seconds, rate, method, config, imu_topic is not None, timeout,
                    json_out, lead)  # fmt: skip
