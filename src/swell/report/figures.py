"""Figures of a scenario run (PNG), after Figs. 4.5-4.9 of the thesis.

Each function draws one figure from a ``ScenarioResult`` into ``path`` and returns the path, or
None when the figure does not apply (no base motion logged, only sweep entries, ...):

- ``error_over_time``: position error norm (mm) and angle error (deg) against time (Figs. 4.6,
  4.8);
- ``joint_speeds``: commanded joint speed per joint with its limits (Fig. 4.9);
- ``base_motion``: base position (mm) and roll/pitch/yaw (deg) against time (Fig. 4.5);
- ``arm_snapshots``: 3-D stick figure of the arm in the world frame at four instants (Fig. 4.7);
- ``sweep``: mean position error against the swept parameter, diverged points marked;
- ``torque_over_time`` (torque-level runs): the sum of absolute joint torques against time, the
  quantity of Table 5.2 (Fig. 5.4);
- ``joint_torques_and_positions`` (torque-level runs): per joint, |tau| / effort limit and the
  joint position with its limits, one line per method (Figs. 5.5, 5.6 and 6.4).

The two torque-level figures are drawn by ``swell.report.torque_figures``, the shared colours
and saving by ``swell.report.plotting``; ``write_figures`` draws every figure that applies.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from swell.report.faults import faults_figure
from swell.report.plotting import (
    COLORS,
    STYLES,
    dof_panels,
    left_out_note,
    legend_below,
    legend_height,
    mark_divergence,
    method_colors,
    overview_methods,
    plotted_dofs,
    run_time,
    save_figure,
    set_error_scale,
    wants_log_scale,
)
from swell.report.tables import axis_label, display_name, is_diverged
from swell.report.torque_figures import joint_torques_and_positions, torque_over_time
from swell.robots import Robot
from swell.sim.result import MethodResult, ScenarioResult, Sweep
from swell.spatial import rotation_to_rpy


# ---------------------------------------------------------------- error over time
def error_over_time(result: ScenarioResult, path: Path) -> Path | None:
    """``error_over_time_figure`` written to ``path`` (None when it does not apply)."""
    fig = error_over_time_figure(result)
    return None if fig is None else save_figure(fig, path)


def error_over_time_figure(result: ScenarioResult) -> Figure | None:
    """Position error norm (mm) and angle error (deg) against time, one line per method.

    Like Figs. 4.6 and 4.8. Each panel's y axis is logarithmic when the methods differ by orders
    of magnitude (``wants_log_scale``: medians more than ``LOG_RATIO`` apart), so PID's tens of
    mm do not flatten PEEC's tenths onto zero; the legend sits under the axes, off the data.
    Sweep entries (names with ``@``) are left out; if every method is a sweep entry the figure
    is skipped (None). A diverged run ends with a red X.
    """
    methods = [m for m in overview_methods(result) if m.log.n > 0]
    if not methods:
        return None
    colors = method_colors(result)
    errors = {m.name: m.log.position_error_norm * 1000.0 for m in methods}
    angles = {m.name: np.degrees(m.log.angle_error[: m.log.n]) for m in methods}
    legend_in = legend_height(len(methods))
    height = 6.0 + legend_in
    fig = Figure(figsize=(9, height))
    fig.subplots_adjust(
        left=0.09, right=0.97, top=1 - 0.5 / height, bottom=(0.5 + legend_in) / height,
        hspace=0.08,
    )  # fmt: skip
    ax_p, ax_a = fig.subplots(2, 1, sharex=True)
    for m in methods:
        t = run_time(m)
        label = display_name(m) + (" (diverged)" if is_diverged(m) else "")
        ax_p.plot(t, errors[m.name], color=colors[m.name], lw=1.0, label=label)
        ax_a.plot(t, angles[m.name], color=colors[m.name], lw=1.0, label=label)
        mark_divergence(ax_p, m, errors[m.name])
        mark_divergence(ax_a, m, angles[m.name])
    for ax, series, what in (
        (ax_p, errors, "position error norm (mm)"),
        (ax_a, angles, "angle error (deg)"),
    ):
        log = set_error_scale(ax, list(series.values()))
        ax.set_ylabel(what + (", log" if log else ""))
        ax.grid(True, which="major", alpha=0.3)
    ax_a.set_xlabel("time (s)")
    handles, labels = ax_p.get_legend_handles_labels()
    legend_below(fig, handles, labels)
    fig.suptitle(f"{result.scenario}: end-effector tracking error")
    return fig


# ---------------------------------------------------------------- joint speeds
def speed_ratio_peak(m: MethodResult) -> tuple[float, int]:
    """The largest |commanded joint speed| / limit of a run, and the joint (index) where."""
    n = m.log.n
    limit = np.asarray(m.log.velocity_limit, dtype=float)
    ratio = np.abs(m.log.dq_command[:n]) / np.where(np.isfinite(limit), limit, np.nan)
    if n == 0 or not np.isfinite(ratio).any():
        return float("nan"), -1
    per_joint = np.nanmax(ratio, axis=0)
    j = int(np.nanargmax(per_joint))
    return float(per_joint[j]), j


def joint_speeds(result: ScenarioResult, path: Path) -> Path | None:
    """Commanded joint speeds as small multiples, one panel per method (like Fig. 4.9).

    Each panel draws every joint's commanded speed over its limit (the ``velocity_limit`` the
    method ran with, a scenario cap included), so the limits are the dashed lines at +-1 in
    every panel and the scale is shared: how close each method drives each joint to its limit,
    with the peak named in the panel's title. Joint colours are listed under the panels.
    """
    methods = [m for m in overview_methods(result) if m.log.n > 0]
    if not methods:
        return None
    robot = result.robot
    nv = methods[0].log.dq_command.shape[1]
    names = robot.joint_names if len(robot.joint_names) == nv else [f"q{j + 1}" for j in range(nv)]
    joint_colors = [COLORS[j % len(COLORS)] for j in range(nv)]
    ncols = 1 if len(methods) == 1 else 2
    nrows = int(np.ceil(len(methods) / ncols))
    legend_in = legend_height(nv + 1, ncols=min(nv + 1, 4))
    height = 2.1 * nrows + 1.3 + legend_in
    fig = Figure(figsize=(5.2 * ncols + 0.6, height))
    fig.subplots_adjust(
        left=0.08, right=0.98, top=1 - 0.95 / height, bottom=(0.45 + legend_in) / height,
        hspace=0.5, wspace=0.12,
    )  # fmt: skip
    axes = fig.subplots(nrows, ncols, sharex=True, sharey=True, squeeze=False).ravel()
    top = 1.05
    for ax, m in zip(axes, methods, strict=False):
        n = m.log.n
        limit = np.asarray(m.log.velocity_limit, dtype=float)
        ratio = m.log.dq_command[:n] / np.where(np.isfinite(limit), limit, np.nan)
        for j in range(nv):
            ax.plot(run_time(m), ratio[:, j], color=joint_colors[j], lw=0.8)
        peak, where = speed_ratio_peak(m)
        top = max(top, 1.05 * peak if np.isfinite(peak) else top)
        for sign in (1.0, -1.0):
            ax.axhline(sign, color="black", ls="--", lw=0.9)
        capped = not np.allclose(limit, robot.velocity_limit[:nv]) if len(limit) == nv else False
        peak_text = f"peak {peak:.0%} ({names[where]})" if where >= 0 else "no finite limit"
        title = f"{display_name(m)}\n{peak_text}" + (", capped limits" if capped else "")
        ax.set_title(title, fontsize="small")
        ax.grid(True, alpha=0.3)
    for ax in axes[len(methods) :]:
        ax.set_axis_off()
    axes[0].set_ylim(-top, top)
    for row in range(nrows):
        axes[row * ncols].set_ylabel("speed / limit")
    for ax in axes[: len(methods)][-ncols:]:
        ax.set_xlabel("time (s)")
        ax.xaxis.set_tick_params(labelbottom=True)
    handles = [Line2D([], [], color=joint_colors[j], label=names[j]) for j in range(nv)]
    handles.append(Line2D([], [], color="black", ls="--", label="±limit"))
    legend_below(fig, handles, [h.get_label() for h in handles], ncols=min(nv + 1, 4))
    fig.suptitle(f"{result.scenario}: commanded joint speed over its limit, per method")
    return save_figure(fig, path)


# ---------------------------------------------------------------- base motion
def _longest_base_log(result: ScenarioResult) -> MethodResult | None:
    candidates = [
        m for m in result.methods.values() if m.log.base_positions is not None and m.log.n > 0
    ]
    if not candidates:
        return None
    return max(candidates, key=lambda m: len(m.log.base_positions))


def base_motion(result: ScenarioResult, path: Path) -> Path | None:
    """Base position (mm) and orientation (roll/pitch/yaw, deg) against time, like Fig. 4.5:
    one panel per DOF on its own scale (``swell.report.plotting.dof_panels``); a constant DOF
    (a planar log's z) is left out and named in the title.

    Taken from the longest logged run (every method of a scenario sees the same base motion).
    """
    m = _longest_base_log(result)
    if m is None:
        return None
    pos = np.asarray(m.log.base_positions, dtype=float)
    n = len(pos)
    if m.log.base_rotations is not None:
        rpy = rotation_to_rpy(np.asarray(m.log.base_rotations[:n]), unwrap=True)
    else:
        rpy = np.zeros((n, 3))
    values = np.column_stack([pos, rpy])
    kept, left_out = plotted_dofs(values)
    rows = max(sum(j < 3 for j in kept), sum(j >= 3 for j in kept), 1)
    height = 1.6 * rows + 1.1
    fig = Figure(figsize=(10, height))
    fig.subplots_adjust(left=0.08, right=0.98, top=1 - 0.6 / height, bottom=0.5 / height)
    dof_panels(fig, m.log.t[:n], values, kept)
    title = f"{result.scenario}: base motion in the world frame"
    note = left_out_note(left_out)
    fig.suptitle(title + (f"\n{note}" if note else ""), fontsize="medium")
    return save_figure(fig, path)


# ---------------------------------------------------------------- arm snapshots
def _mean_error(m: MethodResult) -> float:
    value = (m.metrics.get("position_error_mm") or {}).get("mean")
    try:
        value = float(value)
    except (TypeError, ValueError):
        return np.inf
    return value if np.isfinite(value) else np.inf


def snapshot_methods(result: ScenarioResult) -> list[MethodResult]:
    """The baseline and the best other (non-diverged) method by mean position error."""
    usable = {
        n: m
        for n, m in result.methods.items()
        if m.log.n > 0 and m.log.base_positions is not None and m.log.base_rotations is not None
    }
    chosen: list[MethodResult] = []
    if result.baseline in usable:
        chosen.append(usable[result.baseline])
    others = [m for n, m in usable.items() if n != result.baseline and not is_diverged(m)]
    others = [m for m in others if np.isfinite(_mean_error(m))]
    if others:
        chosen.append(min(others, key=_mean_error))
    if not chosen and usable:
        chosen.append(next(iter(usable.values())))
    return chosen


def arm_points(
    robot: Robot, data: pin.Data, q: np.ndarray, T_world_base: pin.SE3
) -> tuple[np.ndarray, np.ndarray]:
    """World-frame joint origins (base first) and end-effector origin of the arm at joint
    positions ``q`` (a log's row: ``RunLog.q``)."""
    pin.forwardKinematics(robot.model, data, robot.configuration(q))
    pin.updateFramePlacements(robot.model, data)
    R, p = T_world_base.rotation, T_world_base.translation
    joints = np.array([data.oMi[j].translation for j in range(robot.model.njoints)])
    ee = data.oMf[robot.ee_frame_id].translation
    return joints @ R.T + p, R @ ee + p


def _set_equal_3d(ax, points: np.ndarray) -> None:
    lo, hi = np.nanmin(points, axis=0), np.nanmax(points, axis=0)
    centre, half = 0.5 * (lo + hi), 0.5 * max(float(np.max(hi - lo)), 1e-3) * 1.05
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1.0, 1.0, 1.0))


