"""The decisions that make swell's figures readable at a glance, on data built to decide them:
log error axes where methods differ by orders of magnitude, and motion plots that leave out the
DOFs a source does not measure and give each DOF its own scale. (The figures of a real run:
``tests/test_report.py``.)"""

from __future__ import annotations

import matplotlib.image as mpimg
import numpy as np
import pytest


def _png(path):
    image = mpimg.imread(path)
    assert image.ndim == 3 and image.shape[0] >= 400 and image.shape[1] >= 600, image.shape
    assert float(np.std(image[..., :3])) > 0.01, "blank image"
    return image


def test_log_axes_where_methods_differ_by_orders_of_magnitude():
    from swell.report.plotting import LOG_RATIO, series_medians, wants_log_scale

    rng = np.random.default_rng(0)
    pid, peec = 20.0 + rng.random(500), 0.1 + 0.05 * rng.random(500)
    assert wants_log_scale([pid, peec])  # medians 200x apart
    assert not wants_log_scale([pid, 0.5 * pid])  # 2x apart: linear from 0
    assert not wants_log_scale([pid])  # one method: nothing to separate
    edge = np.full(10, 1.0)
    assert not wants_log_scale([edge, edge * LOG_RATIO])  # exactly the ratio: linear
    assert wants_log_scale([edge, edge * LOG_RATIO * 1.01])
    # zeros and NaN (a diverged run's tail) do not decide it
    spiky = np.concatenate([np.zeros(400), np.full(100, np.nan), np.full(10, 5.0)])
    assert series_medians([spiky]) == [5.0]
    assert not wants_log_scale([spiky, np.full(10, 1.0)])


def test_set_error_scale_sets_the_axis_it_decides():
    from matplotlib.figure import Figure

    from swell.report.plotting import set_error_scale

    ax = Figure().subplots()
    assert set_error_scale(ax, [np.full(5, 30.0), np.full(5, 0.05)])
    assert ax.get_yscale() == "log" and ax.get_ylim()[0] == pytest.approx(0.005)
    ax = Figure().subplots()
    ax.plot([0, 1], [1.0, 3.0])
    assert not set_error_scale(ax, [np.full(5, 3.0), np.full(5, 1.0)])
    assert ax.get_yscale() == "linear" and ax.get_ylim()[0] == 0.0


def _tank_like(n: int = 400) -> np.ndarray:
    """A planar pose log: x, y ~3.4 m from the origin, z unmeasured (0), roll/pitch/yaw move."""
    t = np.linspace(0.0, 40.0, n)
    values = np.zeros((n, 6))
    values[:, 0] = 3.40 + 0.03 * np.sin(0.3 * t)
    values[:, 1] = 3.45 + 0.02 * np.cos(0.2 * t)
    values[:, 3:] = np.radians([4.0, 8.0, -160.0]) + 0.01 * np.sin(t)[:, None]
    return values


def test_unmeasured_and_constant_dofs_are_left_out_of_motion_plots():
    from swell.report.plotting import left_out_note, plotted_dofs

    values = _tank_like()
    kept, left_out = plotted_dofs(values, ["x", "y", "roll", "pitch", "yaw"])
    assert kept == [0, 1, 3, 4, 5] and left_out == {"z": "not measured"}
    assert left_out_note(left_out) == "not drawn: z (not measured)"
    kept, left_out = plotted_dofs(values)  # no metadata: z is constant, so still left out
    assert kept == [0, 1, 3, 4, 5] and left_out == {"z": "constant"}
    values[:, 2] = 0.01 * np.arange(len(values))
    assert plotted_dofs(values) == ([0, 1, 2, 3, 4, 5], {})
    assert left_out_note({}) == ""


def test_each_dof_gets_its_own_axis_scale():
    from matplotlib.figure import Figure

    from swell.report.plotting import dof_panels

    values = _tank_like()
    t = np.arange(len(values)) * 0.1
    axes = dof_panels(Figure(), t, values, [0, 1, 3, 4, 5])
    assert [ax.get_ylabel() for ax in axes] == [
        "x (mm)", "y (mm)", "roll (deg)", "pitch (deg)", "yaw (deg)"
    ]  # fmt: skip
    for ax, j in zip(axes, [0, 1, 3, 4, 5], strict=True):
        scale = 1000.0 if j < 3 else np.degrees(1.0)
        low, high = ax.get_ylim()
        data = scale * values[:, j]
        assert low <= data.min() and data.max() <= high  # the data fill their own axis ...
        assert high - low < 2.0 * np.ptp(data)  # ... not squashed flat by an offset or a 0


def test_motion_figure_of_a_planar_log_leaves_out_z():
    from swell.motion import BaseTrajectory
    from swell.report.motion import motion_figure

    values = _tank_like()
    t = np.arange(len(values)) * 0.1
    measured = {"measured_dofs": ["x", "y", "roll", "pitch", "yaw"], "source": "tank"}
    traj = BaseTrajectory.from_poses(
        t, values[:, :3], values[:, 3:], orientation_format="rpy", metadata=measured
    )
    fig = motion_figure(traj)
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert labels == ["x (mm)", "y (mm)", "roll (deg)", "pitch (deg)", "yaw (deg)"]
    assert "not drawn: z (not measured)" in fig.texts[0].get_text()
    x_low, x_high = fig.axes[0].get_ylim()
    assert x_low > 3000.0  # x on its own scale, not from a z at 0


def test_plot_motion_of_a_planar_log_writes_a_png(tmp_path):
    from swell.motion import BaseTrajectory
    from swell.report.motion import plot_motion

    values = _tank_like()
    t = np.arange(len(values)) * 0.1
    measured = {"measured_dofs": ["x", "y", "roll", "pitch", "yaw"]}
    traj = BaseTrajectory.from_poses(
        t, values[:, :3], values[:, 3:], orientation_format="rpy", metadata=measured
    )
    assert plotted_dofs_of(traj) == [0, 1, 3, 4, 5]
    _png(plot_motion(traj, tmp_path / "tank.png"))


def plotted_dofs_of(traj) -> list[int]:
    from swell.report.plotting import plotted_dofs

    values = np.column_stack([traj.position, traj.euler])
    return plotted_dofs(values, traj.metadata.get("measured_dofs"))[0]
