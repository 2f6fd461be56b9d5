"""Scenario files: one TOML file per experiment, loaded into checked dataclasses.

A scenario names the robot, the base motion, the world-frame task, the forecaster, the sensor,
the plant and the methods to compare. Every key is declared once, with its type, default and
meaning, in ``swell.sim.scenario_keys`` (the method keys of each controller in the controller
registry, ``swell.sim.controllers``), and read through ``swell.sim.schema.read_table``: an
unknown key, a missing one, a wrong type or a bad value gives a ``ScenarioError`` that names the
key (``reference.end``, ``methods[2].horizon``...). ``docs/scenario-keys.md`` lists them all.
The shipped scenarios are in ``swell/sim/scenarios/``; ``ch4_unconstrained.toml`` is a commented
example of the layout.

This module finds, loads and parses a file (``load_scenario``, ``parse_scenario``); the checked
dataclasses are in ``swell.sim.scenario_spec`` (re-exported here), the reader of each table in
``swell.sim.scenario_tables`` and the refusal of keys the loops would not read in
``swell.sim.scenario_unused``.
"""

from __future__ import annotations

import copy
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np

from swell.errors import ScenarioError
from swell.sim import scenario_keys as keys
from swell.sim.scenario_base import read_base
from swell.sim.scenario_robot import robot_spec
from swell.sim.scenario_spec import (
    CONTROLLERS,
    TORQUE_CONTROLLERS,
    MethodSpec,
    ReferenceSpec,
    Scenario,
    SweepSpec,
    TuningSpec,
    WrenchSpec,
    check_skip,
)
from swell.sim.scenario_tables import (
    check_forecast,
    check_methods,
    read_method,
    read_mismatch,
    read_numbers,
    read_reference,
    read_sensor,
    read_sweep,
    read_tuning,
    read_wrench,
)
from swell.sim.scenario_unused import refuse_unused, unused_keys, unused_reason
from swell.sim.schema import read_table

__all__ = [
    "CONTROLLERS",
    "SCENARIO_PACKAGE",
    "TORQUE_CONTROLLERS",
    "MethodSpec",
    "ReferenceSpec",
    "Scenario",
    "SweepSpec",
    "TuningSpec",
    "WrenchSpec",
    "load_scenario",
    "load_scenario_data",
    "parse_scenario",
    "shipped_scenario_text",
    "shipped_scenarios",
    "unused_keys",
    "unused_reason",
]

SCENARIO_PACKAGE = "swell.sim.scenarios"


def _required_table(data: dict, name: str) -> object:
    if name not in data:
        raise ScenarioError(f"missing table [{name}]", name)
    return data[name]


def parse_scenario(data: dict, source: str = "") -> Scenario:
    """A ``Scenario`` from the parsed TOML ``data``; ``ScenarioError`` naming any bad key."""
    top = read_table(data, keys.TOP)
    tables = {
        t.path: read_table(data.get(t.path, {}), t)
        for t in (
            keys.FORECAST, keys.SENSOR, keys.PLANT, keys.INITIAL, keys.PD, keys.LIMITS, keys.PID
        )
    }  # fmt: skip
    initial = tables["initial"]
    if initial["q"] is not None and initial["seed"] is not None:
        raise ScenarioError("give either 'initial.q' or 'initial.seed', not both", "initial.q")
    if initial["q"] is not None:
        initial["q"] = read_numbers(initial["q"], "initial.q")
    if not isinstance(top["methods"], list) or not top["methods"]:
        raise ScenarioError("'methods' must list at least one method", "methods")
    methods = [read_method(m, i) for i, m in enumerate(top["methods"])]
    wrench = read_wrench(data["wrench"]) if "wrench" in data else None
    check_methods(methods, wrench)
    names = [m.name for m in methods]
    tuning = read_tuning(data["tuning"], methods, top["duration"]) if "tuning" in data else None
    if any(m.tuned for m in methods) and tuning is None:
        raise ScenarioError(
            "a method has 'tuned = true' but the scenario has no [tuning] table", "tuning"
        )
    baseline = names[0] if top["baseline"] is None else top["baseline"]
    if baseline not in names:
        raise ScenarioError(
            f"'baseline' {baseline!r} is not one of the methods {names}", "baseline"
        )
    forecast, plant = tables["forecast"], tables["plant"]
    plant_model = read_table(plant.pop("model", {}), keys.PLANT_MODEL)
    mismatch = read_mismatch(data["mismatch"], methods) if "mismatch" in data else None
    refuse_unused(data, methods, forecast["model"])
    check_skip(top["skip"], top["duration"], "'duration'", "skip")
    check_forecast(forecast, top["rate"])
    sensor = read_sensor(tables["sensor"], data.get("methods", []))
    rpm = tables["limits"]["joint_speed_rpm"]
    return Scenario(
        name=top["name"],
        description=top["description"],
        robot=robot_spec(top["robot"], source),
        rate=top["rate"],
        duration=top["duration"],
        warmup=top["warmup"],
        skip=top["skip"],
        base=read_base(_required_table(data, "base"), source),
        reference=read_reference(_required_table(data, "reference")),
        forecast_model=forecast["model"],
        forecast_window=forecast["window"],
        forecast_options={"kalman": forecast["kalman"]},
        sensor=sensor,
        plant_lag=plant["lag"],
        plant_delay_steps=plant["delay_steps"],
        joint_speed_cap=None if rpm is None else rpm * 2 * np.pi / 60,
        pid=tables["pid"],
        methods=methods,
        tuning=tuning,
        sweep=read_sweep(data["sweep"], names) if "sweep" in data else None,
        baseline=baseline,
        source=source,
        pd=tables["pd"],
        plant_substeps=plant["substeps"],
        wrench=wrench,
        data=copy.deepcopy(data),
        plant=plant,
        initial=initial,
        plant_model=plant_model,
        mismatch=mismatch,
    )


def shipped_scenarios() -> list[str]:
    """Names of the scenarios shipped with swell."""
    files = resources.files(SCENARIO_PACKAGE).iterdir()
    return sorted(f.name[:-5] for f in files if f.name.endswith(".toml"))


def shipped_scenario_text(name: str) -> str:
    """The TOML text of shipped scenario ``name`` (``ScenarioError`` listing the names if it is
    not one)."""
    if name not in shipped_scenarios():
        raise ScenarioError(f"unknown scenario {name!r}; shipped scenarios: {shipped_scenarios()}")
    return resources.files(SCENARIO_PACKAGE).joinpath(f"{name}.toml").read_text()


def load_scenario_data(name_or_path: str | Path) -> tuple[dict, str]:
    """The TOML data of a shipped scenario (by name) or a user's file (by path), and its source.

    The data is not checked yet: :func:`parse_scenario` does that (``swell sweep`` edits it
    first).
    """
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise ScenarioError(f"scenario file not found: {path}")
        text, source = path.read_text(), str(path)
    else:
        name = str(name_or_path)
        if name not in shipped_scenarios():
            raise ScenarioError(
                f"unknown scenario {name!r}; shipped scenarios: {shipped_scenarios()} "
                "(or give the path of a .toml file)"
            )
        text = resources.files(SCENARIO_PACKAGE).joinpath(f"{name}.toml").read_text()
        source = f"{SCENARIO_PACKAGE}/{name}.toml"
    try:
        return tomllib.loads(text), source
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source} is not valid TOML: {exc}") from exc


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A shipped scenario by name (``ch4_unconstrained``) or a user's TOML file by path."""
    data, source = load_scenario_data(name_or_path)
    return parse_scenario(data, source)
