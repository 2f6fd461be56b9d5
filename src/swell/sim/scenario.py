"""Scenario files: one TOML file per experiment, loaded into checked dataclasses.

A scenario names the robot, the base motion, the world-frame task, the forecaster, the sensor,
the plant and the methods to compare. Every key is declared once, with its type, default and
meaning, in ``swell.sim.scenario_keys`` (the method keys of each controller in the controller
registry, ``swell.sim.controllers``), and read through ``swell.sim.schema.read_table``: an
unknown key, a missing one, a wrong type or a bad value gives a ``ScenarioError`` that names the
key (``reference.end``, ``methods[2].horizon``...). ``docs/scenario-keys.md`` lists them all.
The shipped scenarios are in ``swell/sim/scenarios/``; ``ch4_unconstrained.toml`` is a commented
example of the layout.
"""

from __future__ import annotations

import copy
import math
import numbers
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from swell.errors import InvalidArgumentError, ScenarioError
from swell.robots import RobotFile
from swell.sim import scenario_keys as keys
from swell.sim.controllers import REGISTRY
from swell.sim.faults import FaultEvent
from swell.sim.scenario_base import BaseSpec, read_base
from swell.sim.scenario_robot import robot_spec
from swell.sim.schema import read_table

SCENARIO_PACKAGE = "swell.sim.scenarios"
CONTROLLERS = tuple(REGISTRY)
TORQUE_CONTROLLERS = tuple(name for name, kind in REGISTRY.items() if kind.torque_level)


@dataclass
class ReferenceSpec:
    kind: str
    points: np.ndarray  # (K, 3) world frame
    times: np.ndarray  # (K,) s
    rpy: np.ndarray  # orientation of the desired frame in the world (roll, pitch, yaw)


@dataclass
class MethodSpec:
    name: str
    controller: str
    tuned: bool = False
    horizon: int = 0
    G: float = 1.0
    Q: float = 1e-3
    constrained: bool = True
    label: str = ""
    gamma: float = 0.5  # null-space damping (wln, pjtm, ejtm; Eqs. 5.12, 5.15, 6.25)
    alpha: float = 0.8  # EJTM gradient step (Eq. 6.11)
    beta: float = 0.1  # EJTM weight of the local dynamic torques (Eqs. 6.16, 6.25)
    joint_limits: bool = True  # EJTM joint-limit weighting (Eqs. 6.17-6.18)
    gravity_sign: float = 1.0  # sign of Delta tau_g in Eq. 5.15 (see swell.control.pjtm)
    damping_energy: float = 0.0  # T_ref (J) of energy-modulated damping (wln, pjtm, ejtm); 0: off
    null_space_anchor: str = "observed"  # EJTM's qd_r(t - dt) in Eq. 6.15 (swell.control.ejtm)
    anchor_blend: float = 0.5  # EJTM: b of null_space_anchor = "blend"
    limit_direction: str = "planned"  # EJTM: velocity read for "toward a limit" (Eq. 6.18)
    limit_ramp: float = 0.5  # EJTM: rad/s over which the joint-limit weight rises; 0: switch
    sensing: str = "estimated"  # with sensor.kind = "imu_fixes": estimator output or raw streams
    variance_weighting: bool = False  # PEEC: weigh the horizon by the forecast variance
    variance_floor: tuple[float, float] = (1e-3, 1e-3)  # PEEC: sigma_0 (m, rad) of the weighting

    @property
    def torque_level(self) -> bool:
        return REGISTRY[self.controller].torque_level


@dataclass
class WrenchSpec:
    """The external wrench of a Chapter 6 scenario: what the arm applies, [force; moment]
    (N, N m) about the origin of ``frame`` ("" = end-effector), expressed in ``expressed_in``.
    ``payload_mass`` (kg), if given, sets force = -m g in the world (Eq. 6.20)."""

    force: np.ndarray
    moment: np.ndarray
    frame: str = ""
    expressed_in: str = "world"
    payload_mass: float | None = None


