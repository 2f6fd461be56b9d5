"""``swell replay DIR``: re-run the controller of a recording (``swell serve --record DIR``) on
its recorded inputs and compare its commands with the ones sent (``swell.runtime.replay``).

Prints the steps replayed, the commands compared and the largest differences; ``--json FILE``
writes them (``ReplayReport.as_dict``: ``max_command_difference``, ``ticks_compared``, ...).

Exit status: 0 when every compared command is reproduced within ``--tolerance`` (default 0:
bit for bit); 1 when one is not, or when no command could be compared; 2 for a usage error
(not a recording, a corrupt bag).
"""

from __future__ import annotations

import json
from pathlib import Path

import typer

from swell.cli.common import console, reports_errors

EXIT_DIFFERS = 1


def register(app: typer.Typer) -> None:
    """Add ``replay`` to the ``swell`` app."""

    @app.command("replay")
    @reports_errors
    def replay_cmd(
        directory: Path = typer.Argument(..., help="a recording: the DIR of swell serve --record"),
        json_out: Path | None = typer.Option(None, "--json", help="write the report here"),
        tolerance: float = typer.Option(
            0.0, "--tolerance", help="largest command difference accepted (0: bit for bit)"
        ),
    ) -> None:
        """Re-run a recording's controller on its recorded inputs; report how far its commands
        are from the recorded ones (max_command_difference: 0 when bit for bit)."""
        from swell.runtime.replay import replay

        out = console()
        report = replay(directory)
        data = report.as_dict()
        out.print(
            f"{report.method} at {report.rate_hz:g} Hz: replayed {report.steps_replayed} "
            f"controller steps; compared {report.ticks_compared} of {report.ticks_recorded} "
            "commands sent (the rest were the controlled stop's)",
            markup=False,
        )
        exact = " (bit for bit)" if report.max_command_difference == 0 else ""
        out.print(
            f"max command difference: {data['max_command_difference']}{exact}; controller "
            f"output: {data['max_controller_output_difference']}; commands differing: "
            f"{report.commands_differing}",
            markup=False,
        )
        if report.first_difference is not None:
            out.print(f"first difference: {report.first_difference}", markup=False)
        if json_out is not None:
            json_out.parent.mkdir(parents=True, exist_ok=True)
            json_out.write_text(json.dumps(data, indent=2) + "\n")
            out.print(f"wrote {json_out}", markup=False)
        if report.ticks_compared == 0:
            out.print("nothing to compare: the controller computed no command", markup=False)
            raise typer.Exit(EXIT_DIFFERS)
        if not report.max_command_difference <= tolerance:
            raise typer.Exit(EXIT_DIFFERS)
