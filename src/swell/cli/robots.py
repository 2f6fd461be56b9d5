"""``swell robots``: a table of the built-in robot models."""

from __future__ import annotations

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from swell.cli.common import reports_errors


def _fmt(values: np.ndarray, digits: int = 2) -> str:
    return " ".join("inf" if np.isinf(v) else f"{v:.{digits}f}" for v in values)


def robots_table() -> Table:
    """The built-in models: DOF, moving mass, reach, and joint limits."""
    from swell.robots import BUILTIN, load

    table = Table(title="swell built-in robots", show_lines=True)
    for column in ("name", "DOF", "mass kg", "reach m", "ee frame", "joint limits"):
        table.add_column(column)
    for name in BUILTIN:
        robot = load(name)
        dof = f"{robot.nv}" + (
            f" ({int(robot.virtual.sum())} virtual)" if robot.virtual.any() else ""
        )
        limits = "\n".join(
            [
                f"lower  rad   {_fmt(robot.lower)}",
                f"upper  rad   {_fmt(robot.upper)}",
                f"speed  rad/s {_fmt(robot.velocity_limit)}",
                f"effort N m   {_fmt(robot.effort_limit, 0)}",
            ]
        )
        table.add_row(
            name, dof, f"{robot.moving_mass:.2f}", f"{robot.reach:.2f}", robot.ee_frame, limits
        )
    return table


def register(app: typer.Typer) -> None:
    """Add the ``robots`` command to the ``swell`` app."""

    @app.command("robots")
    @reports_errors
    def robots() -> None:
        """Print the built-in robot models: DOF, moving mass, reach and joint limits."""
        Console(width=160).print(robots_table())
