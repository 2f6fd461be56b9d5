"""The scenario schema is declared once: the loader, the sweep's key check and the key
documentation all read it, and they agree."""

from __future__ import annotations

import copy
import subprocess
import sys
from pathlib import Path

import pytest

from swell.errors import ScenarioError, SweepError
from swell.sim.controllers import REGISTRY
from swell.sim.scenario import (
    load_scenario_data,
    parse_scenario,
    shipped_scenarios,
    unused_reason,
)
from swell.sim.scenario_keys import BY_PATH, METHOD, TABLES, TOP
from swell.sim.schema import Key, TableSchema, read_table
from swell.sim.sweep import check_key, set_key

ROOT = Path(__file__).resolve().parents[1]


def test_the_key_documentation_is_current():
    script = ROOT / "scripts" / "scenario_keys_doc.py"
    done = subprocess.run([sys.executable, str(script), "--check"], capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr


def test_every_controller_of_the_registry_has_a_method_schema():
    assert set(METHOD.by_kind) == set(REGISTRY)
    assert {t.path for t in TABLES} >= {"", "base", "reference", "sensor", "plant", "wrench"}
    assert set(TOP.tables) <= set(BY_PATH)


@pytest.mark.parametrize("name", shipped_scenarios())
def test_every_shipped_scenario_parses(name):
    data, source = load_scenario_data(name)
    scenario = parse_scenario(data, source)
    assert scenario.methods and scenario.data == data


def _declared_paths(data: dict) -> list[str]:
    """Every key path the schema declares for this scenario's tables and methods."""
    paths = []
    for table in (t for t in TABLES if t.path in TOP.tables):
        node = data.get(table.path)
        if isinstance(node, dict):
            paths += [f"{table.path}.{k.name}" for k in table.keys_for(node)]
    for i, method in enumerate(data["methods"]):
        paths += [f"methods[{i}].{k.name}" for k in METHOD.keys_for(method)]
    return paths


@pytest.mark.parametrize("name", ["ch4_unconstrained", "ch6_heavy_lifting", "ch4_latency"])
def test_the_sweep_key_check_accepts_exactly_what_the_loader_reads(name):
    """Every declared key the scenario's loops use passes the sweep's check, and the loader
    really reads it: a value of the wrong type there is refused. A declared key they do not use
    (``plant.lag`` in a torque-level scenario) is refused by both, as are undeclared keys."""
    data, source = load_scenario_data(name)
    scenario = parse_scenario(data, source)
    used = unused = 0
    for path in _declared_paths(data):
        table, _, key = path.rpartition(".")
        table = "methods[]" if table.startswith("methods[") else table
        why = unused_reason(table, key, scenario.methods, scenario.forecast_model)
        probe = copy.deepcopy(data)
        if why:
            unused += 1
            with pytest.raises(SweepError, match="not used by this scenario"):
                check_key(data, path, source)
            set_key(probe, path, 1)
            with pytest.raises(ScenarioError, match="not used by this scenario|must be"):
                parse_scenario(probe, source)
            continue
        used += 1
        check_key(data, path, source)
        set_key(probe, path, {"not": "a value of any declared kind"})
        with pytest.raises(ScenarioError):
            parse_scenario(probe, source)
    assert used > 10 and unused > 0
    for path in ("base.hss", "sensor.latencyy", "methods[0].horizonn", "plant.lag.x"):
        with pytest.raises(SweepError, match="unknown parameter key|is the value"):
            check_key(data, path, source)
        probe = copy.deepcopy(data)
        try:
            set_key(probe, path, 1.0)
        except SweepError:
            continue
        with pytest.raises(ScenarioError):
            parse_scenario(probe, source)


def test_keys_a_loop_does_not_read_are_refused_naming_the_key():
    data, source = load_scenario_data("ch6_moving_base")
    for key, value in [("plant", {"lag": 0.05}), ("pid", {"kp": 3.0}), ("limits", {})]:
        probe = copy.deepcopy(data)
        probe[key] = value
        if not value:
            probe[key] = {"joint_speed_rpm": 10.0}
        with pytest.raises(ScenarioError, match="not used by this scenario") as info:
            parse_scenario(probe, source)
        assert info.value.key.startswith(key)
    probe = copy.deepcopy(data)
    probe["warmup"] = 2.0  # the forecast is the true motion: no warm-up
    with pytest.raises(ScenarioError, match="'warmup' is not used"):
        parse_scenario(probe, source)
    kinematic, source = load_scenario_data("ch4_unconstrained")
    kinematic["pd"] = {"kp": 10.0}
    with pytest.raises(ScenarioError, match="'pd.kp' is not used"):
        parse_scenario(kinematic, source)
    with pytest.raises(SweepError, match="not used by this scenario"):
        check_key(data, "plant.lag", source)


def test_read_table_names_the_key_and_applies_defaults():
    schema = TableSchema(
        "t",
        (
            Key("a", "float", 1.0, minimum=0.0),
            Key("b", "vector", [0.0, 0.0], length=2),
            Key("c", "int"),
        ),
    )
    values = read_table({"c": 3}, schema)
    assert values["a"] == 1.0 and values["b"].tolist() == [0.0, 0.0] and values["c"] == 3
    assert isinstance(read_table({"a": 2, "c": 1}, schema)["a"], float)
    for data, words in [
        ({}, "missing key 't.c'"),
        ({"c": 1, "d": 2}, r"unknown key\(s\) \['d'\] in \[t\]"),
        ({"c": 1.5}, "'t.c' must be int"),
        ({"c": True}, "'t.c' must be int"),
        ({"c": 1, "a": -1.0}, "'t.a' must be >= 0.0"),
        ({"c": 1, "a": float("nan")}, "'t.a' must be finite"),
        ({"c": 1, "b": [1.0]}, "'t.b' must be 2 numbers"),
    ]:
        with pytest.raises(ScenarioError, match=words) as info:
            read_table(data, schema)
        assert info.value.key.startswith("t.")
