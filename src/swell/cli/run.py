"""``swell run SCENARIO``, ``swell scenarios`` and ``swell demo``: run an experiment, print its
tables, write its files (``swell.report.write_run``: ``metrics.json``, ``timeseries.npz`` with
every method's time series keyed ``METHOD/signal``, ``report.md`` and the PNG figures).

Output folders: ``--out`` (default ``runs/NAME``) must be a new or empty folder, or an
earlier run's folder with ``--force``, which clears it just before the files are written; a file
is refused before anything runs. ``swell demo`` replaces its own ``runs/demo`` with a note.

Exit status of ``swell run``: 0 when every method ran (a diverged run ran: its metrics say so);
1 when a method failed part-way (its error is printed and recorded under ``failed`` in
metrics.json; the other methods' files are written); 130 on Ctrl-C: the methods that finished are
written, metrics.json says ``"interrupted": true`` with the method that was running and those
not run; 2 for a usage error (``swell.cli.common``)."""

from __future__ import annotations

import time
from pathlib import Path

import typer
from rich.markup import escape
from rich.text import Text

from swell.cli.common import (
    SCENARIO_HELP,
    check_output_folder,
    console,
    is_results_folder,
    prepare_output_folder,
    progress_bar,
    reports_errors,
    scenario_with_duration,
)

DEMO_SCENARIO = "demo"  # ch4_sensing shortened
DEMO_OUT = Path("runs/demo")  # the demo's own folder: a rerun replaces it
EXIT_FAILED = 1  # a method failed part-way; the others were written
EXIT_INTERRUPTED = 130  # Ctrl-C (128 + SIGINT), the shell's convention


FORCE_HELP = "clear an earlier run's results folder first (without it, one is refused)"


def run_and_report(
    scenario_name: str,
    out: Path | None,
    duration: float | None,
    force: bool = False,
    view: bool = False,
) -> int:
    """Load, run with a progress bar, print the tables, write the files (and with ``view`` the
    3-D view, ``swell.cli.view.show_run``); the exit status (``EXIT_FAILED`` if a method failed,
    ``EXIT_INTERRUPTED`` on Ctrl-C, else 0). The output
    folder (``out``, default ``runs/NAME``) is checked before anything runs: a file, or an earlier
    run's folder without ``force``, is refused (``swell.cli.common.check_output_folder``); with
    ``force`` it is cleared just before the files are written."""
    from swell.errors import RunInterrupted
    from swell.report import console_table, torque_console_table, write_run
    from swell.sim.scenario import load_scenario
    from swell.sim.study import run_scenario

    out_console = console()
    if view:  # the viewer's extra missing: say so before the run, not after
        from swell.report.view import require_rerun

        require_rerun()
    scenario = load_scenario(scenario_name)
    if duration is not None:
        scenario = scenario_with_duration(scenario, duration, out_console)
    out_dir = out or Path("runs") / scenario.name
    check_output_folder(out_dir, force)
    out_console.print(f"[bold]{escape(scenario.name)}[/]: {escape(scenario.description)}")
    start = time.perf_counter()
    with progress_bar(out_console, label_width=40) as progress:
        tasks: dict[str, int] = {}

        def report(label: str, done: int, total: int) -> None:
            if label not in tasks:
                tasks[label] = progress.add_task(escape(label), total=total)
            if done == total or done % 25 == 0:
                progress.update(tasks[label], completed=done)

        try:
            result = run_scenario(scenario, report)
        except RunInterrupted as stop:  # Ctrl-C: write and report what finished
            result = stop.result
        except KeyboardInterrupt:  # Ctrl-C while the base motion and task were being built
            return _interrupted("before any method ran: nothing written")
    out_console.print(console_table(result))
    torque = torque_console_table(result)
    if torque is not None:
        out_console.print(torque)
    for note in result.notes:
        out_console.print(f"- {note}", markup=False)
    try:
        files = write_run(result, prepare_output_folder(out_dir, force))
    except KeyboardInterrupt:
        return _interrupted(f"while writing the files to {out_dir}/: they may be incomplete")
    elapsed = time.perf_counter() - start
    out_console.print(f"wrote {len(files)} files to {out_dir}/ in {elapsed:.1f} s:", markup=False)
    for key, path in files.items():
        out_console.print(f"  {key:<18} {path}", markup=False)
    if view and result.methods:
        from swell.cli.view import show_run

        show_run(out_dir, out_console)
    for name, failure in result.failures.items():
        out_console.print(f"[red]FAILED[/] {escape(name)}: {escape(failure.describe())}")
    if result.interrupted:
        during = result.interrupted_during or "between methods"
        not_run = ", ".join(result.not_run) or "none"
        out_console.print(
            f"[red]INTERRUPTED[/] (Ctrl-C) during {escape(during)}: wrote the "
            f"{len(result.methods)} finished method(s); not run: {escape(not_run)}"
        )
        return EXIT_INTERRUPTED
    return EXIT_FAILED if result.failures else 0


