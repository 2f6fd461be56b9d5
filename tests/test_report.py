"""The report layer on a small real run: tables, figures and report.md."""

from __future__ import annotations

import copy
import dataclasses

import matplotlib.image as mpimg
import numpy as np
import pinocchio as pin
import pytest
from rich.console import Console

from swell.control import PEEC, PID, Command, Diagnostics, JointResolver
from swell.motion import generate
from swell.report import console_table, markdown_tables, write_report, write_run
from swell.report.figures import arm_points, error_over_time, joint_speeds
from swell.report.markdown import report_markdown
from swell.report.tables import fmt_percent
from swell.report.torque import TORQUE_HEADER, torque_console_table, torque_markdown, torque_rows
from swell.sim import LoopConfig, run_closed_loop, run_metrics, straight_line
from swell.sim.result import MethodResult, ScenarioResult, Sweep

DT = 0.01
DOWN = np.diag([1.0, -1.0, -1.0])
CAP = np.full(7, 10 * 2 * np.pi / 60)  # 10 RPM
FIGURES = {"error_over_time", "joint_speeds", "base_motion", "arm_snapshots"}


class Runaway:
    """A controller that drives every joint at a constant speed: the run must diverge."""

    horizon = 0
    dt = DT

    def __init__(self, robot) -> None:
        self.velocity_limit = robot.velocity_limit
        self.effort_limit = robot.effort_limit
        self.diagnostics = Diagnostics()

    def reset(self) -> None:
        pass

    def step(self, arm, base, forecast, reference):
        return Command(joint_velocity=np.full(7, 0.5))


@pytest.fixture(scope="module")
def result(sawyer) -> ScenarioResult:
    """pid, peec_L5, peec_constrained (10 RPM cap) and a diverged run, 1 s each, with a sweep."""
    sea = generate("antarctic_auv", duration=5.0, rate=100, seed=3)
    line = straight_line([0.6, -0.1, 0.3], [0.6, 0.1, 0.3], DOWN, 0.5, 1.0)
    config = LoopConfig(dt=DT, duration=1.0, warmup=0.5)
    runs = {
        "pid": (PID(sawyer, JointResolver(sawyer, DT)), None, config),
        "peec_L5": (PEEC(sawyer, JointResolver(sawyer, DT), 5, 1.0, 1e-3), "perfect", config),
        "peec_constrained": (
            PEEC(sawyer, JointResolver(sawyer, DT, velocity_limit=CAP), 10, 1.0, 0.1),
            "perfect",
            config,
        ),
        "runaway": (
            Runaway(sawyer),
            None,
            LoopConfig(dt=DT, duration=1.0, warmup=0.5, divergence_threshold=0.05),
        ),
    }
    methods = {}
    for name, (controller, forecast, cfg) in runs.items():
        log = run_closed_loop(sawyer, controller, sea, line, cfg, forecast, name=name)
        if name == "peec_constrained":
            # the runner records the resolver's cap; set it here too so the figure test does
            # not depend on that
            log.velocity_limit = CAP.copy()
        methods[name] = MethodResult(name, log, run_metrics(log), {"horizon": log.horizon})
    methods["peec_L5"].label = "PEEC (L = 5)"
    sweep = Sweep(
        parameter="latency_ms",
        values=[0.0, 20.0, 50.0],
        series={
            "pid_feedforward_tuned": {"no noise": [1.0, 2.0, 4.0], "noise": [1.5, 2.5, 80.0]},
            "peec_L10": {"no noise": [0.4, 0.5, 0.7], "noise": [0.6, 0.8, float("nan")]},
        },
        diverged={"peec_L10": {"noise": [50.0]}},
    )
    return ScenarioResult(
        scenario="test_scenario",
        description="Sawyer on AUV motion tracking a line (a short test run).",
        robot=sawyer,
        dt=DT,
        methods=methods,
        notes=["first note about the run", "second note"],
        sweep=sweep,
        settings={"motion": {"preset": "antarctic_auv", "seed": 3}},
    )


