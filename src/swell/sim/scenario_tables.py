"""The tables of a scenario file read into their specs, one reader per table: the task
(``[reference]``), the methods (``[[methods]]``, each controller's keys from the controller
registry), ``[wrench]``, ``[tuning]``, ``[sweep]``, ``[mismatch]``, the sensor with its
``[[sensor.faults]]``, and the check that ``[forecast]`` names a forecaster that builds.

Each reads through ``swell.sim.schema.read_table`` and raises a ``ScenarioError`` naming the key;
:func:`swell.sim.scenario.parse_scenario` puts them together.
"""

from __future__ import annotations

import numpy as np

from swell.errors import InvalidArgumentError, ScenarioError
from swell.sim import scenario_keys as keys
from swell.sim.controllers import REGISTRY
from swell.sim.faults import FaultEvent
from swell.sim.scenario_spec import (
    MethodSpec,
    ReferenceSpec,
    SweepSpec,
    TuningSpec,
    WrenchSpec,
)
from swell.sim.schema import read_table

__all__ = [
    "check_forecast",
    "check_methods",
    "read_method",
    "read_mismatch",
    "read_numbers",
    "read_reference",
    "read_sensor",
    "read_sweep",
    "read_tuning",
    "read_wrench",
]


def _shuttle(start, end, t0: float, leg: float, pause: float, legs: int):
    """Back and forth along a line, pausing at each end: (points, times)."""
    points, times = [start], [t0]
    for k in range(legs):
        target = end if k % 2 == 0 else start
        points.append(target)
        times.append(times[-1] + leg)
        if pause > 0 and k < legs - 1:
            points.append(target)
            times.append(times[-1] + pause)
    return np.array(points), np.array(times)


def read_reference(data: object) -> ReferenceSpec:
    v = read_table(data, keys.REFERENCE)
    kind = v["kind"]
    if kind == "line":
        t0 = v["t_start"]
        points, times = np.array([v["start"], v["end"]]), np.array([t0, t0 + v["duration"]])
    elif kind == "shuttle":
        points, times = _shuttle(v["start"], v["end"], v["t_start"], v["leg"], v["pause"],
                                 v["legs"])  # fmt: skip
    elif kind == "waypoints":
        points = np.asarray(v["points"], dtype=float)
        if points.ndim != 2 or points.shape[1] != 3:
            raise ScenarioError(
                "'reference.points' must be a list of [x, y, z] points", "reference.points"
            )
        times = np.asarray(v["times"], dtype=float)
        if times.shape != (len(points),) or np.any(np.diff(times) <= 0):
            raise ScenarioError(
                "'reference.times' must give one strictly increasing time per point",
                "reference.times",
            )
    else:
        points, times = v["position"][None], np.zeros(1)
    return ReferenceSpec(kind, points, times, v["rpy"])


def read_method(data: object, index: int) -> MethodSpec:
    path = f"methods[{index}]"
    values = read_table(data, keys.METHOD, path)
    spec = MethodSpec(values["name"], values["controller"])
    spec.label = values["label"] if values["label"] is not None else spec.name
    spec.sensing = values["sensing"]
    for key in REGISTRY[spec.controller].keys:
        setattr(spec, key.name, values[key.name])
    return spec


def read_wrench(data: object) -> WrenchSpec:
    v = read_table(data, keys.WRENCH)
    mass = v["payload_mass"]
    if mass is not None and v["force"] is not None:
        raise ScenarioError(
            "give either 'wrench.payload_mass' or 'wrench.force', not both", "wrench.force"
        )
    if mass is None and v["force"] is None:
        raise ScenarioError("missing key 'wrench.force'", "wrench.force")
    if mass is not None and v["expressed_in"] != "world":
        raise ScenarioError(
            "'wrench.payload_mass' is a weight: expressed_in = 'world'", "wrench.expressed_in"
        )
    force = np.zeros(3) if mass is not None else v["force"]
    return WrenchSpec(force, v["moment"], v["frame"], v["expressed_in"], mass)


def read_numbers(values: list | None, where: str) -> list[float]:
    """A TOML list of numbers as floats (``ScenarioError`` naming ``where`` otherwise)."""
    if values is None:
        return []
    if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
        raise ScenarioError(f"{where!r} must be a list of numbers, got {values!r}", where)
    return [float(v) for v in values]


def read_tuning(data: object, methods: list[MethodSpec], duration: float) -> TuningSpec:
    v = read_table(data, keys.TUNING)
    if any(m.tuned and not m.torque_level for m in methods):
        for name in ("kp", "ki", "ko"):
            if v[name] is None:
                raise ScenarioError(f"missing key 'tuning.{name}'", f"tuning.{name}")
    tuning = TuningSpec(
        kp=read_numbers(v["kp"], "tuning.kp"),
        ki=read_numbers(v["ki"], "tuning.ki"),
        ko=read_numbers(v["ko"], "tuning.ko"),
        duration=duration if v["duration"] is None else v["duration"],
        gamma=read_numbers(v["gamma"], "tuning.gamma"),
    )
    if any(m.tuned and m.torque_level for m in methods):
        if not tuning.gamma or min(tuning.gamma) < 0:
            raise ScenarioError(
                "'tuning.gamma' must list the null-space damping values (>= 0) to try for the "
                "tuned WLN baseline",
                "tuning.gamma",
            )
    return tuning


