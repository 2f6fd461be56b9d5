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

TORQUE_HEADER = (
    "method",
    "gamma",
    "mean sum |tau| (N m)",
    "impr. vs baseline",
    "impr. vs wln_tuned",
    "pos. error mean (mm)",
    "max |tau|/limit",
    "torque limit ticks",
    "joint limit ticks",
    "max |qd|/limit",
)


def torque_rows(result: ScenarioResult) -> list[list[str]]:
    """Table 5.2 rows for the torque-level methods of ``result`` (empty if there are none)."""
    rows = []
    tuned = result.methods.get("wln_tuned")
    tuned_mean = tuned.metrics["sum_abs_torque_Nm"]["mean"] if tuned is not None else None

    def pct(value: float | None) -> str:
        return "-" if value is None or not np.isfinite(value) else f"{100 * value:.1f}%"

    for name, method in result.methods.items():
        m = method.metrics
        if "sum_abs_torque_Nm" not in m:
            continue
        mean = m["sum_abs_torque_Nm"]["mean"]
        vs_tuned = None
        if tuned_mean and name != "wln_tuned":
            vs_tuned = 1.0 - mean / tuned_mean
        status = " DIVERGED" if m.get("diverged") else ""
        rows.append(
            [
                name + status,
                f"{method.settings.get('gamma', float('nan')):g}",
                f"{mean:.2f}",
                pct(result.improvement(name, "sum_abs_torque_Nm")),
                pct(vs_tuned),
                f"{m['position_error_mm']['mean']:.2f}",
                f"{m['max_torque_ratio']:.2f}",
                str(m["torque_limit_violations"]),
                str(m["joint_limit_violations"]),
                f"{m['max_joint_speed_ratio_actual']:.2f}",
            ]
        )
    return rows


def torque_markdown(result: ScenarioResult) -> str:
    """The Table 5.2 section of report.md ('' if the scenario has no torque-level method)."""
    rows = torque_rows(result)
    if not rows:
        return ""
    lines = [
        "## Joint torques (Table 5.2)",
        "",
        "| " + " | ".join(TORQUE_HEADER) + " |",
        "|" + "---|" * len(TORQUE_HEADER),
    ]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    lines += [
        "",
        f"Mean over time of the sum of absolute applied joint torques; improvements are reductions "
        f"of that mean against `{result.baseline}` and against the best-tuned WLN. max |tau|/limit "
        "is the largest torque the controller asked for over its effort limit (> 1: clipped, "
        "and counted in torque limit ticks); joint limit ticks count plant ticks on which a joint "
        "hit a position limit; max |qd|/limit is the largest simulated joint speed over its "
        "limit (torque control does not bound joint speed).",
    ]
    return "\n".join(lines) + "\n"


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
        arrays.update({f"{name}/{key}": value for key, value in log.torque_arrays().items()})
        if log.base_positions is not None:
            arrays[f"{name}/base_position"] = log.base_positions
            arrays[f"{name}/base_rotation"] = log.base_rotations
    series_path = out_dir / "timeseries.npz"
    np.savez_compressed(series_path, **arrays)
    files = {"metrics": metrics_path, "timeseries": series_path}
    files.update(write_report(result, out_dir))
    torque = torque_markdown(result)
    if torque:  # insert the torque table before the notes (or at the end)
        report = files["report"]
        text = report.read_text(encoding="utf-8")
        marker = "\n## Notes"
        cut = text.find(marker) if marker in text else text.find("\n## Figures")
        cut = cut if cut >= 0 else len(text)
        report.write_text(text[:cut] + "\n" + torque + text[cut:], encoding="utf-8")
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
    rows = torque_rows(result)
    if rows:
        from rich.table import Table

        table = Table(title="Joint torques (Table 5.2)", title_justify="left")
        for header in TORQUE_HEADER:
            table.add_column(header, justify="left" if header == "method" else "right")
        for row in rows:
            table.add_row(*row)
        console.print(table)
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