@dataclass
class TuningSpec:
    kp: list[float]
    ki: list[float]
    ko: list[float]
    duration: float
    gamma: list[float] = field(default_factory=list)  # grid for tuned WLN baselines


@dataclass
class SweepSpec:
    latency_ms: list[float]
    noise: dict[str, float] | None  # None: one condition, the sensing as configured
    methods: list[str]


@dataclass
class Scenario:
    """A checked scenario (see the module docstring and the shipped TOML files)."""

    name: str
    description: str
    robot: str | RobotFile  # a built-in robot's name, or the [robot] table (``load`` takes both)
    rate: float
    duration: float
    warmup: float
    skip: float
    base: BaseSpec
    reference: ReferenceSpec
    forecast_model: str
    forecast_window: int
    forecast_options: dict
    sensor: dict
    plant_lag: float
    plant_delay_steps: int
    joint_speed_cap: float | None  # rad/s applied to every joint, or None for the robot's
    pid: dict
    methods: list[MethodSpec]
    tuning: TuningSpec | None
    sweep: SweepSpec | None
    baseline: str
    source: str = ""
    pd: dict = field(default_factory=lambda: {"kp": 30.0, "kv": 12.0, "ko": 30.0, "kw": 12.0})
    plant_substeps: int = 3  # RK4 substeps per control tick of the torque plant
    wrench: WrenchSpec | None = None  # external wrench on the arm (Chapter 6)
    data: dict = field(default_factory=dict, repr=False)  # the TOML data it was parsed from
    plant: dict = field(default_factory=dict)  # the [plant] table's values (torque plant options)
    initial: dict = field(default_factory=dict)  # the [initial] table's values (q or seed)
    plant_model: dict = field(default_factory=dict)  # [plant.model]: the true arm vs the model
    mismatch: dict | None = None  # [mismatch]: methods run again on a mismatched plant

    @property
    def dt(self) -> float:
        return 1.0 / self.rate

    @property
    def online_forecast(self) -> bool:
        """Whether a method forecasts the base with an online forecaster (which needs the
        warm-up to fill its window)."""
        return _online_forecast(self.methods, self.forecast_model)

    def shortened(self, duration: float, tuning_duration: float | None = None) -> Scenario:
        """A copy that runs for at most ``duration`` seconds (a scenario already shorter is
        kept whole), e.g. for tests or a batch of quick looks; see ``with_duration``."""
        _check_seconds(duration, "duration")
        return self.with_duration(min(duration, self.duration), tuning_duration)

    def with_duration(self, duration: float, tuning_duration: float | None = None) -> Scenario:
        """A copy that runs for exactly ``duration`` seconds, shorter or longer than the file's.

        The task keeps its timing (cut short, or holding its last pose after its end) and the
        base motion is built to cover the run (``swell.sim.setup.build_base`` refuses a motion
        log too short for it). A shortened run leaves out at most 20% of itself as the start-up
        transient: ``skip`` becomes ``min(skip, 0.2 duration)``. Tuning runs last
        ``tuning_duration``, or at most the run (and by the same rule leave out at most 20% of
        themselves: ``swell.sim.study.run_skip``). ``ScenarioError`` (key ``duration`` or
        ``tuning.duration``) for a duration that is not a positive, finite number of seconds or
        that leaves no time after ``skip``.
        """
        _check_seconds(duration, "duration")
        out = copy.deepcopy(self)
        out.duration = float(duration)
        if out.duration < self.duration:
            out.skip = min(self.skip, 0.2 * out.duration)
        _check_skip(out.skip, out.duration, "the run's 'duration'", "duration")
        out.data.update(duration=out.duration, skip=out.skip)
        if out.tuning is not None:
            if tuning_duration is not None:
                _check_seconds(tuning_duration, "tuning.duration")
            out.tuning.duration = tuning_duration or min(out.tuning.duration, out.duration)
            out.data.setdefault("tuning", {})["duration"] = out.tuning.duration
        return out


