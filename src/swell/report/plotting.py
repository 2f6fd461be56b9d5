"""What every swell figure shares: colours, line styles, saving, and a few per-run helpers.

Figures are built as ``matplotlib.figure.Figure`` objects, not through ``pyplot``: no GUI
backend is touched and nothing stays registered after the file is written.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from swell.report.tables import is_diverged
from swell.sim.result import MethodResult, ScenarioResult

DPI = 120
COLORS = (
    "#1f77b4",
    "#ff7f0e",
    "#2ca02c",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#17becf",
    "#bcbd22",
    "#7f7f7f",
    "#d62728",
)
STYLES = ("-", "--", ":", "-.")


def save_figure(fig: Figure, path: Path) -> Path:
    """Write ``fig`` as a PNG at ``path`` (parent folders created), free it, return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI, pil_kwargs={"compress_level": 3})
    fig.clear()
    return path


def method_colors(result: ScenarioResult) -> dict[str, str]:
    """A stable colour per method (the order of ``result.methods``), shared by every figure."""
    return {name: COLORS[i % len(COLORS)] for i, name in enumerate(result.methods)}


def overview_methods(result: ScenarioResult) -> list[MethodResult]:
    """Methods drawn in the time-series figures: those whose name has no ``@`` (sweep entry)."""
    return [m for name, m in result.methods.items() if "@" not in name]


def run_time(m: MethodResult) -> np.ndarray:
    """The times (s) of the ticks that ran."""
    return m.log.t[: m.log.n]


def mark_divergence(ax, m: MethodResult, y: np.ndarray) -> None:
    """A red X at the last logged tick of a diverged run, annotated ``diverged``."""
    if not is_diverged(m) or m.log.n == 0:
        return
    t_end = float(m.log.t[m.log.n - 1])
    y_end = float(y[-1]) if np.isfinite(y[-1]) else float(np.nanmax(y, initial=0.0))
    ax.plot([t_end], [y_end], "x", color="red", markersize=9, markeredgewidth=2)
    ax.annotate("diverged", (t_end, y_end), xytext=(4, 4), textcoords="offset points", color="red")
