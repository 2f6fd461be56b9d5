"""``swell sweep SCENARIO --set KEY=V1,V2 ... --out DIR``: a parameter sweep, on Dask.

Writes ``sweep.csv``, ``sweep.md``, ``sweep.json`` and ``sweep_METRIC.png`` (see
``swell.report.sweep``) to ``--out``: a new or empty folder, or an earlier sweep's with
``--force`` (cleared first); a file is refused before anything runs.

Exit status: 0 when every variant ran, 1 when some failed or were rejected by the scenario
loader (they are listed, with their parameters and the error, and the files hold the others), 2
for a usage error (bad ``--set``, unknown key or metric, unknown scenario, a ``--methods`` name
the scenario does not have, a ``--duration`` that shortens nothing, a ``--scheduler`` that does
not answer within ``--connect-timeout`` seconds, 5 by default).
"""

from __future__ import annotations

import time
from pathlib import Path

import typer
from rich.markup import escape

from swell.cli.common import (
    SCENARIO_HELP,
    check_output_folder,
    check_seconds,
    console,
    list_options_command,
    prepare_output_folder,
    progress_bar,
    reports_errors,
    split_list,
)

SET_HELP = (
    "KEY=V1,V2,...: a dotted key of the scenario file (methods[2].horizon, "
    "methods[peec_L10].horizon, base.hs, sensor.latency, duration) and its values, written as "
    "TOML values; repeat for more parameters (grid of all combinations)"
)
SCHEDULER_HELP = (
    "address of an existing Dask scheduler (tcp://host:8786), or 'sync' to run in this process"
)
CONNECT_TIMEOUT = 5.0  # s: a scheduler on a LAN answers in milliseconds
CONNECT_TIMEOUT_HELP = "seconds to wait for the --scheduler to answer before giving up (exit 2)"
METHODS_HELP = (
    "NAME NAME ... (or NAME,NAME): run only these methods of the scenario (in this order; the "
    "first is the baseline if the scenario's baseline is left out); e.g. wln_g05 ejtm. The names "
    "run up to the next option: give SCENARIO before --methods"
)
METRIC_HELP = (
    "metric to plot: position_error_mm.mean (default), sum_abs_torque_Nm.mean (default for "
    "torque-level scenarios), max_joint_speed_ratio, ..."
)


def check_scheduler(address: str, timeout: float = CONNECT_TIMEOUT) -> None:
    """The Dask scheduler at ``address`` must answer within ``timeout`` seconds: one
    connection and handshake with Dask's own comm layer, closed at once. ``SweepError`` (key
    ``--scheduler``) for a malformed address or a scheduler that does not answer, instead of a
    traceback after the client's own 20 s."""
    import asyncio

    from swell._extras import require

    require("distributed", extra="sweep", feature="swell sweep --scheduler")
    from distributed.comm import connect, parse_address, parse_host_port
    from distributed.comm.registry import get_backend

    from swell.errors import SweepError

    try:  # the checks connect() would make, made first so that they name the option
        scheme, location = parse_address(address)
        get_backend(scheme)
        if scheme in ("tcp", "tls"):
            parse_host_port(location)
    except ValueError as exc:
        message = f"--scheduler {address!r} is not a Dask scheduler address: {exc}"
        raise SweepError(message, "--scheduler") from exc

    async def probe() -> None:
        comm = await connect(address, timeout=timeout)
        await comm.close()

    try:
        asyncio.run(probe())
    except OSError as exc:  # refused, unknown host, or no answer within the timeout
        raise SweepError(
            f"--scheduler {address}: no Dask scheduler answered within {timeout:g} s ({exc}); "
            "check the address and that the scheduler runs, or raise --connect-timeout",
            "--scheduler",
        ) from exc


def _check_duration(duration: float, variants: list, out_console) -> None:
    """``--duration`` only shortens: refuse one longer than every variant (it would change
    nothing), and say which variants it leaves whole."""
    from swell.errors import SweepError

    lengths = {  # the variants the loader accepted (a rejected one may lack its duration)
        v.index: float(v.data["duration"]) for v in variants if v.data is not None and not v.error
    }
    whole = [i for i, length in lengths.items() if length <= duration]
    if lengths and len(whole) == len(lengths):
        raise SweepError(
            f"--duration {duration:g} s is not shorter than any variant's duration "
            f"({max(lengths.values()):g} s at most): --duration only shortens; sweep "
            f"--set duration=... to run longer",
            "--duration",
        )
    if whole:
        out_console.print(
            f"note: --duration {duration:g} s does not shorten {len(whole)} variant(s) whose "
            "duration is no longer than it: they run whole",
            markup=False,
        )


