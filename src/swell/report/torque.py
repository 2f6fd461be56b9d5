"""Table 5.2 of the thesis: the joint torques of a scenario's torque-level methods.

One row per torque-level method (kinematic methods have no torque metrics and no row): the null-
space damping gamma, the mean over time of the sum of absolute applied joint torques, its
reduction against the scenario's baseline and against the best-tuned WLN (``wln_tuned``), the
mean position error, the largest demanded torque over its limit, torque- and joint-limit ticks,
and the largest simulated joint speed over its limit. ``torque_rows`` gives the cells,
``torque_markdown`` the section of ``report.md``, ``torque_console_table`` the terminal table.
"""

from __future__ import annotations

import numpy as np
from rich.markup import escape
from rich.table import Table

from swell.report.tables import status_tag
from swell.sim.result import ScenarioResult

TORQUE_TITLE = "Joint torques (Table 5.2)"
TORQUE_HEADER = (
    "method",
    "gamma",
    "mean sum |tau| (N m)",
    "impr. vs baseline",
    "impr. vs wln_tuned",
    "pos. error mean (mm)",
    "max |tau|/limit",
    "torque limit ticks",
    "joint limit ticks",
    "max |qd|/limit",
)
TUNED = "wln_tuned"  # the best-tuned WLN, the second reference of the improvements


def _percent(value: float | None) -> str:
    return "-" if value is None or not np.isfinite(value) else f"{100 * value:.1f}%"


def torque_rows(result: ScenarioResult) -> list[list[str]]:
    """Table 5.2 rows for the torque-level methods of ``result`` (empty if there are none)."""
    rows = []
    tuned = result.methods.get(TUNED)
    tuned_mean = tuned.metrics["sum_abs_torque_Nm"]["mean"] if tuned is not None else None
    for name, method in result.methods.items():
        m = method.metrics
        if "sum_abs_torque_Nm" not in m:
            continue
        mean = m["sum_abs_torque_Nm"]["mean"]
        vs_tuned = None
        if tuned_mean and name != TUNED:
            vs_tuned = 1.0 - mean / tuned_mean
        tag = status_tag(method)
        status = f" {tag}" if tag else ""
        rows.append(
            [
                name + status,
                f"{method.settings.get('gamma', float('nan')):g}",
                f"{mean:.2f}",
                _percent(result.improvement(name, "sum_abs_torque_Nm")),
                _percent(vs_tuned),
                f"{m['position_error_mm']['mean']:.2f}",
                f"{m['max_torque_ratio']:.2f}",
                str(m["torque_limit_violations"]),
                str(m["joint_limit_violations"]),
                f"{m['max_joint_speed_ratio_actual']:.2f}",
            ]
        )
    return rows


def torque_markdown(result: ScenarioResult) -> str:
    """The Table 5.2 section of ``report.md`` ('' if the scenario has no torque-level method)."""
    rows = torque_rows(result)
    if not rows:
        return ""
    lines = [
        f"## {TORQUE_TITLE}",
        "",
        "| " + " | ".join(TORQUE_HEADER) + " |",
        "|" + "---|" * len(TORQUE_HEADER),
    ]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    lines += [
        "",
        f"Mean over time of the sum of absolute applied joint torques; improvements are reductions "
        f"of that mean against `{result.baseline}` and against the best-tuned WLN. max |tau|/limit "
        "is the largest torque the controller asked for over its effort limit (> 1: clipped, "
        "and counted in torque limit ticks); joint limit ticks count plant ticks on which a joint "
        "hit a position limit; max |qd|/limit is the largest simulated joint speed over its "
        "limit (torque control does not bound joint speed).",
    ]
    return "\n".join(lines) + "\n"


def torque_console_table(result: ScenarioResult) -> Table | None:
    """Table 5.2 as a ``rich`` table for the terminal; None without torque-level methods."""
    rows = torque_rows(result)
    if not rows:
        return None
    table = Table(title=TORQUE_TITLE, title_justify="left")
    for header in TORQUE_HEADER:
        table.add_column(header, justify="left" if header == "method" else "right")
    for row in rows:
        table.add_row(*(escape(cell) for cell in row))
    return table