def arm_snapshots(result: ScenarioResult, path: Path, instants: int = 4) -> Path | None:
    """3-D stick figure of the arm in the world frame at ``instants`` times, like Fig. 4.7.

    For the baseline and the best other method: links between joint origins
    (T_world_base(t) * oMi), the end-effector origin, the base frame triad (x red, y green,
    z blue), the reference path (dashed) and the end-effector path. Equal axis scaling.
    """
    methods = snapshot_methods(result)
    if not methods:
        return None
    robot = result.robot
    data = robot.model.createData()
    colors = method_colors(result)
    cmap = _instant_colors(instants)
    fig = Figure(figsize=(6.0 * len(methods), 6.9))
    fig.subplots_adjust(left=0.02, right=0.96, top=0.88, bottom=0.13, wspace=0.1)
    reach = 0.0
    for col, m in enumerate(methods, start=1):
        ax = fig.add_subplot(1, len(methods), col, projection="3d")
        log = m.log
        n = min(log.n, len(log.base_positions), len(log.base_rotations))
        ticks = np.unique(np.linspace(0, n - 1, instants).round().astype(int))
        pts = []
        for i, k in enumerate(ticks):
            T = pin.SE3(np.asarray(log.base_rotations[k]), np.asarray(log.base_positions[k]))
            joints, ee = arm_points(robot, data, log.q[k], T)
            chain = np.vstack([joints, ee])
            reach = max(reach, float(np.max(np.linalg.norm(chain - joints[0], axis=1))))
            ax.plot(*chain.T, "-o", color=cmap[i], lw=2.0, ms=3.5, label=f"t = {log.t[k]:.1f} s")
            ax.plot(*ee, "s", color=cmap[i], ms=5)
            pts.append(chain)
        triad = 0.15 * max(reach, 0.2)
        for k in ticks:
            R, p = np.asarray(log.base_rotations[k]), np.asarray(log.base_positions[k])
            for axis, c in zip(range(3), ("red", "green", "blue"), strict=True):
                end = p + triad * R[:, axis]
                ax.plot(*np.stack([p, end]).T, color=c, lw=1.2)
        ee_path = log.ee_position[:n]
        ax.plot(*ee_path.T, color=colors[m.name], lw=1.0, label="end-effector path")
        pts.append(ee_path)
        if log.reference_positions is not None:
            ref = np.asarray(log.reference_positions[:n])
            ax.plot(*ref.T, "--", color="black", lw=1.0, label="reference")
            pts.append(ref)
        pts.append(np.asarray(log.base_positions[:n]))
        _set_equal_3d(ax, np.vstack(pts))
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
        err = _mean_error(m)
        subtitle = f"mean error {err:.2f} mm" if np.isfinite(err) else "mean error n/a"
        if is_diverged(m):
            subtitle += ", DIVERGED"
        ax.set_title(f"{display_name(m)}\n{subtitle}", fontsize="medium")
        fig.legend(  # under its panel, off the arm
            *ax.get_legend_handles_labels(),
            loc="lower center",
            bbox_to_anchor=((col - 0.5) / len(methods), 0.01),
            ncols=3,
            fontsize="x-small",
            frameon=False,
        )
    fig.suptitle(f"{result.scenario}: arm in the world frame (base triad: x red, y green, z blue)")
    return save_figure(fig, path)


