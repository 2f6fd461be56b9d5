"""Reports of base motion on its own (``swell motion``): a summary table and a time plot."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure
from rich.markup import escape
from rich.table import Table

from swell.report.plotting import dof_panels, left_out_note, plotted_dofs, save_figure

if TYPE_CHECKING:
    from swell.motion import BaseTrajectory


def motion_summary_table(trajectory: BaseTrajectory, title: str) -> Table:
    """Std (mm / deg) and dominant period per DOF, marking DOFs the source does not measure."""
    from swell.motion.summary import summarize

    table = Table(title=escape(title))
    for column in ("DOF", "std", "dominant period s", "wave-band (1-25 s) period s", "measured"):
        table.add_column(column)
    for name, row in summarize(trajectory).items():
        linear = name in ("x", "y", "z")
        std = row["std"] * (1000.0 if linear else 180.0 / np.pi)
        unit = "mm" if linear else "deg"
        period = row["dominant_period"]
        if not np.isfinite(period):
            period_text = "-"
        elif row["record_limited"]:
            period_text = f">= {period:.0f} (drift/trend)"
        else:
            period_text = f"{period:.3f}"
        table.add_row(
            name,
            f"{std:.3f} {unit}",
            period_text,
            "-" if not np.isfinite(row["wave_band_period"]) else f"{row['wave_band_period']:.3f}",
            "yes" if row["measured"] else "no",
        )
    return table


def plot_motion(trajectory: BaseTrajectory, path: Path) -> Path:
    """``motion_figure(trajectory)`` written to ``path`` as PNG."""
    return save_figure(motion_figure(trajectory), path)


def motion_figure(trajectory: BaseTrajectory) -> Figure:
    """Each measured DOF against time on its own axis scale (like Fig. 4.5, one panel per DOF:
    positions in mm on the left, roll/pitch/yaw in deg on the right).

    DOFs the source does not measure (``metadata["measured_dofs"]``: a tank's planar pose log has
    no z) and constant ones are left out, and the title says so (``plotted_dofs``).
    """
    values = np.column_stack([trajectory.position, trajectory.euler])
    kept, left_out = plotted_dofs(values, trajectory.metadata.get("measured_dofs"))
    rows = max(sum(j < 3 for j in kept), sum(j >= 3 for j in kept), 1)
    fig = Figure(figsize=(10, 1.6 * rows + 1.2))
    fig.subplots_adjust(left=0.08, right=0.98, top=1 - 0.7 / (1.6 * rows + 1.2), bottom=0.1)
    dof_panels(fig, trajectory.t, values, kept)
    title = str(trajectory.metadata.get("source", "base motion"))
    if left_out:
        title += "\n" + left_out_note(left_out)
    fig.suptitle(title, fontsize=9)
    return fig
