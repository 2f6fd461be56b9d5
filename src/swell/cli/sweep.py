"""``swell sweep SCENARIO --set KEY=V1,V2 ... --out DIR``: a parameter sweep, on Dask.

Writes ``sweep.csv``, ``sweep.md``, ``sweep.json`` and ``sweep_METRIC.png`` (see
``swell.sim.sweep``). Exit status: 0 when every variant ran, 1 when some failed or were rejected
by the scenario loader (they are listed, with their parameters and the error, and the files hold
the others), 2 for a usage error (bad ``--set``, unknown key or metric, unknown scenario).
"""

from __future__ import annotations

import time
from pathlib import Path

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn


def sweep_and_report(
    scenario: str,
    sets: list[str],
    out: Path,
    zip_mode: bool = False,
    workers: int | None = None,
    scheduler: str | None = None,
    duration: float | None = None,
    metric: str | None = None,
) -> int:
    """Build the variants, run them with a progress bar, write the files; the exit status."""
    from swell.sim.sweep import (
        DEFAULT_METRIC,
        DEFAULT_TORQUE_METRIC,
        SweepError,
        build_variants,
        check_metric,
        parse_set,
        run_sweep,
        scenario_data,
        torque_scenario,
        write_sweep,
    )

    console = Console(width=160)
    if not sets:
        raise SweepError("give at least one --set KEY=V1,V2,... (e.g. --set base.hs=1.0,2.0)")
    if duration is not None and not duration > 0:
        raise SweepError(f"--duration must be > 0 s, got {duration}")
    if workers is not None and workers < 1:
        raise SweepError(f"--workers must be >= 1, got {workers}")
    parameters = [parse_set(text) for text in sets]
    data, source = scenario_data(scenario)
    metric = metric or (DEFAULT_TORQUE_METRIC if torque_scenario(data) else DEFAULT_METRIC)
    check_metric(metric)
    mode = "zip" if zip_mode else "grid"
    variants = build_variants(data, parameters, mode, source)
    rejected = [v for v in variants if v.error]
    where = scheduler or ("in-process" if workers == 1 else f"{workers or 'auto'} local workers")
    console.print(
        f"[bold]{data.get('name', source)}[/]: {len(variants)} variant(s) "
        f"({mode} of {', '.join(p.key for p in parameters)}) on {where}"
    )
    for v in rejected:
        console.print(f"[red]rejected by the scenario loader:[/] {v.describe()}: {v.error}")
    start = time.perf_counter()
    with Progress(
        TextColumn("{task.description:<24}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=console,
        transient=False,
    ) as progress:
        task = progress.add_task("variants", total=len(variants))

        def report(done: int, total: int, result) -> None:
            progress.update(task, completed=done)
            if result.status == "failed":
                progress.console.print(f"[red]failed:[/] {result.describe()}: {result.error}")

        result = run_sweep(
            data,
            parameters,
            mode=mode,
            workers=workers,
            scheduler=scheduler,
            duration=duration,
            progress=report,
            variants=variants,
            source=source,
        )
    files = write_sweep(result, out, metric)
    elapsed = time.perf_counter() - start
    _print_table(console, result, metric)
    console.print(f"wrote {len(files)} files to {out}/ in {elapsed:.1f} s:")
    for key, path in files.items():
        console.print(f"  {key:<9} {path}")
    if result.failures:
        console.print(
            f"[red]{len(result.failures)} of {len(result.variants)} variant(s) failed[/] "
            "(listed in sweep.md and sweep.csv)"
        )
        return 1
    return 0


def _print_table(console: Console, result, metric: str) -> None:
    from rich.table import Table

    from swell.sim.sweep import _cell, metric_value

    keys = [p.key for p in result.parameters]
    table = Table(title=f"{result.scenario}: {metric}", title_justify="left")
    for key in keys:
        table.add_column(key)
    methods: list[str] = []
    for v in result.variants:
        methods += [m for m in v.methods if m not in methods]
    for m in methods:
        table.add_column(m, justify="right")
    for v in result.variants:
        cells = [str(v.params[k]) for k in keys]
        for m in methods:
            entry = v.methods.get(m)
            if v.status != "ok":
                cells.append(v.status.upper())
            elif entry is None:
                cells.append("-")
            else:
                value = _cell(metric_value(entry["metrics"], metric))
                cells.append(value + (" DIVERGED" if entry["metrics"].get("diverged") else ""))
        table.add_row(*cells)
    console.print(table)


def register(app: typer.Typer) -> None:
    """Add ``sweep`` to the ``swell`` app."""

    @app.command("sweep")
    def sweep(
        scenario: str = typer.Argument(
            ..., help="a shipped scenario name (see `swell scenarios`) or a .toml file"
        ),
        sets: list[str] = typer.Option(
            [],
            "--set",
            help="KEY=V1,V2,...: a dotted key of the scenario file (methods[2].horizon, "
            "methods[peec_L10].horizon, base.hs, sensor.latency, duration) and its values, "
            "written as TOML values; repeat for more parameters (grid of all combinations)",
        ),
        zip_mode: bool = typer.Option(
            False, "--zip", help="take the value lists side by side instead of their grid"
        ),
        workers: int | None = typer.Option(
            None, "--workers", help="local worker processes (default: one per core; 1: no Dask)"
        ),
        scheduler: str | None = typer.Option(
            None,
            "--scheduler",
            help="address of an existing Dask scheduler (tcp://host:8786), or 'sync' to run "
            "in this process",
        ),
        duration: float | None = typer.Option(
            None, "--duration", help="shorten every variant's controlled time (s)"
        ),
        metric: str | None = typer.Option(
            None,
            "--metric",
            help="metric to plot: position_error_mm.mean (default), sum_abs_torque_Nm.mean "
            "(default for torque-level scenarios), max_joint_speed_ratio, ...",
        ),
        out: Path = typer.Option(..., "--out", help="output folder"),
    ) -> None:
        """Sweep scenario parameters over local processes or a Dask cluster: table and plot."""
        from swell.robots.ik import UnreachableError
        from swell.sim.scenario import ScenarioError
        from swell.sim.sweep import SweepError

        try:
            code = sweep_and_report(
                scenario, sets, out, zip_mode, workers, scheduler, duration, metric
            )
        except (SweepError, ScenarioError, UnreachableError, FileNotFoundError) as exc:
            Console(stderr=True).print(f"[red]error:[/] {exc}")
            raise typer.Exit(2) from exc
        if code:
            raise typer.Exit(code)