def _instant_colors(count: int) -> list[tuple[float, ...]]:
    from matplotlib import colormaps

    cmap = colormaps["viridis"]
    return [cmap(x) for x in np.linspace(0.0, 0.85, max(count, 1))]


# ---------------------------------------------------------------- sweep
def _conditions(sweep: Sweep) -> list[str]:
    seen: list[str] = []
    for conds in sweep.series.values():
        for c in conds:
            if c not in seen:
                seen.append(c)
    return seen


def sweep(result: ScenarioResult, path: Path) -> Path | None:
    """Mean position error (mm) against the swept parameter, one line per method and condition.

    Colour = method, line style = condition (solid for the first, e.g. no noise; dashed for the
    second, e.g. noise). Diverged points get a red X at the top of the axes, annotated. The y axis
    is logarithmic if the finite values span more than 20x or the lines differ by orders of
    magnitude (``wants_log_scale``); the legend sits right of the axes.
    """
    sw = result.sweep
    if sw is None or not sw.values:
        return None
    x = np.asarray(sw.values, dtype=float)
    conditions = _conditions(sw)
    fig = Figure(figsize=(10.5, 5))
    fig.subplots_adjust(left=0.08, right=0.7, top=0.92, bottom=0.11)
    ax = fig.subplots()
    lines: list[np.ndarray] = []
    finite: list[float] = []
    for i, (method, conds) in enumerate(sw.series.items()):
        color = COLORS[i % len(COLORS)]
        for cond, values in conds.items():
            y = np.full(len(x), np.nan)
            vals = np.asarray(values, dtype=float)[: len(x)]
            y[: len(vals)] = vals
            style = STYLES[conditions.index(cond) % len(STYLES)]
            label = f"{method} ({cond})" if cond else method
            ax.plot(x, y, style, marker="o", ms=4, color=color, label=label)
            finite += [v for v in y if np.isfinite(v) and v > 0]
            lines.append(y)
    diverged = [
        (method, cond, v)
        for method, conds in sw.diverged.items()
        for cond, values in conds.items()
        for v in values
    ]
    transform = ax.get_xaxis_transform()  # x in data units, y in axes fraction
    stacked: dict[float, int] = {}
    right = float(np.nanmax(x)) if len(x) else 0.0
    left = float(np.nanmin(x)) if len(x) else 0.0
    for method, cond, v in diverged:
        level = stacked.get(float(v), 0)
        stacked[float(v)] = level + 1
        y_frac = 0.95 - 0.07 * level
        ax.plot([v], [y_frac], "x", color="red", ms=10, mew=2.5, transform=transform)
        label = f"diverged: {method} ({cond})" if cond else f"diverged: {method}"
        on_right = right > left and (float(v) - left) / (right - left) > 0.6
        ax.annotate(
            label,
            (v, y_frac),
            xycoords=transform,
            xytext=(-8 if on_right else 8, -3),
            textcoords="offset points",
            ha="right" if on_right else "left",
            color="red",
            fontsize="x-small",
        )
    ax.set_xticks(x)
    if finite and (max(finite) / min(finite) > 20.0 or wants_log_scale(lines)):
        ax.set_yscale("log")
    elif finite:
        ax.set_ylim(bottom=0.0, top=max(finite) * 1.25)
    ax.set_xlabel(axis_label(sw.parameter))
    ax.set_ylabel("mean position error (mm)")
    ax.grid(True, which="both", alpha=0.3)
    handles, labels = ax.get_legend_handles_labels()
    if diverged:
        handles.append(Line2D([], [], ls="", marker="x", color="red", mew=2.5))
        labels.append("diverged")
    ax.legend(  # right of the axes, off the data
        handles, labels, fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0)
    )
    fig.suptitle(f"{result.scenario}: mean position error against {axis_label(sw.parameter)}")
    return save_figure(fig, path)


FIGURES: dict[str, Callable[[ScenarioResult, Path], Path | None]] = {
    "error_over_time": error_over_time,
    "joint_speeds": joint_speeds,
    "base_motion": base_motion,
    "arm_snapshots": arm_snapshots,
    "sweep": sweep,
    "faults": faults_figure,
    "torque_over_time": torque_over_time,
    "joint_torques_and_positions": joint_torques_and_positions,
}


def write_figures(
    result: ScenarioResult, out_dir: Path, names: Sequence[str] = ()
) -> dict[str, Path]:
    """Draw every applicable figure (or only ``names``) into ``out_dir``; ``{name: path}``."""
    out: dict[str, Path] = {}
    for name, draw in FIGURES.items():
        if names and name not in names:
            continue
        path = draw(result, Path(out_dir) / f"{name}.png")
        if path is not None:
            out[name] = path
    return out
