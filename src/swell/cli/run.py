"""``swell run SCENARIO`` and ``swell demo``: run an experiment, print its table, write its files.

Output folder: ``metrics.json`` (schema in ``swell.sim.result``), ``timeseries.npz`` (every
method's time series, keys ``METHOD/signal``), ``report.md`` and the PNG figures.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import typer
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

if TYPE_CHECKING:
    from swell.sim.result import ScenarioResult

DEMO_SCENARIO = "ch4_unconstrained"


def write_outputs(result: ScenarioResult, out_dir: Path) -> dict[str, Path]:
    """metrics.json, timeseries.npz, report.md and the figures of ``result`` in ``out_dir``."""
    from swell.report import write_report

    out_dir.mkdir(parents=True, exist_ok=True)
    metrics_path = out_dir / "metrics.json"
    metrics_path.write_text(json.dumps(result.metrics_document(), indent=2) + "\n")
    arrays = {}
    for name, method in result.methods.items():
        log = method.log
        n = log.n
        arrays.update(
            {
                f"{name}/t": log.t[:n],
                f"{name}/q": log.q[:n],
                f"{name}/dq_command": log.dq_command[:n],
                f"{name}/velocity_limit": log.velocity_limit,
                f"{name}/position_error": log.position_error[:n],
                f"{name}/angle_error": log.angle_error[:n],
                f"{name}/ee_position": log.ee_position[:n],
                f"{name}/step_time": log.step_time[:n],
            }
        )
        if log.base_positions is not None:
            arrays[f"{name}/base_position"] = log.base_positions
            arrays[f"{name}/base_rotation"] = log.base_rotations
    series_path = out_dir / "timeseries.npz"
    np.savez_compressed(series_path, **arrays)
    files = {"metrics": metrics_path, "timeseries": series_path}
    files.update(write_report(result, out_dir))
    return files


def run_and_report(scenario_name: str, out: Path | None, duration: float | None) -> None:
    """Load, run with a progress bar, print the table, write the files."""
    from swell.report import console_table
    from swell.sim.scenario import load_scenario
    from swell.sim.study import run_scenario

    console = Console(width=160)
    scenario = load_scenario(scenario_name)
    if duration is not None:
        if duration <= 0:
            raise typer.BadParameter("--duration must be > 0 s")
        scenario = scenario.shortened(duration)
    out_dir = out or Path("runs") / scenario.name
    console.print(f"[bold]{scenario.name}[/]: {scenario.description}")
    start = time.perf_counter()
    with Progress(
        TextColumn("{task.description:<40}"),
        BarColumn(),
        TextColumn("{task.percentage:>5.1f}%"),
        TimeElapsedColumn(),
        console=console,
        transient=False,
    ) as progress:
        tasks: dict[str, int] = {}

        def report(label: str, done: int, total: int) -> None:
            if label not in tasks:
                tasks[label] = progress.add_task(label, total=total)
            if done == total or done % 25 == 0:
                progress.update(tasks[label], completed=done)

        result = run_scenario(scenario, report)
    console.print(console_table(result))
    for note in result.notes:
        console.print(f"- {note}")
    files = write_outputs(result, out_dir)
    elapsed = time.perf_counter() - start
    console.print(f"wrote {len(files)} files to {out_dir}/ in {elapsed:.1f} s:")
    for key, path in files.items():
        console.print(f"  {key:<18} {path}")


def register(app: typer.Typer) -> None:
    """Add ``run`` and ``demo`` to the ``swell`` app."""

    @app.command("run")
    def run(
        scenario: str = typer.Argument(
            ..., help="a shipped scenario name (see `swell scenarios`) or a .toml file"
        ),
        out: Path | None = typer.Option(None, "--out", help="output folder (runs/NAME)"),
        duration: float | None = typer.Option(
            None, "--duration", help="shorten the controlled time (s), e.g. for a quick look"
        ),
    ) -> None:
        """Run a scenario: progress bar, results table, metrics.json, time series, report, plots."""
        from swell.robots.ik import UnreachableError
        from swell.sim.scenario import ScenarioError

        try:
            run_and_report(scenario, out, duration)
        except (ScenarioError, UnreachableError, FileNotFoundError) as exc:
            Console(stderr=True).print(f"[red]error:[/] {exc}")
            raise typer.Exit(2) from exc

    @app.command("scenarios")
    def scenarios() -> None:
        """List the shipped scenarios."""
        from swell.sim.scenario import load_scenario, shipped_scenarios

        console = Console(width=160)
        for name in shipped_scenarios():
            console.print(f"[bold]{name:<22}[/] {load_scenario(name).description}")

    @app.command("demo")
    def demo(
        out: Path = typer.Option(Path("runs/demo"), "--out", help="output folder"),
    ) -> None:
        """The main job: ch4_unconstrained (Sawyer on synthetic sea-state motion, PID vs PEEC)."""
        run_and_report(DEMO_SCENARIO, out, None)