def _check_seconds(value: object, key: str) -> None:
    """``value`` must be a positive, finite number of seconds (``ScenarioError`` naming key)."""
    number = isinstance(value, numbers.Real) and not isinstance(value, bool)
    if not number or not math.isfinite(value) or value <= 0:
        message = f"'{key}' must be a positive, finite number of seconds, got {value!r}"
        raise ScenarioError(message, key)


def _check_skip(skip: float, duration: float, what: str, key: str) -> None:
    """The metrics leave out the first ``skip`` seconds: the run (its length named ``what``)
    must last longer (``ScenarioError`` naming ``key``)."""
    if skip >= duration:
        raise ScenarioError(
            f"'skip' = {skip:g} s is not shorter than {what} = {duration:g} s: the metrics leave "
            "out the first 'skip' seconds (the start-up transient), so nothing would be left to "
            "measure",
            key,
        )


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


def _reference(data: object) -> ReferenceSpec:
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


def _method(data: object, index: int) -> MethodSpec:
    path = f"methods[{index}]"
    values = read_table(data, keys.METHOD, path)
    spec = MethodSpec(values["name"], values["controller"])
    spec.label = values["label"] if values["label"] is not None else spec.name
    spec.sensing = values["sensing"]
    for key in REGISTRY[spec.controller].keys:
        setattr(spec, key.name, values[key.name])
    return spec


def _wrench(data: object) -> WrenchSpec:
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


def _numbers(values: list | None, where: str) -> list[float]:
    """A TOML list of numbers as floats (``ScenarioError`` naming ``where`` otherwise)."""
    if values is None:
        return []
    if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
        raise ScenarioError(f"{where!r} must be a list of numbers, got {values!r}", where)
    return [float(v) for v in values]


def _tuning(data: object, methods: list[MethodSpec], duration: float) -> TuningSpec:
    v = read_table(data, keys.TUNING)
    if any(m.tuned and not m.torque_level for m in methods):
        for name in ("kp", "ki", "ko"):
            if v[name] is None:
                raise ScenarioError(f"missing key 'tuning.{name}'", f"tuning.{name}")
    tuning = TuningSpec(
        kp=_numbers(v["kp"], "tuning.kp"),
        ki=_numbers(v["ki"], "tuning.ki"),
        ko=_numbers(v["ko"], "tuning.ko"),
        duration=duration if v["duration"] is None else v["duration"],
        gamma=_numbers(v["gamma"], "tuning.gamma"),
    )
    if any(m.tuned and m.torque_level for m in methods):
        if not tuning.gamma or min(tuning.gamma) < 0:
            raise ScenarioError(
                "'tuning.gamma' must list the null-space damping values (>= 0) to try for the "
                "tuned WLN baseline",
                "tuning.gamma",
            )
    return tuning


def _sweep(data: object, names: list[str]) -> SweepSpec:
    v = read_table(data, keys.SWEEP)
    # without a [sweep.noise] table the study runs one condition: the sensing as configured
    noise = read_table(v["noise"], keys.SWEEP_NOISE) if "noise" in v else None
    methods = [str(m) for m in v["methods"]]
    unknown = [m for m in methods if m not in names]
    if unknown:
        raise ScenarioError(
            f"'sweep.methods': {unknown} are not in 'methods' ({names})", "sweep.methods"
        )
    return SweepSpec(_numbers(v["latency_ms"], "sweep.latency_ms"), noise, methods)


def _mismatch(data: object, methods: list[MethodSpec]) -> dict:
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


def _check_methods(methods: list[MethodSpec], wrench: WrenchSpec | None) -> None:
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


_LEVEL_NAMES = {"kinematic": "velocity-level", "torque": "torque-level"}


