"""What every swell figure shares: colours, line styles, saving, and a few per-run helpers.

Figures are built as ``matplotlib.figure.Figure`` objects, not through ``pyplot``: no GUI
backend is touched and nothing stays registered after the file is written.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from swell.motion.trajectory import DOF_NAMES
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


# ---------------------------------------------------------------- decisions shared by figures
LOG_RATIO = 10.0  # medians further apart than this: a log axis (orders of magnitude)
CONSTANT_SPAN = 1e-12  # a DOF whose values span less than this (m or rad) carries nothing


def series_medians(series: Sequence[np.ndarray]) -> list[float]:
    """The median of the positive finite values of each series (NaN for a series with none)."""
    out = []
    for values in series:
        v = np.asarray(values, dtype=float).ravel()
        v = v[np.isfinite(v) & (v > 0)]
        out.append(float(np.median(v)) if v.size else float("nan"))
    return out


def wants_log_scale(series: Sequence[np.ndarray], ratio: float = LOG_RATIO) -> bool:
    """True when the series (one per method, say) differ by orders of magnitude: the largest
    median of their positive values over the smallest exceeds ``ratio``. On a linear axis the
    largest would then flatten the others onto zero."""
    medians = [m for m in series_medians(series) if np.isfinite(m)]
    return len(medians) >= 2 and max(medians) / min(medians) > ratio


def set_error_scale(ax, series: Sequence[np.ndarray], ratio: float = LOG_RATIO) -> bool:
    """A log y axis when ``wants_log_scale``, its bottom a decade under the smallest median
    (isolated near-zero samples do not stretch it); else linear from 0. True if log."""
    if wants_log_scale(series, ratio):
        ax.set_yscale("log")
        low = min(m for m in series_medians(series) if np.isfinite(m))
        ax.set_ylim(bottom=low / 10.0)
        return True
    ax.set_ylim(bottom=0.0)
    return False


def legend_below(fig: Figure, handles, labels, ncols: int = 2, fontsize: str = "small") -> None:
    """The figure's legend in a row under its axes, out of the data (the caller leaves the room:
    ``legend_height``)."""
    fig.legend(handles, labels, loc="lower center", ncols=ncols, fontsize=fontsize, frameon=False)


def legend_height(entries: int, ncols: int = 2) -> float:
    """Inches a ``legend_below`` of ``entries`` entries in ``ncols`` columns takes."""
    return 0.22 * int(np.ceil(entries / ncols)) + 0.15


def plotted_dofs(
    values: np.ndarray, measured: Sequence[str] | None = None
) -> tuple[list[int], dict[str, str]]:
    """Which of the six base DOFs (x, y, z, roll, pitch, yaw; ``values`` (n, 6)) a motion plot
    draws: the measured ones (all when ``measured`` is None) whose values are not constant. A DOF
    the source does not measure is filled with zeros by its reader, and a constant one says
    nothing: drawing either at 0 would squash the others. ``(kept indices, {left-out name:
    "not measured" or "constant"})``."""
    values = np.asarray(values, dtype=float)
    kept: list[int] = []
    left_out: dict[str, str] = {}
    for j, name in enumerate(DOF_NAMES):
        column = values[:, j]
        finite = column[np.isfinite(column)]
        if measured is not None and name not in measured:
            left_out[name] = "not measured"
        elif finite.size == 0 or float(np.ptp(finite)) < CONSTANT_SPAN:
            left_out[name] = "constant"
        else:
            kept.append(j)
    return kept, left_out


def left_out_note(left_out: dict[str, str]) -> str:
    """``not drawn: z (not measured), yaw (constant)``, or an empty string."""
    if not left_out:
        return ""
    return "not drawn: " + ", ".join(f"{name} ({why})" for name, why in left_out.items())


def dof_panels(
    fig: Figure, t: np.ndarray, values: np.ndarray, kept: Sequence[int], color: str = COLORS[0]
) -> list:
    """One panel per kept DOF, each on its own y scale, positions (mm) in the left column and
    angles (deg) in the right, time shared; ``values`` (n, 6) in m and rad. The axes drawn."""
    rows = max(sum(j < 3 for j in kept), sum(j >= 3 for j in kept), 1)
    grid = fig.add_gridspec(rows, 2, hspace=0.12, wspace=0.22)
    axes, first = [], None
    for col, group in enumerate(([j for j in kept if j < 3], [j for j in kept if j >= 3])):
        for row, j in enumerate(group):
            ax = fig.add_subplot(grid[row, col], sharex=first)
            first = first or ax
            scale, unit = (1000.0, "mm") if j < 3 else (180.0 / np.pi, "deg")
            ax.plot(t, scale * values[:, j], color=color, lw=0.9)
            ax.set_ylabel(f"{DOF_NAMES[j]} ({unit})")
            ax.grid(True, alpha=0.3)
            ax.tick_params(labelbottom=row == len(group) - 1)
            if row == len(group) - 1:
                ax.set_xlabel("time (s)")
            axes.append(ax)
    return axes