def _exit(code: int) -> None:
    if code:
        raise typer.Exit(code)


def _interrupted(when: str) -> int:
    """Say that Ctrl-C came ``when`` (plain text); ``EXIT_INTERRUPTED``."""
    console().print(Text("INTERRUPTED", style="red") + Text(f" (Ctrl-C) {when}"))
    return EXIT_INTERRUPTED


def register(app: typer.Typer) -> None:
    """Add ``run``, ``scenarios`` and ``demo`` to the ``swell`` app."""

    @app.command("run")
    @reports_errors
    def run(
        scenario: str = typer.Argument(..., help=SCENARIO_HELP),
        out: Path | None = typer.Option(None, "--out", help="output folder (runs/NAME)"),
        duration: float | None = typer.Option(
            None, "--duration", help="controlled time (s): shorter (a quick look) or longer"
        ),
        force: bool = typer.Option(False, "--force", help=FORCE_HELP),
        view: bool = typer.Option(
            False, "--view", help="then write the 3-D view (view.rrd) and open it: swell view"
        ),
    ) -> None:
        """Run a scenario: progress bar, results table, metrics.json, time series, report, plots."""
        try:
            code = run_and_report(scenario, out, duration, force, view)
        except KeyboardInterrupt:  # while loading the scenario
            code = _interrupted("before the run started: nothing written")
        _exit(code)

    scenarios_app = typer.Typer(
        help="The shipped scenarios: list them, show one, copy one to edit.",
        invoke_without_command=True,
    )

    @scenarios_app.callback()
    @reports_errors
    def scenarios(ctx: typer.Context) -> None:
        """List the shipped scenarios (``show NAME`` prints one, ``copy NAME DEST`` copies it)."""
        if ctx.invoked_subcommand is not None:
            return
        from swell.sim.scenario import load_scenario, shipped_scenarios

        out_console = console()
        for name in shipped_scenarios():
            description = escape(load_scenario(name).description)
            out_console.print(f"[bold]{name:<22}[/] {description}")

    @scenarios_app.command("show")
    @reports_errors
    def show(name: str = typer.Argument(..., help="a shipped scenario")) -> None:
        """Print a shipped scenario's TOML file."""
        from swell.sim.scenario import shipped_scenario_text

        typer.echo(shipped_scenario_text(name), nl=False)

    @scenarios_app.command("copy")
    @reports_errors
    def copy(
        name: str = typer.Argument(..., help="a shipped scenario"),
        dest: Path = typer.Argument(
            ..., help="the .toml file to write (or a folder for NAME.toml)"
        ),
        force: bool = typer.Option(False, "--force", help="overwrite an existing file"),
    ) -> None:
        """Copy a shipped scenario's TOML file, to edit and run with `swell run DEST`."""
        from swell.errors import InvalidArgumentError
        from swell.sim.scenario import shipped_scenario_text

        text = shipped_scenario_text(name)
        target = dest / f"{name}.toml" if dest.is_dir() else dest
        if not target.parent.is_dir():
            raise InvalidArgumentError(
                f"DEST {str(target)!r}: the folder {str(target.parent)!r} does not exist", "dest"
            )
        if target.exists() and not force:
            raise InvalidArgumentError(
                f"DEST {str(target)!r} exists; give --force to overwrite it", "dest"
            )
        target.write_text(text)
        console().print(
            f"wrote {escape(str(target))}: edit it, then `swell run {escape(str(target))}`"
        )

    app.add_typer(scenarios_app, name="scenarios")

    @app.command("demo")
    @reports_errors
    def demo(
        out: Path = typer.Option(DEMO_OUT, "--out", help="output folder (runs/demo: replaced)"),
        force: bool = typer.Option(False, "--force", help=FORCE_HELP),
    ) -> None:
        """The main job: Sawyer on synthetic sea-state motion, its base sensed by an IMU and pose
        fixes through the base state estimator: tuned PID + feedforward vs PEEC (the shipped
        scenario `demo`, ch4_sensing shortened). A rerun replaces its own runs/demo, saying so;
        another --out follows `swell run`'s rule."""
        if out == DEMO_OUT and is_results_folder(out) and not force:
            console().print(f"note: replacing {out}/, the previous demo run", markup=False)
            force = True
        try:
            code = run_and_report(DEMO_SCENARIO, out, None, force)
        except KeyboardInterrupt:  # while loading the scenario
            code = _interrupted("before the run started: nothing written")
        _exit(code)
