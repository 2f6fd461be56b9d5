"""Scenario files: one TOML file per experiment, loaded into checked dataclasses.

A scenario names the robot, the base motion, the world-frame task, the forecaster, the sensor,
the plant and the methods to compare. Every key is checked: an unknown key, a missing one, a
wrong type or a bad value gives a ``ScenarioError`` that names the key (``reference.end``,
``methods[2].horizon``...). The shipped scenarios are in ``swell/sim/scenarios/``; a user's
own file follows the same layout (see ``ch4_unconstrained.toml``, which documents every key).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from swell.errors import ScenarioError
from swell.robots import BUILTIN

SCENARIO_PACKAGE = "swell.sim.scenarios"
CONTROLLERS = ("pid", "pid_feedforward", "peec", "wln", "pjtm", "ejtm")
TORQUE_CONTROLLERS = ("wln", "pjtm", "ejtm")  # torque-level (Chapters 5-6): the torque plant
WRENCH_FRAMES = ("world", "base", "local")
BASE_KINDS = ("preset", "file", "hand_moved_board", "relative_target", "still")
REFERENCE_KINDS = ("line", "shuttle", "waypoints", "fixed")


class _Table:
    """A TOML table that remembers its path and which keys were read, to reject unknown keys."""

    def __init__(self, data: Any, path: str) -> None:
        if not isinstance(data, dict):
            raise ScenarioError(f"{path or 'scenario'} must be a table, got {type(data).__name__}")
        self.data = data
        self.path = path
        self.used: set[str] = set()

    def key(self, name: str) -> str:
        return f"{self.path}.{name}" if self.path else name

    def get(self, name: str, kind: type | tuple[type, ...], default: Any = ...) -> Any:
        self.used.add(name)
        if name not in self.data:
            if default is ...:
                raise ScenarioError(f"missing key {self.key(name)!r}")
            return default
        value = self.data[name]
        kinds = kind if isinstance(kind, tuple) else (kind,)
        if float in kinds and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, kinds) or (isinstance(value, bool) and bool not in kinds):
            names = " or ".join(k.__name__ for k in kinds)
            raise ScenarioError(f"{self.key(name)!r} must be {names}, got {value!r}")
        return value

    def number(
        self, name: str, default: Any = ..., minimum: float | None = None, strict: bool = False
    ) -> float:
        value = self.get(name, float, default)
        if value is None:
            return value
        if not np.isfinite(value):
            raise ScenarioError(f"{self.key(name)!r} must be finite, got {value}")
        if minimum is not None and (value < minimum or (strict and value == minimum)):
            sign = ">" if strict else ">="
            raise ScenarioError(f"{self.key(name)!r} must be {sign} {minimum}, got {value}")
        return float(value)

    def vector(self, name: str, length: int, default: Any = ...) -> np.ndarray:
        value = self.get(name, list, default)
        if value is None:
            return value
        arr = (
            np.asarray(value, dtype=float)
            if all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
            else None
        )
        if arr is None or arr.shape != (length,) or not np.all(np.isfinite(arr)):
            raise ScenarioError(f"{self.key(name)!r} must be {length} numbers, got {value!r}")
        return arr

    def table(self, name: str, required: bool = True) -> _Table:
        self.used.add(name)
        if name not in self.data:
            if required:
                raise ScenarioError(f"missing table [{self.key(name)}]")
            return _Table({}, self.key(name))
        return _Table(self.data[name], self.key(name))

    def done(self) -> None:
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            where = f"in [{self.path}]" if self.path else "at the top level"
            raise ScenarioError(f"unknown key(s) {unknown} {where}")


@dataclass
class BaseSpec:
    kind: str
    preset: str = ""
    seed: int = 0
    hs: float | None = None  # significant wave height override (m), preset only
    file: str = ""
    format: str = ""
    options: dict = field(default_factory=dict)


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

    @property
    def torque_level(self) -> bool:
        return self.controller in TORQUE_CONTROLLERS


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
    noise: dict[str, float]
    methods: list[str]


@dataclass
class Scenario:
    """A checked scenario (see the module docstring and the shipped TOML files)."""

    name: str
    description: str
    robot: str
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
    plant_substeps: int = 10  # RK4 substeps per control tick of the torque plant
    wrench: WrenchSpec | None = None  # external wrench on the arm (Chapter 6)

    @property
    def dt(self) -> float:
        return 1.0 / self.rate

    def shortened(self, duration: float, tuning_duration: float | None = None) -> Scenario:
        """A copy that stops after ``duration`` seconds (the task keeps its timing and is cut
        short) with tuning runs no longer than that, e.g. for tests or a quick look."""
        import copy

        short = copy.deepcopy(self)
        short.duration = min(duration, self.duration)
        short.skip = min(self.skip, 0.2 * short.duration)
        if short.tuning is not None:
            short.tuning.duration = tuning_duration or min(short.tuning.duration, short.duration)
        return short


def _base(table: _Table) -> BaseSpec:
    kind = table.get("kind", str)
    if kind not in BASE_KINDS:
        raise ScenarioError(f"'{table.key('kind')}' must be one of {BASE_KINDS}, got {kind!r}")
    spec = BaseSpec(kind)
    if kind == "preset":
        from swell.motion import PRESETS

        spec.preset = table.get("preset", str)
        if spec.preset not in PRESETS:
            raise ScenarioError(
                f"'{table.key('preset')}': unknown preset {spec.preset!r}; "
                f"presets: {sorted(PRESETS)}"
            )
        spec.seed = table.get("seed", int, 0)
        spec.hs = table.number("hs", None, minimum=0.0, strict=True)
    elif kind == "file":
        spec.file = table.get("file", str)
        spec.format = table.get("format", str)
    else:
        spec.options = dict(table.get("options", dict, {}))
    table.done()
    return spec


def _reference(table: _Table) -> ReferenceSpec:
    kind = table.get("kind", str)
    if kind not in REFERENCE_KINDS:
        raise ScenarioError(f"'{table.key('kind')}' must be one of {REFERENCE_KINDS}, got {kind!r}")
    rpy = table.vector("rpy", 3, [0.0, 0.0, 0.0])
    if kind == "line":
        start = table.vector("start", 3)
        end = table.vector("end", 3)
        t0 = table.number("t_start", 0.0, minimum=0.0)
        length = table.number("duration", minimum=0.0, strict=True)
        points, times = np.array([start, end]), np.array([t0, t0 + length])
    elif kind == "shuttle":  # back and forth along a line, pausing at each end
        start = table.vector("start", 3)
        end = table.vector("end", 3)
        t0 = table.number("t_start", 0.0, minimum=0.0)
        leg = table.number("leg", minimum=0.0, strict=True)
        pause = table.number("pause", 0.0, minimum=0.0)
        legs = table.get("legs", int)
        if legs < 1:
            raise ScenarioError(f"'{table.key('legs')}' must be >= 1, got {legs}")
        points, times = [start], [t0]
        for k in range(legs):
            target = end if k % 2 == 0 else start
            points.append(target)
            times.append(times[-1] + leg)
            if pause > 0 and k < legs - 1:
                points.append(target)
                times.append(times[-1] + pause)
        points, times = np.array(points), np.array(times)
    elif kind == "waypoints":
        raw = table.get("points", list)
        points = np.asarray(raw, dtype=float)
        if points.ndim != 2 or points.shape[1] != 3:
            raise ScenarioError(f"'{table.key('points')}' must be a list of [x, y, z] points")
        times = np.asarray(table.get("times", list), dtype=float)
        if times.shape != (len(points),) or np.any(np.diff(times) <= 0):
            raise ScenarioError(
                f"'{table.key('times')}' must give one strictly increasing time per point"
            )
    else:
        points = table.vector("position", 3)[None]
        times = np.zeros(1)
    table.done()
    return ReferenceSpec(kind, points, times, rpy)


def _gravity_sign(table) -> float:
    value = table.number("gravity_sign", 1.0)
    if value not in (1.0, -1.0):
        raise ScenarioError(f"{table.key('gravity_sign')!r} must be 1 or -1, got {value}")
    return value


def _method(table: _Table, index: int) -> MethodSpec:
    spec = MethodSpec(table.get("name", str), table.get("controller", str))
    if spec.controller not in CONTROLLERS:
        raise ScenarioError(
            f"'{table.key('controller')}' must be one of {CONTROLLERS}, got {spec.controller!r}"
        )
    spec.label = table.get("label", str, spec.name)
    if spec.controller == "ejtm":
        spec.gamma = table.number("gamma", 0.0, minimum=0.0)
        spec.alpha = table.number("alpha", 0.8, minimum=0.0)
        spec.beta = table.number("beta", 0.1, minimum=0.0)
        spec.joint_limits = table.get("joint_limits", bool, True)
        spec.gravity_sign = _gravity_sign(table)
        horizon = table.get("horizon", int, 0)
        if horizon < 0:
            raise ScenarioError(f"'{table.key('horizon')}' must be >= 0 steps, got {horizon}")
        spec.horizon = horizon
    elif spec.controller in TORQUE_CONTROLLERS:
        spec.gamma = table.number("gamma", 0.5, minimum=0.0)
        if spec.controller == "pjtm":
            spec.gravity_sign = _gravity_sign(table)
            horizon = table.get("horizon", int, 0)
            if horizon < 0:
                raise ScenarioError(f"'{table.key('horizon')}' must be >= 0 steps, got {horizon}")
            spec.horizon = horizon
        else:
            spec.tuned = table.get("tuned", bool, False)
    elif spec.controller == "peec":
        horizon = table.get("horizon", int)
        if horizon < 1:
            raise ScenarioError(f"'{table.key('horizon')}' must be >= 1 step, got {horizon}")
        spec.horizon = horizon
        spec.G = table.number("G", 1.0, minimum=0.0, strict=True)
        spec.Q = table.number("Q", 1e-3, minimum=0.0)
        spec.constrained = table.get("constrained", bool, True)
    else:
        spec.tuned = table.get("tuned", bool, False)
    table.done()
    return spec


def _wrench(table: _Table) -> WrenchSpec:
    mass = table.number("payload_mass", None, minimum=0.0)
    if mass is not None and "force" in table.data:
        raise ScenarioError(
            f"give either '{table.key('payload_mass')}' or '{table.key('force')}', not both"
        )
    force = np.zeros(3) if mass is not None else table.vector("force", 3)
    moment = table.vector("moment", 3, [0.0, 0.0, 0.0])
    frame = table.get("frame", str, "")
    expressed_in = table.get("expressed_in", str, "world")
    if expressed_in not in WRENCH_FRAMES:
        raise ScenarioError(
            f"'{table.key('expressed_in')}' must be one of {WRENCH_FRAMES}, got {expressed_in!r}"
        )
    if mass is not None and expressed_in != "world":
        raise ScenarioError(f"'{table.key('payload_mass')}' is a weight: expressed_in = 'world'")
    table.done()
    return WrenchSpec(force, moment, frame, expressed_in, mass)


def parse_scenario(data: dict, source: str = "") -> Scenario:
    """A ``Scenario`` from the parsed TOML ``data``; ``ScenarioError`` naming any bad key."""
    top = _Table(data, "")
    name = top.get("name", str)
    robot = top.get("robot", str)
    if robot not in BUILTIN:
        raise ScenarioError(f"'robot': unknown robot {robot!r}; built-in robots: {list(BUILTIN)}")
    rate = top.number("rate", minimum=0.0, strict=True)
    duration = top.number("duration", minimum=0.0, strict=True)

    forecast = top.table("forecast", required=False)
    model = forecast.get("model", str, "arma:5,0")
    window = forecast.get("window", int, 100)
    options = {"kalman": forecast.get("kalman", bool, True)}
    forecast.done()

    sensor_t = top.table("sensor", required=False)
    sensor = {
        key: sensor_t.number(key, 0.0, minimum=0.0)
        for key in (
            "latency",
            "position_noise",
            "angle_noise",
            "linear_velocity_noise",
            "angular_velocity_noise",
        )
    }
    sensor["seed"] = sensor_t.get("seed", int, 0)
    sensor_t.done()

    plant = top.table("plant", required=False)
    plant_lag = plant.number("lag", 0.0, minimum=0.0)
    plant_delay = plant.get("delay_steps", int, 0)
    if plant_delay < 0:
        raise ScenarioError(f"'plant.delay_steps' must be >= 0, got {plant_delay}")
    substeps = plant.get("substeps", int, 10)
    if substeps < 1:
        raise ScenarioError(f"'plant.substeps' must be >= 1, got {substeps}")
    plant.done()

    pd_t = top.table("pd", required=False)  # Eq. 5.20 gains, Table 5.1 (ko: see acceleration.py)
    pd = {
        k: pd_t.number(k, d, minimum=0.0)
        for k, d in (("kp", 30.0), ("kv", 12.0), ("ko", 30.0), ("kw", 12.0))
    }
    pd_t.done()

    limits = top.table("limits", required=False)
    rpm = limits.number("joint_speed_rpm", None, minimum=0.0, strict=True)
    limits.done()

    pid_t = top.table("pid", required=False)
    pid = {k: pid_t.number(k, d, minimum=0.0) for k, d in (("kp", 10.0), ("ki", 3.0), ("ko", 10.0))}
    pid["ki_orientation"] = pid_t.number("ki_orientation", 1.0, minimum=0.0)
    pid_t.done()

    raw_methods = top.get("methods", list)
    if not raw_methods:
        raise ScenarioError("'methods' must list at least one method")
    methods = [_method(_Table(m, f"methods[{i}]"), i) for i, m in enumerate(raw_methods)]
    names = [m.name for m in methods]
    if len(set(names)) != len(names):
        raise ScenarioError(f"'methods': method names must be unique, got {names}")

    tuning = None
    if "tuning" in data:
        t = top.table("tuning")
        pid_tuned = any(m.tuned and not m.torque_level for m in methods)
        grid = [] if not pid_tuned else ...
        tuning = TuningSpec(
            kp=[float(v) for v in t.get("kp", list, grid)],
            ki=[float(v) for v in t.get("ki", list, grid)],
            ko=[float(v) for v in t.get("ko", list, grid)],
            duration=t.number("duration", duration, minimum=0.0, strict=True),
            gamma=[float(v) for v in t.get("gamma", list, [])],
        )
        if any(m.tuned and m.torque_level for m in methods):
            if not tuning.gamma or min(tuning.gamma) < 0:
                raise ScenarioError(
                    "'tuning.gamma' must list the null-space damping values (>= 0) to try for "
                    "the tuned WLN baseline"
                )
        t.done()
    if any(m.tuned for m in methods) and tuning is None:
        raise ScenarioError("a method has 'tuned = true' but the scenario has no [tuning] table")

    sweep = None
    if "sweep" in data:
        s = top.table("sweep")
        noise_t = s.table("noise", required=False)
        noise = {
            key: noise_t.number(key, 0.0, minimum=0.0)
            for key in (
                "position_noise",
                "angle_noise",
                "linear_velocity_noise",
                "angular_velocity_noise",
            )
        }
        noise_t.done()
        sweep_methods = [str(v) for v in s.get("methods", list)]
        unknown = [m for m in sweep_methods if m not in names]
        if unknown:
            raise ScenarioError(f"'sweep.methods': {unknown} are not in 'methods' ({names})")
        sweep = SweepSpec([float(v) for v in s.get("latency_ms", list)], noise, sweep_methods)
        s.done()

    wrench = _wrench(top.table("wrench")) if "wrench" in data else None
    for m in methods:
        if m.controller == "ejtm" and wrench is None:
            raise ScenarioError(f"method {m.name!r} is EJTM: the scenario needs a [wrench] table")
        if m.controller == "pjtm" and wrench is not None:
            raise ScenarioError(
                f"method {m.name!r}: PJTM does not model an external wrench; use controller = "
                "'ejtm' (with horizon > 0 for EJTM + PJTM)"
            )

    baseline = top.get("baseline", str, names[0])
    if baseline not in names:
        raise ScenarioError(f"'baseline' {baseline!r} is not one of the methods {names}")
    scenario = Scenario(
        name=name,
        description=top.get("description", str, ""),
        robot=robot,
        rate=rate,
        duration=duration,
        warmup=top.number("warmup", 2.0, minimum=0.0),
        skip=top.number("skip", 1.0, minimum=0.0),
        base=_base(top.table("base")),
        reference=_reference(top.table("reference")),
        forecast_model=model,
        forecast_window=window,
        forecast_options=options,
        sensor=sensor,
        plant_lag=plant_lag,
        plant_delay_steps=plant_delay,
        joint_speed_cap=None if rpm is None else rpm * 2 * np.pi / 60,
        pid=pid,
        methods=methods,
        tuning=tuning,
        sweep=sweep,
        baseline=baseline,
        source=source,
        pd=pd,
        plant_substeps=substeps,
        wrench=wrench,
    )
    top.done()
    return scenario


def shipped_scenarios() -> list[str]:
    """Names of the scenarios shipped with swell."""
    files = resources.files(SCENARIO_PACKAGE).iterdir()
    return sorted(f.name[:-5] for f in files if f.name.endswith(".toml"))


def load_scenario_data(name_or_path: str | Path) -> tuple[dict, str]:
    """The TOML data of a shipped scenario (by name) or a user's file (by path), and its source.

    The data is not checked yet: :func:`parse_scenario` does that (``swell sweep`` edits it
    first).
    """
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise FileNotFoundError(f"scenario file not found: {path}")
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
