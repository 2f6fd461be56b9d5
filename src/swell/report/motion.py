"""Reports of base motion on its own (``swell motion``): a summary table and a time plot."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure
from rich.markup import escape
from rich.table import Table

from swell.report.plotting import save_figure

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
    """Position (mm) and orientation (deg) against time in two panels (like Fig. 4.5), as PNG."""
    t = trajectory.t
    fig = Figure(figsize=(9, 5.5))
    ax_p, ax_o = fig.subplots(2, 1, sharex=True)
    for j, name in enumerate(("x", "y", "z")):
        ax_p.plot(t, 1000.0 * trajectory.position[:, j], lw=0.9, label=name)
    for j, name in enumerate(("roll", "pitch", "yaw")):
        ax_o.plot(t, np.degrees(trajectory.euler[:, j]), lw=0.9, label=name)
    ax_p.set_ylabel("position (mm)")
    ax_o.set_ylabel("orientation (deg)")
    ax_o.set_xlabel("time (s)")
    for ax in (ax_p, ax_o):
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", ncol=3, fontsize=8)
    fig.suptitle(str(trajectory.metadata.get("source", "base motion")), fontsize=9)
    fig.tight_layout()
    return save_figure(fig, path)
