"""Every shipped scenario runs (shortened) and keeps the thesis's ordering; bad files are named."""

from __future__ import annotations

import json
import tomllib
from importlib import resources

import jsonschema
import pytest
from typer.testing import CliRunner

from swell.cli import app
from swell.sim.result import METRICS_SCHEMA
from swell.sim.scenario import ScenarioError, load_scenario, parse_scenario, shipped_scenarios
from swell.sim.study import run_scenario

SHIPPED = [
    "ch4_unconstrained",
    "ch4_constrained",
    "ch4_relative_motion",
    "ch4_moving_base",
    "ch4_latency",
]


def _mean(result, name):
    return result.methods[name].metrics["position_error_mm"]["mean"]


def test_the_thesis_scenarios_are_shipped():
    assert set(SHIPPED) <= set(shipped_scenarios())


@pytest.mark.slow
@pytest.mark.parametrize("name", ["ch4_unconstrained", "ch4_relative_motion", "ch4_moving_base"])
def test_peec_below_pid_on_a_short_run(name):
    scenario = load_scenario(name).shortened(4.0, tuning_duration=1.0)
    result = run_scenario(scenario)
    peec = [m for m in result.methods if m.startswith("peec")]
    assert peec and "pid" in result.methods and "pid_tuned" in result.methods
    for method in peec:
        assert _mean(result, method) < 0.5 * _mean(result, "pid"), method
        assert not result.methods[method].metrics["diverged"]
    jsonschema.validate(result.metrics_document(), METRICS_SCHEMA)


@pytest.mark.slow
def test_constrained_peec_within_limits_and_ahead_of_unconstrained():
    scenario = load_scenario("ch4_constrained").shortened(8.0, tuning_duration=1.0)
    result = run_scenario(scenario)
    constrained = result.methods["peec_constrained"].metrics
    assert constrained["max_joint_speed_ratio"] <= 1.0 + 1e-9
    assert constrained["joint_speed_violations"] == 0
    assert constrained["qp_solves"] > 0  # the cap binds, so the QP is exercised
    assert _mean(result, "peec_constrained") < _mean(result, "peec_unconstrained")
    assert _mean(result, "peec_constrained") < _mean(result, "pid")
    for metrics in (m.metrics for m in result.methods.values()):
        assert metrics["joint_speed_violations"] == 0


@pytest.mark.slow
def test_latency_sweep_keys_and_stability():
    scenario = load_scenario("ch4_latency").shortened(2.5, tuning_duration=0.5)
    scenario.sweep.latency_ms = [0.0, 30.0]
    result = run_scenario(scenario)
    expected = {
        f"{m}@{lat:g}ms{noise}"
        for m in ("pid_feedforward_tuned", "peec_L10")
        for lat in (0.0, 30.0)
        for noise in ("", "+noise")
    }
    assert set(result.methods) == expected
    assert result.sweep.values == [0.0, 30.0]
    for key, method in result.methods.items():
        assert not method.metrics["diverged"], key
    # prediction copes with latency where feedforward of a late measurement cannot
    assert _mean(result, "peec_L10@30ms") < _mean(result, "pid_feedforward_tuned@30ms")
    assert result.baseline_for("peec_L10@30ms+noise") == "pid_feedforward_tuned@30ms+noise"
    jsonschema.validate(result.metrics_document(), METRICS_SCHEMA)


@pytest.mark.slow
def test_swell_run_writes_metrics_report_and_plots(tmp_path):
    """A user's own scenario file (the shipped one with a small tuning grid) through the CLI."""
    text = resources.files("swell.sim.scenarios").joinpath("ch4_moving_base.toml").read_text()
    text = text.replace("kp = [3.0, 6.0, 12.0, 24.0, 48.0]", "kp = [6.0, 24.0]")
    text = text.replace("ki = [0.0, 1e-3, 1.0]", "ki = [0.0]").replace(
        "ko = [6.0, 12.0, 24.0]", "ko = [12.0]"
    )
    mine = tmp_path / "mine.toml"
    mine.write_text(text)
    out = tmp_path / "run"
    res = CliRunner().invoke(app, ["run", str(mine), "--duration", "2", "--out", str(out)])
    assert res.exit_code == 0, res.output
    doc = json.loads((out / "metrics.json").read_text())
    jsonschema.validate(doc, METRICS_SCHEMA)
    assert doc["scenario"] == "ch4_moving_base"
    assert {"pid", "pid_tuned", "peec_L5", "peec_L10"} <= set(doc["methods"])
    for name in (
        "report.md",
        "timeseries.npz",
        "error_over_time.png",
        "joint_speeds.png",
        "base_motion.png",
        "arm_snapshots.png",
    ):
        assert (out / name).stat().st_size > 0, name
    assert "peec_L10" in (out / "report.md").read_text()


def _shipped(name: str) -> dict:
    text = resources.files("swell.sim.scenarios").joinpath(f"{name}.toml").read_text()
    return tomllib.loads(text)


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda d: d.update(robot="kuka"), "'robot': unknown robot 'kuka'"),
        (lambda d: d["base"].update(preset="north_sea"), "'base.preset': unknown preset"),
        (lambda d: d.pop("rate"), "missing key 'rate'"),
        (lambda d: d["reference"].pop("end"), "missing key 'reference.end'"),
        (lambda d: d["methods"][4].update(horizon=-5), r"'methods\[4\].horizon' must be >= 1"),
        (lambda d: d["methods"][0].update(controler="pid"), r"unknown key\(s\) \['controler'\]"),
        (lambda d: d.update(duration=-1.0), "'duration' must be > 0"),
        (lambda d: d["reference"].update(start=[0.6, 0.2]), "'reference.start' must be 3 numbers"),
        (lambda d: d["pid"].update(kp="high"), "'pid.kp' must be float"),
        (lambda d: d.update(baseline="lqr"), "'baseline' 'lqr' is not one of the methods"),
    ],
)
def test_bad_scenario_files_name_the_key(edit, message):
    data = _shipped("ch4_unconstrained")
    edit(data)
    with pytest.raises(ScenarioError, match=message):
        parse_scenario(data)


@pytest.mark.slow
def test_a_line_that_leaves_the_workspace_names_the_key():
    data = _shipped("ch4_unconstrained")
    data["reference"]["end"] = [2.5, 0.2, 0.3]
    with pytest.raises(ScenarioError, match="'reference.end'.*leaves the workspace"):
        run_scenario(parse_scenario(data).shortened(1.0, tuning_duration=0.5))


def test_unknown_scenario_and_missing_file(tmp_path):
    with pytest.raises(ScenarioError, match="unknown scenario 'ch9'"):
        load_scenario("ch9")
    with pytest.raises(ScenarioError, match="scenario file not found"):
        load_scenario(tmp_path / "mine.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = 'x\n")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(bad)


def test_cli_reports_a_bad_scenario_without_a_traceback(tmp_path):
    bad = tmp_path / "mine.toml"
    bad.write_text('name = "mine"\nrobot = "kuka"\n')
    res = CliRunner().invoke(app, ["run", str(bad)])
    assert res.exit_code == 2
    assert "unknown robot 'kuka'" in res.output