def unused_reason(
    path: str,
    name: str,
    methods: list[MethodSpec],
    forecast_model: str,
    sensor_kind: str = "pose",
) -> str:
    """Why key ``name`` of table ``path`` ("" for the top level) would not be read by this
    scenario's loops ("" if it would): a key of one control level (``plant.lag``, ``[pd]``...)
    without methods of that level, forecaster keys where no method forecasts (or the forecast is
    the true motion), the warm-up where no run has one."""
    levels = {"torque" if m.torque_level else "kinematic" for m in methods}
    table = keys.BY_PATH.get(path)
    if table is not None:
        declared = {k.name: k for k in table.all_keys()}
        level = table.level_of(declared[name]) if name in declared else table.level
        if level and level not in levels:
            return f"only {_LEVEL_NAMES[level]} methods read it, and it has none"
    if path == "forecast":
        if not any(m.horizon > 0 for m in methods):
            return "no method forecasts the base (horizon 0)"
        if forecast_model == "perfect" and name in ("window", "kalman"):
            return "the forecast is the true motion ('perfect')"
    if path == "" and name == "warmup" and levels == {"torque"} and sensor_kind == "pose":
        if not _online_forecast(methods, forecast_model):
            return (
                "torque-level runs without an online forecaster or a base state estimator "
                "start at once"
            )
    return ""


def unused_keys(
    data: dict, methods: list[MethodSpec], forecast_model: str
) -> list[tuple[str, dict, str, str]]:
    """Every key the file gives that the scenario's loops would not read: (table path, the
    table's dict in ``data``, key, why), in schema order (``unused_reason``)."""
    sensor = data.get("sensor")
    kind = sensor.get("kind", "pose") if isinstance(sensor, dict) else "pose"
    out = []
    for table in keys.TABLES:
        if table.path == keys.METHOD.path:
            continue
        head, _, sub = table.path.partition(".")
        node = data if not head else data.get(head)
        node = node.get(sub) if sub and isinstance(node, dict) else node
        if not isinstance(node, dict):
            continue
        for name in [k.name for k in table.keys_for(node) if k.name in node]:
            why = unused_reason(table.path, name, methods, forecast_model, kind)
            if why:
                out.append((table.path, node, name, why))
    return out


def _refuse_unused(data: dict, methods: list[MethodSpec], forecast_model: str) -> None:
    """Every key the file gives must be read: ``ScenarioError`` naming the first that is not."""
    for path, _, name, why in unused_keys(data, methods, forecast_model)[:1]:
        where = f"{path}.{name}" if path else name
        message = f"'{where}' is not used by this scenario: {why}; remove it"
        raise ScenarioError(message, where)


def _online_forecast(methods: list[MethodSpec], forecast_model: str) -> bool:
    """Whether a method of the scenario forecasts the base with an online forecaster."""
    return forecast_model != "perfect" and any(m.horizon > 0 for m in methods)


def _sensor(sensor: dict, methods: list) -> dict:
    """The ``[sensor]`` table with its ``[sensor.imu]`` and ``[sensor.fixes]`` read (those, and
    a method's ``sensing``, only with ``kind = "imu_fixes"``)."""
    imu, fixes = sensor.pop("imu", None), sensor.pop("fixes", None)
    sensor["faults"] = _faults(sensor.pop("faults", []), sensor["kind"])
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


def _faults(data: object, kind: str) -> list[FaultEvent]:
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


def _check_forecast(forecast: dict, rate: float) -> None:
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
        initial["q"] = _numbers(initial["q"], "initial.q")
    if not isinstance(top["methods"], list) or not top["methods"]:
        raise ScenarioError("'methods' must list at least one method", "methods")
    methods = [_method(m, i) for i, m in enumerate(top["methods"])]
    wrench = _wrench(data["wrench"]) if "wrench" in data else None
    _check_methods(methods, wrench)
    names = [m.name for m in methods]
    tuning = _tuning(data["tuning"], methods, top["duration"]) if "tuning" in data else None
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
    mismatch = _mismatch(data["mismatch"], methods) if "mismatch" in data else None
    _refuse_unused(data, methods, forecast["model"])
    _check_skip(top["skip"], top["duration"], "'duration'", "skip")
    _check_forecast(forecast, top["rate"])
    sensor = _sensor(tables["sensor"], data.get("methods", []))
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
        reference=_reference(_required_table(data, "reference")),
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
        sweep=_sweep(data["sweep"], names) if "sweep" in data else None,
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