def sweep_and_report(
    scenario: str,
    sets: list[str],
    out: Path,
    zip_mode: bool = False,
    workers: int | None = None,
    scheduler: str | None = None,
    duration: float | None = None,
    metric: str | None = None,
    methods: str | None = None,
    connect_timeout: float = CONNECT_TIMEOUT,
    force: bool = False,
) -> int:
    """Build the variants, run them with a progress bar, write the files; the exit status.
    ``out`` is checked before anything runs (a file, or an earlier sweep's folder without
    ``force``, is refused) and, with ``force``, cleared just before the files are written."""
    from swell.errors import RunInterrupted, SweepError
    from swell.report.sweep import check_metric, scenario_metric, sweep_console_table, write_sweep
    from swell.sim.sweep import (
        SYNC,
        build_variants,
        parse_set,
        run_sweep,
        scenario_data,
        select_methods,
    )

    out_console = console()
    if not sets:
        raise SweepError("give at least one --set KEY=V1,V2,... (e.g. --set base.hs=1.0,2.0)")
    if duration is not None:
        check_seconds(duration, "--duration")
    check_seconds(connect_timeout, "--connect-timeout")
    if workers is not None and workers < 1:
        raise SweepError(f"--workers must be >= 1, got {workers}")
    parameters = [parse_set(text) for text in sets]
    data, source = scenario_data(scenario)
    names = None if methods is None else split_list(methods)
    selection = None if names is None else select_methods(data, names, source)
    metric = metric or scenario_metric(data if selection is None else selection.data)
    check_metric(metric)
    mode = "zip" if zip_mode else "grid"
    variants = build_variants(data, parameters, mode, source, names)
    rejected = [v for v in variants if v.error]
    if duration is not None:
        _check_duration(duration, variants, out_console)
    if scheduler and scheduler != SYNC:
        check_scheduler(scheduler, connect_timeout)
    check_output_folder(out, force)  # the arguments first, then the folder, then the work
    where = scheduler or ("in-process" if workers == 1 else f"{workers or 'auto'} local workers")
    keys = ", ".join(p.key for p in parameters)
    out_console.print(
        f"[bold]{escape(str(data.get('name', source)))}[/]: {len(variants)} variant(s) "
        f"({mode} of {escape(keys)}) on {escape(str(where))}"
    )
    if selection is not None:
        out_console.print(
            f"methods: {escape(', '.join(selection.methods))} (baseline "
            f"{escape(selection.baseline)})"
        )
        for note in selection.notes:
            out_console.print(f"  [yellow]--methods:[/] {escape(note)}")
    for v in rejected:
        out_console.print(
            f"[red]rejected by the scenario loader:[/] {escape(v.describe())}: {escape(v.error)}"
        )
    start = time.perf_counter()
    with progress_bar(out_console, label_width=24, counts=True) as progress:
        task = progress.add_task("variants", total=len(variants))

        def report(done: int, total: int, result) -> None:
            progress.update(task, completed=done)
            if result.status == "failed":
                what = f"{escape(result.describe())}: {escape(result.error)}"
                progress.console.print(f"[red]failed:[/] {what}")

        try:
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
                methods=names,
            )
        except RunInterrupted as stop:  # Ctrl-C: write the variants that finished
            result = stop.result
    files = write_sweep(result, prepare_output_folder(out, force), metric)
    elapsed = time.perf_counter() - start
    out_console.print(sweep_console_table(result, metric))
    out_console.print(f"wrote {len(files)} files to {out}/ in {elapsed:.1f} s:", markup=False)
    for key, path in files.items():
        out_console.print(f"  {key:<9} {path}", markup=False)
    if result.interrupted:
        done = sum(v.status == "ok" for v in result.variants)
        out_console.print(
            f"[red]INTERRUPTED[/] (Ctrl-C): wrote the {done} finished of {len(result.variants)} "
            "variant(s); the others are marked 'not run' (or 'interrupted') in the files"
        )
        return 130  # 128 + SIGINT, as ``swell run``
    if result.failures:
        out_console.print(
            f"[red]{len(result.failures)} of {len(result.variants)} variant(s) failed[/] "
            "(listed in sweep.md and sweep.csv)"
        )
        return 1
    return 0


def register(app: typer.Typer) -> None:
    """Add ``sweep`` to the ``swell`` app."""

    @app.command("sweep", cls=list_options_command("--methods"))
    @reports_errors
    def sweep(
        scenario: str = typer.Argument(..., help=SCENARIO_HELP),
        sets: list[str] = typer.Option([], "--set", help=SET_HELP),
        zip_mode: bool = typer.Option(
            False, "--zip", help="take the value lists side by side instead of their grid"
        ),
        workers: int | None = typer.Option(
            None, "--workers", help="local worker processes (default: one per core; 1: no Dask)"
        ),
        scheduler: str | None = typer.Option(None, "--scheduler", help=SCHEDULER_HELP),
        duration: float | None = typer.Option(
            None, "--duration", help="shorten every variant's controlled time (s)"
        ),
        metric: str | None = typer.Option(None, "--metric", help=METRIC_HELP),
        methods: str | None = typer.Option(None, "--methods", help=METHODS_HELP),
        out: Path = typer.Option(..., "--out", help="output folder"),
        connect_timeout: float = typer.Option(
            CONNECT_TIMEOUT, "--connect-timeout", help=CONNECT_TIMEOUT_HELP
        ),
        force: bool = typer.Option(
            False, "--force", help="clear an earlier sweep's --out folder first"
        ),
    ) -> None:
        """Sweep scenario parameters over local processes or a Dask cluster: table and plot."""
        code = sweep_and_report(
            scenario,
            sets,
            out,
            zip_mode,
            workers,
            scheduler,
            duration,
            metric,
            methods,
            connect_timeout,
            force,
        )
        if code:
            raise typer.Exit(code)