def read_sweep(data: object, names: list[str]) -> SweepSpec:
    v = read_table(data, keys.SWEEP)
    # without a [sweep.noise] table the study runs one condition: the sensing as configured
    noise = read_table(v["noise"], keys.SWEEP_NOISE) if "noise" in v else None
    methods = [str(m) for m in v["methods"]]
    unknown = [m for m in methods if m not in names]
    if unknown:
        raise ScenarioError(
            f"'sweep.methods': {unknown} are not in 'methods' ({names})", "sweep.methods"
        )
    return SweepSpec(read_numbers(v["latency_ms"], "sweep.latency_ms"), noise, methods)


def read_mismatch(data: object, methods: list[MethodSpec]) -> dict:
    values = read_table(data, keys.MISMATCH)
    by_name = {m.name: m for m in methods}
    names = [str(n) for n in values["methods"]]
    for name in names:
        if name not in by_name or not by_name[name].torque_level:
            torque = [m.name for m in methods if m.torque_level]
            raise ScenarioError(
                f"'mismatch.methods': {name!r} is not a torque-level method of the scenario "
                f"({torque})",
                "mismatch.methods",
            )
    values["methods"] = names
    return values


def check_methods(methods: list[MethodSpec], wrench: WrenchSpec | None) -> None:
    names = [m.name for m in methods]
    if len(set(names)) != len(names):
        raise ScenarioError(f"'methods': method names must be unique, got {names}", "methods")
    for m in methods:
        if m.controller == "ejtm" and wrench is None:
            raise ScenarioError(
                f"method {m.name!r} is EJTM: the scenario needs a [wrench] table", "wrench"
            )
        if m.controller == "pjtm" and wrench is not None:
            raise ScenarioError(
                f"method {m.name!r}: PJTM does not model an external wrench; use controller = "
                "'ejtm' (with horizon > 0 for EJTM + PJTM)",
                "methods",
            )


def read_sensor(sensor: dict, methods: list) -> dict:
    """The ``[sensor]`` table with its ``[sensor.imu]`` and ``[sensor.fixes]`` read (those, and
    a method's ``sensing``, only with ``kind = "imu_fixes"``)."""
    imu, fixes = sensor.pop("imu", None), sensor.pop("fixes", None)
    sensor["faults"] = read_faults(sensor.pop("faults", []), sensor["kind"])
    if sensor["kind"] == "imu_fixes":
        sensor["imu"] = read_table({} if imu is None else imu, keys.SENSOR_IMU)
        sensor["fixes"] = read_table({} if fixes is None else fixes, keys.SENSOR_FIXES)
        return sensor
    for name, table in (("imu", imu), ("fixes", fixes)):
        if table is not None:
            raise ScenarioError(
                f'[sensor.{name}] is read only with sensor.kind = "imu_fixes"; remove it or '
                "set the kind",
                f"sensor.{name}",
            )
    for i, method in enumerate(methods):
        if isinstance(method, dict) and "sensing" in method:
            raise ScenarioError(
                f"'methods[{i}].sensing' is read only with sensor.kind = \"imu_fixes\"",
                f"methods[{i}].sensing",
            )
    return sensor


def read_faults(data: object, kind: str) -> list[FaultEvent]:
    """``[[sensor.faults]]``: each event checked, on a stream of this sensor kind."""
    if not isinstance(data, list):
        raise ScenarioError("'sensor.faults' must be an array of tables [[sensor.faults]]",
                            "sensor.faults")  # fmt: skip
    streams = ("imu", "fixes") if kind == "imu_fixes" else ("pose",)
    events = []
    for i, entry in enumerate(data):
        path = f"sensor.faults[{i}]"
        values = read_table(entry, keys.SENSOR_FAULT, path)
        if values["stream"] not in streams:
            raise ScenarioError(
                f"'{path}.stream' {values['stream']!r}: sensor.kind = {kind!r} has the streams "
                f"{list(streams)}",
                f"{path}.stream",
            )
        try:
            events.append(FaultEvent(**values))
        except InvalidArgumentError as exc:
            raise ScenarioError(f"'{path}.{exc.name}': {exc}", f"{path}.{exc.name}") from None
    return events


def check_forecast(forecast: dict, rate: float) -> None:
    """The forecaster the predictive methods build must build: a model spec of
    ``swell.forecast`` and a window that model accepts (``specs.check_forecaster``: the model's
    own requirement, e.g. ARMA(p, 0) needs at least 2p + 1 samples)."""
    from swell.forecast.specs import check_forecaster, parse_spec

    if forecast["model"] == "perfect":
        return
    try:
        spec = parse_spec(forecast["model"])
    except InvalidArgumentError as exc:
        raise ScenarioError(f"'forecast.model': {exc}", "forecast.model") from exc
    options = {"kalman": forecast["kalman"]} if spec.family == "arma" else {}
    try:
        check_forecaster(spec, forecast["window"], 1.0 / rate, **options)
    except InvalidArgumentError as exc:
        key = "forecast.window" if exc.name in ("window", "fit_window") else "forecast.model"
        raise ScenarioError(f"'{key}': {exc} (model {spec.text!r})", key) from exc
