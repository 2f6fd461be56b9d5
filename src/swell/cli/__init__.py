"""The ``swell`` command. Each command group lives in its own module and is registered here."""

from __future__ import annotations

import typer

app = typer.Typer(
    name="swell",
    help="Control of robot arms on moving platforms: forecasting, predictive control, scenarios.",
    no_args_is_help=True,
    add_completion=False,
)


@app.callback()
def _root() -> None:
    """swell: control of robot arms on moving platforms."""


def _register() -> None:
    from swell.cli import robots as robots_cli

    robots_cli.register(app)
    for name in ("motion", "forecast", "run", "sweep"):
        try:
            module = __import__(f"swell.cli.{name}", fromlist=["register"])
        except ModuleNotFoundError as exc:  # command group not built yet
            if exc.name != f"swell.cli.{name}":
                raise
            continue
        module.register(app)


_register()


def main() -> None:
    """Entry point of the ``swell`` console script."""
    app()
