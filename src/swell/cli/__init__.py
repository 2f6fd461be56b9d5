"""The ``swell`` command. Each command group lives in its own module and is registered here.

Every command only parses its arguments, calls the library and prints; errors follow one
policy (``swell.cli.common``): a ``SwellError`` is a one-line message and exit status 2,
anything else a traceback.
"""

from __future__ import annotations

from swell.cli.threads import set_thread_environment

set_thread_environment()  # before numpy, scipy and scikit-learn load BLAS (swell.cli.threads)

from contextlib import nullcontext  # noqa: E402

import typer  # noqa: E402
from threadpoolctl import threadpool_limits  # noqa: E402

from swell.cli import (  # noqa: E402
    forecast,
    motion,
    replay,
    robots,
    run,
    serve,
    simnode,
    sweep,
    view,
)
from swell.cli.common import error_message, fail  # noqa: E402
from swell.cli.threads import blas_thread_limit  # noqa: E402
from swell.errors import SwellError  # noqa: E402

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
    """Entry point of the ``swell`` console script: every command runs with BLAS on one thread
    unless the environment says otherwise (``swell.cli.threads``)."""
    try:
        limit = blas_thread_limit()
    except SwellError as exc:
        try:
            fail(error_message(exc))
        except typer.Exit as stop:
            raise SystemExit(stop.exit_code) from None
    with nullcontext() if limit is None else threadpool_limits(limits=limit):
        app()
