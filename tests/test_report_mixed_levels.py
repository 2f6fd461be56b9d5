"""A scenario that mixes velocity- and torque-level methods reports both, whichever is the
baseline (the torque table's improvement needs a baseline with joint-torque metrics)."""

from __future__ import annotations

import tomllib

import pytest

from swell.report.torque import torque_markdown, torque_rows
from swell.sim.scenario import parse_scenario
from swell.sim.study import run_scenario

MIXED = """
name = "mixed"
robot = "sawyer"
rate = 100.0
duration = 0.6
skip = 0.2
baseline = "BASELINE"

[base]
kind = "preset"
preset = "spir"
seed = 1

[reference]
kind = "line"
start = [0.6, -0.2, 0.3]
end = [0.6, 0.2, 0.3]
t_start = 0.2
duration = 0.3
rpy = [3.14159265, 0.0, 0.0]

[[methods]]
name = "wln"
controller = "wln"
gamma = 0.5

[[methods]]
name = "pjtm_L0"
controller = "pjtm"
horizon = 0
gamma = 0.5

[[methods]]
name = "pid"
controller = "pid"
"""


@pytest.fixture(scope="module")
def results():
    out = {}
    for baseline in ("pid", "wln"):
        data = tomllib.loads(MIXED.replace("BASELINE", baseline))
        out[baseline] = run_scenario(parse_scenario(data, "mixed"))
    return out


def test_velocity_level_baseline_leaves_the_torque_improvement_blank(results):
    result = results["pid"]
    assert result.improvement("wln", "sum_abs_torque_Nm") is None  # pid has no torques
    assert result.improvement("wln") is not None  # the position error compares
    rows = {row[0]: row for row in torque_rows(result)}
    assert set(rows) == {"wln", "pjtm_L0"}
    assert rows["wln"][3] == "-"
    assert "pjtm_L0" in torque_markdown(result)


def test_torque_level_baseline_still_gives_the_torque_improvement(results):
    result = results["wln"]
    value = result.improvement("pjtm_L0", "sum_abs_torque_Nm")
    sums = {n: result.methods[n].metrics["sum_abs_torque_Nm"]["mean"] for n in ("wln", "pjtm_L0")}
    assert value == pytest.approx(1.0 - sums["pjtm_L0"] / sums["wln"])
    assert result.improvement("pid", "sum_abs_torque_Nm") is None
