"""Figures of a torque-level run (Chapters 5-6), PNG.

- ``torque_over_time``: the sum of absolute applied joint torques against time, the quantity of
  Table 5.2 (Fig. 5.4);
- ``joint_torques_and_positions``: per joint, |tau| / effort limit and the joint position with
  its limits, one line per method (Figs. 5.5, 5.6 and 6.4).

Each returns None for a kinematic run (no torque series logged).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from swell.report.plotting import (
    legend_below,
    legend_height,
    mark_divergence,
    method_colors,
    overview_methods,
    run_time,
    save_figure,
)
from swell.report.tables import display_name
from swell.sim.result import MethodResult, ScenarioResult


def _torque_methods(result: ScenarioResult) -> list[MethodResult]:
    return [m for m in overview_methods(result) if m.log.n > 0 and m.log.tau_applied is not None]


def torque_over_time(result: ScenarioResult, path: Path) -> Path | None:
    """Sum of absolute applied joint torques (N m) against time, one line per method (Fig. 5.4).

    The mean of this curve is the figure of Table 5.2. Skipped (None) for kinematic runs.
    """
    methods = _torque_methods(result)
    if not methods:
        return None
    colors = method_colors(result)
    legend_in = legend_height(len(methods))
    height = 4.5 + legend_in
    fig = Figure(figsize=(9, height))
    fig.subplots_adjust(
        left=0.09, right=0.97, top=1 - 0.45 / height, bottom=(0.55 + legend_in) / height
    )
    ax = fig.subplots()
    for m in methods:
        total = np.abs(m.log.tau_applied[: m.log.n]).sum(axis=1)
        label = f"{display_name(m)} (mean {total.mean():.1f} N m)"
        ax.plot(run_time(m), total, color=colors[m.name], lw=1.0, label=label)
        mark_divergence(ax, m, total)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("sum of |joint torque| (N m)")
    ax.grid(True, alpha=0.3)  # the y axis spans the data: the methods differ by a few N m
    legend_below(fig, *ax.get_legend_handles_labels())
    fig.suptitle(f"{result.scenario}: joint torque (Table 5.2's quantity)")
    return save_figure(fig, path)


def joint_torques_and_positions(result: ScenarioResult, path: Path) -> Path | None:
    """Per joint: |tau| over its effort limit, and the joint position with its limits (dashed).

    Like Figs. 5.5-5.6 and 6.4: which joint a method loads, and which one drifts into a limit.
    Skipped (None) for kinematic runs.
    """
    methods = _torque_methods(result)
    if not methods:
        return None
    colors = method_colors(result)
    nv = methods[0].log.tau_applied.shape[1]
    legend_in = legend_height(len(methods), ncols=3)
    height = 1.7 * nv + 1.4 + legend_in
    fig = Figure(figsize=(11, height))
    fig.subplots_adjust(
        left=0.08,
        right=0.98,
        top=1 - 0.8 / height,
        bottom=(0.55 + legend_in) / height,
        hspace=0.15,
        wspace=0.18,
    )
    axes = fig.subplots(nv, 2, sharex=True, squeeze=False)
    for m in methods:
        t = run_time(m)
        n = m.log.n
        limit = np.where(np.isfinite(m.log.effort_limit), m.log.effort_limit, np.nan)
        ratio = np.abs(m.log.tau_command[:n]) / limit
        for j in range(nv):
            axes[j, 0].plot(t, ratio[:, j], color=colors[m.name], lw=0.8, label=display_name(m))
            axes[j, 1].plot(t, m.log.q[:n, j], color=colors[m.name], lw=0.8)
    first = methods[0].log
    for j in range(nv):
        axes[j, 0].axhline(1.0, color="0.3", ls="--", lw=0.8)
        axes[j, 0].set_ylabel(f"joint {j + 1}\n|tau|/limit")
        axes[j, 0].set_ylim(bottom=0.0)
        if first.lower is not None and first.upper is not None:
            for bound in (first.lower[j], first.upper[j]):
                if np.isfinite(bound):
                    axes[j, 1].axhline(bound, color="0.3", ls="--", lw=0.8)
        axes[j, 1].set_ylabel("q (rad)")
        for ax in axes[j]:
            ax.grid(True, alpha=0.3)
    axes[0, 0].set_title("demanded torque over its limit")
    axes[0, 1].set_title("joint position and its limits")
    axes[-1, 0].set_xlabel("time (s)")
    axes[-1, 1].set_xlabel("time (s)")
    legend_below(fig, *axes[0, 0].get_legend_handles_labels(), ncols=3)
    fig.suptitle(f"{result.scenario}: joint torques and positions against their limits")
    return save_figure(fig, path)
