"""``swell view RUN_DIR``: the 3-D view of a run (``swell.report.view``), a Rerun recording.

Without ``--save`` the recording goes to ``RUN_DIR/view.rrd`` and opens in the Rerun viewer when
there is a display; with ``--save FILE``, or without a display, it is only written, and the
command that opens it (``rerun FILE``) is printed. ``swell run ... --view`` does the same for the
folder it has just written.
"""

from __future__ import annotations

from pathlib import Path

import typer
from rich.console import Console
from rich.markup import escape

from swell.cli.common import console, reports_errors


def show_run(
    run_dir: Path,
    out: Console,
    save: Path | None = None,
    rate: float | None = None,
    trail: float | None = None,
    methods: list[str] | None = None,
    robot: str | None = None,
) -> Path:
    """Write the view of ``run_dir`` (to ``save``, default ``RUN_DIR/view.rrd``), open it when
    ``save`` is not given and there is a display, say what was done; the recording's path."""
    from swell.report.view import (
        DEFAULT_RATE,
        DEFAULT_TRAIL,
        VIEW_FILE,
        has_display,
        open_viewer,
        require_rerun,
        viewer_command,
        write_view,
    )
    from swell.report.view_run import load_run_motion

    require_rerun()  # before reading anything: say which extra to install
    the_robot = None
    if robot is not None:
        from swell.robots import load

        the_robot = load(robot)
    run = load_run_motion(run_dir, robot=the_robot, methods=methods)
    path = write_view(
        run,
        save if save is not None else Path(run_dir) / VIEW_FILE,
        rate=DEFAULT_RATE if rate is None else rate,
        trail=DEFAULT_TRAIL if trail is None else trail,
    )
    out.print(f"wrote the 3-D view of {escape(', '.join(run.methods))} to {escape(str(path))}")
    if save is None and has_display():
        open_viewer(path)
        out.print(f"opened it in the Rerun viewer ({escape(' '.join(viewer_command(path)))})")
    else:
        reason = "" if save is not None else "no display here; "
        out.print(f"{reason}open it with: rerun {escape(str(path))}")
    return path


def register(app: typer.Typer) -> None:
    """Add ``view`` to the ``swell`` app."""

    @app.command("view")
    @reports_errors
    def view(
        run_dir: Path = typer.Argument(..., help="the folder a `swell run` wrote"),
        save: Path | None = typer.Option(
            None, "--save", help="write the recording (.rrd) here and do not open a viewer"
        ),
        rate: float | None = typer.Option(
            None, "--rate", help="frames per second of run time (default 30)"
        ),
        trail: float | None = typer.Option(
            None, "--trail", help="seconds of end-effector trail (default 3)"
        ),
        method: list[str] | None = typer.Option(
            None, "--method", help="a method to show (repeat for more; default: all)"
        ),
        robot: str | None = typer.Option(
            None, "--robot", help="the built-in robot, for a folder without robot.json"
        ),
    ) -> None:
        """The arm on its moving base, the reference and the end-effector trail, for each
        method, scrubbable in time (a Rerun recording; needs swell's optional `view` extra)."""
        show_run(run_dir, console(), save, rate, trail, method or None, robot)