@pytest.fixture(scope="module")
def written(result, tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    return out, write_report(result, out)


def _png(path):
    image = mpimg.imread(path)
    assert image.ndim == 3 and image.shape[2] in (3, 4)
    assert image.shape[0] >= 400 and image.shape[1] >= 600, image.shape
    assert float(np.std(image[..., :3])) > 0.01, "blank image"
    return image


def _row(markdown: str, table_title: str, method: str) -> str:
    """The row of ``method`` in the Markdown table that follows ``table_title``."""
    section = markdown.split(table_title, 1)[1].split("**", 2)[1]
    rows = [line for line in section.splitlines() if line.startswith(f"| {method} ")]
    assert rows, f"no row for {method} under {table_title}"
    return rows[0]


def test_write_report_writes_every_file(written):
    out, paths = written
    assert set(paths) == FIGURES | {"report", "sweep"}
    for name, path in paths.items():
        assert path.parent == out and path.exists() and path.stat().st_size > 0, name
        if name != "report":
            assert path.name == f"{name}.png"
            _png(path)


def test_report_md_links_figures_notes_and_reproduce_line(written, result):
    out, paths = written
    text = paths["report"].read_text()
    assert text.startswith("# test_scenario")
    assert result.description in text
    for name in FIGURES | {"sweep"}:
        assert f"]({name}.png)" in text  # relative link
        assert (out / f"{name}.png").exists()
    for note in result.notes:
        assert f"- {note}" in text
    assert f"swell run test_scenario --out {out.as_posix()}" in text
    assert markdown_tables(result) in text
    assert "motion.preset: antarctic_auv" in text


def test_markdown_tables_name_methods_and_show_improvement(result):
    md = markdown_tables(result)
    for name in result.methods:
        assert name in md
    improvement = result.improvement("peec_L5")
    assert improvement is not None and improvement > 0.3
    row = _row(md, "Norm of position error (mm)", "peec_L5")
    assert row.rstrip(" |").endswith(fmt_percent(improvement))
    mean = result.methods["peec_L5"].metrics["position_error_mm"]["mean"]
    assert f"| {mean:.2f} |" in row or f"| {mean:.3f} |" in row
    angle = result.improvement("peec_L5", "angle_error_deg")
    assert _row(md, "Angle error (deg)", "peec_L5").rstrip(" |").endswith(fmt_percent(angle))
    assert "baseline" in _row(md, "Norm of position error (mm)", "pid")


def test_diverged_method_is_marked_with_its_reason(result):
    reason = result.methods["runaway"].log.divergence
    assert result.methods["runaway"].log.diverged and reason
    md = markdown_tables(result)
    row = _row(md, "Norm of position error (mm)", "runaway")
    assert "DIVERGED" in row and "%" not in row  # no improvement claimed for a truncated run
    assert f"DIVERGED: {reason}" in _row(md, "Joint speed limits", "runaway")
    console = Console(record=True, width=100)
    console.print(console_table(result))
    text = console.export_text()
    assert "runaway DIVERGED" in text
    assert reason[:40] in text.replace("\n", " ")
    assert "DIVERGED" not in text.split("runaway")[0]  # healthy methods are not marked


def test_console_table_fits_80_columns_without_truncation(result):
    console = Console(record=True, width=80)
    console.print(console_table(result))
    text = console.export_text()
    assert "…" not in text
    assert max(len(line) for line in text.splitlines()) <= 80
    for name in result.methods:
        assert name in text
    improvement = result.improvement("peec_L5")
    assert fmt_percent(improvement) in text
    p99 = result.methods["pid"].metrics["step_time_us"]["p99"]
    assert f"{p99:.0f}" in text


def test_sweep_table_and_figure(written, result):
    _, paths = written
    _png(paths["sweep"])
    text = paths["report"].read_text()
    assert "latency (ms)" in text
    row = next(line for line in text.splitlines() if line.startswith("| 50 |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    # columns: pid_ff (no noise), pid_ff (noise), peec (no noise), peec (noise)
    assert cells[1:] == ["4.00", "80.00", "0.70", "DIVERGED"]
    # PEEC against the first sweep method at the same latency and condition
    reduction = text.split("Reduction of the mean position error", 1)[1]
    assert "| 20 | 75% | 68% |" in reduction
    assert "| 50 | 82% | n/a |" in reduction or "| 50 | 83% | n/a |" in reduction


def test_no_sweep_no_sweep_figure_and_single_method_with_nan_metrics(result, tmp_path):
    pid = copy.copy(result.methods["pid"])
    pid.metrics = copy.deepcopy(pid.metrics)
    pid.metrics["angle_error_deg"]["max"] = float("nan")
    pid.metrics["step_time_us"]["p99"] = None
    single = ScenarioResult("single", "", result.robot, DT, {"pid": pid})
    paths = write_report(single, tmp_path)
    assert set(paths) == FIGURES | {"report"}
    for name in FIGURES:
        _png(paths[name])
    md = markdown_tables(single)
    assert "n/a" in _row(md, "Angle error (deg)", "pid")
    assert "n/a" in _row(md, "Joint speed limits", "pid")
    Console(record=True, width=80).print(console_table(single))


def test_sweep_only_results_skip_the_time_series_figures(result, tmp_path):
    entries = {
        f"{name}@20ms": MethodResult(f"{name}@20ms", m.log, m.metrics)
        for name, m in result.methods.items()
    }
    swept = ScenarioResult(
        "sweep_only", "", result.robot, DT, entries, baseline="pid@20ms", sweep=result.sweep
    )
    assert error_over_time(swept, tmp_path / "e.png") is None
    assert joint_speeds(swept, tmp_path / "j.png") is None
    assert not (tmp_path / "e.png").exists()
    text = report_markdown(swept, {}, tmp_path)
    assert "peec_L5@20ms" in text and "![" not in text
    improvement = swept.improvement("peec_L5@20ms")
    assert fmt_percent(improvement) in text


def test_arm_points_are_in_the_world_frame(sawyer):
    q = sawyer.home
    T_world_base = pin.SE3(pin.rpy.rpyToMatrix(0.1, -0.2, 0.3), np.array([0.5, -0.2, 1.0]))
    joints, ee = arm_points(sawyer, sawyer.model.createData(), q, T_world_base)
    assert np.allclose(joints[0], T_world_base.translation)  # the base origin
    assert np.allclose(ee, (T_world_base * sawyer.fk(q)).translation, atol=1e-12)
    assert joints.shape == (sawyer.model.njoints, 3)


def test_joint_speed_panels_are_per_method_with_the_peak_over_its_own_limit(result, tmp_path):
    from swell.report.figures import speed_ratio_peak

    capped = result.methods["peec_constrained"]
    peak, joint = speed_ratio_peak(capped)
    ratio = np.abs(capped.log.dq_command[: capped.log.n]) / CAP  # its own 10 RPM cap
    assert peak == pytest.approx(ratio.max()) and joint == int(ratio.max(axis=0).argmax())
    robot_ratio = np.abs(capped.log.dq_command[: capped.log.n]) / result.robot.velocity_limit
    assert peak > robot_ratio.max()  # over the cap it ran with, not the robot's wider limit
    image = _png(joint_speeds(result, tmp_path / "j.png"))
    rows = np.ceil(len([m for m in result.methods if "@" not in m]) / 2)
    assert image.shape[0] >= 2.1 * rows * 120  # one panel per method, two per row


def test_figure_functions_leave_no_pyplot_figures(result, tmp_path):
    import matplotlib.pyplot as plt

    before = set(plt.get_fignums())
    assert error_over_time(result, tmp_path / "e.png") == tmp_path / "e.png"
    assert set(plt.get_fignums()) == before


# ---------------------------------------------------------------- Table 5.2 and the run's files
def _with_torque_metrics(result: ScenarioResult) -> ScenarioResult:
    """``result`` with made-up torque metrics on pid (the baseline) and peec_L5."""
    methods = {}
    for name, m in result.methods.items():
        m = copy.copy(m)
        m.metrics = copy.deepcopy(m.metrics)
        if name in ("pid", "peec_L5"):
            m.metrics.update(
                sum_abs_torque_Nm={"mean": 100.0 if name == "pid" else 80.0},
                max_torque_ratio=0.5,
                torque_limit_violations=0,
                joint_limit_violations=3,
                max_joint_speed_ratio_actual=0.25,
            )
            m.settings = {"gamma": 0.5}
        methods[name] = m
    return dataclasses.replace(result, methods=methods)


def test_torque_table_rows_and_its_place_in_report_md(result, tmp_path):
    torque = _with_torque_metrics(result)
    rows = torque_rows(torque)
    assert [r[0] for r in rows] == ["pid", "peec_L5"]
    assert rows[1][:5] == ["peec_L5", "0.5", "80.00", "20.0%", "-"]  # no wln_tuned here
    assert torque_rows(result) == [] and torque_markdown(result) == ""
    assert torque_console_table(result) is None
    text = report_markdown(torque, {}, tmp_path)
    section = torque_markdown(torque)
    assert section.startswith("## Joint torques (Table 5.2)\n")
    assert "| " + " | ".join(TORQUE_HEADER) + " |" in section
    # after the results, the diverged runs and the sweep; before the notes
    assert section.rstrip() in text
    order = [text.index(h) for h in ("## Results", "## Sweep", "## Joint torques", "## Notes")]
    assert order == sorted(order)
    assert "## Joint torques" not in report_markdown(result, {}, tmp_path)
    console = Console(record=True, width=200)
    console.print(torque_console_table(torque))
    assert "20.0%" in console.export_text()


def test_write_run_writes_metrics_timeseries_report_and_figures(result, tmp_path):
    import json

    files = write_run(result, tmp_path)
    assert list(files)[:4] == ["metrics", "timeseries", "robot", "report"]
    assert set(files) == {"metrics", "timeseries", "robot", "report"} | FIGURES | {"sweep"}
    robot = json.loads(files["robot"].read_text())
    assert robot["name"] == "sawyer" and robot["joint_names"] == result.robot.joint_names
    assert json.loads(files["metrics"].read_text()) == json.loads(
        json.dumps(result.metrics_document())
    )
    series = np.load(files["timeseries"])
    log = result.methods["peec_L5"].log
    for key, value in log.arrays().items():
        assert np.array_equal(series[f"peec_L5/{key}"], value), key
    assert series["runaway/t"].shape == (result.methods["runaway"].log.n,)  # trimmed


def test_run_log_arrays_are_trimmed_and_save_npz_writes_them(result, tmp_path):
    log = result.methods["runaway"].log
    arrays = log.arrays()
    for key in ("t", "q", "dq", "dq_command", "position_error", "angle_error", "ee_position"):
        assert len(arrays[key]) == log.n < len(log.t), key
    for key in (
        "step_time", "saturated", "fallback", "base_position", "base_rotation",
        "reference_position",
    ):  # fmt: skip
        assert len(arrays[key]) == log.n, key
    assert arrays["velocity_limit"].shape == (7,)
    assert "tau_applied" not in arrays  # a kinematic run
    saved = np.load(log.save_npz(tmp_path / "log.npz"))
    assert sorted(saved.files) == sorted(arrays)
    assert all(np.array_equal(saved[k], v) for k, v in arrays.items())


def test_percentages_near_a_full_improvement_keep_the_digits_that_tell_methods_apart():
    assert fmt_percent(0.634) == "63%"
    assert fmt_percent(0.983) == "98.3%"
    assert fmt_percent(0.99963) == "99.96%"
    assert fmt_percent(-0.95) == "-95.0%"
    assert fmt_percent(-6.9718) == "-697%"
    assert fmt_percent(None) == "n/a"


# ---------------------------------------------------------------- figure decisions
def _scaled(m: MethodResult, name: str, factor: float) -> MethodResult:
    """``m`` under another name with its position and angle errors times ``factor``."""
    log = copy.copy(m.log)
    log.position_error = m.log.position_error * factor
    log.angle_error = m.log.angle_error * factor
    log.name = name
    return MethodResult(name, log, m.metrics)


def test_error_over_time_picks_log_axes_when_methods_are_orders_apart(result):
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from swell.report.figures import error_over_time_figure

    pid = result.methods["pid"]
    apart = {"pid": pid, "better": _scaled(pid, "better", 1e-3)}
    fig = error_over_time_figure(dataclasses.replace(result, methods=apart, sweep=None))
    position, angle = fig.axes
    assert position.get_yscale() == angle.get_yscale() == "log"
    assert position.get_ylabel() == "position error norm (mm), log"
    assert fig.legends and not position.get_legend()  # one legend, outside the axes
    renderer = FigureCanvasAgg(fig).get_renderer()
    legend_top = fig.legends[0].get_window_extent(renderer).y1
    assert legend_top < angle.get_tightbbox(renderer).y0  # under the axes and their labels
    close = {"pid": pid, "similar": _scaled(pid, "similar", 0.5)}
    fig = error_over_time_figure(dataclasses.replace(result, methods=close, sweep=None))
    assert [ax.get_yscale() for ax in fig.axes] == ["linear", "linear"]
    assert fig.axes[0].get_ylim()[0] == 0.0


def test_the_console_table_prints_bracketed_names_literally(result):
    """Scenario and method names are the user's: rich must not read ``[bold]`` in them."""
    import copy
    from io import StringIO

    from rich.console import Console

    from swell.report.tables import console_table

    result = copy.deepcopy(result)
    result.scenario = "x[bold]y"
    result.methods = {f"m[{k}]": m for k, m in result.methods.items()}
    for key, method in result.methods.items():
        method.name = key
    out = StringIO()
    Console(file=out, width=200).print(console_table(result))
    text = out.getvalue()
    assert "x[bold]y" in text
    assert all(name in text for name in result.methods)
