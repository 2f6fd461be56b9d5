"""The ``swell`` command. Each command group lives in its own module and is registered here.

Every command only parses its arguments, calls the library and prints; errors follow one
policy (``swell.cli.common``): a ``SwellError`` is a one-line message and exit status 2,
anything else a traceback.
"""

from __future__ import annotations

import typer

from swell.cli import forecast, motion, replay, robots, run, serve, simnode, sweep, view

app = typer.Typer(
    name="swell",
    help="Control of robot arms on moving platforms: forecasting, predictive control, scenarios.",
    no_args_is_help=True,
    add_completion=False,
)


def _print_version(value: bool) -> None:
    if value:
        from swell import __version__

        typer.echo(f"swell {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(
        False, "--version", callback=_print_version, is_eager=True, help="print the version"
    ),
) -> None:
    """swell: control of robot arms on moving platforms."""


for _module in (robots, motion, forecast, run, sweep, serve, simnode, replay, view):
    _module.register(app)


def main() -> None:
    """Entry point of the ``swell`` console script."""
    app()
