"""The checked scenario as dataclasses: ``Scenario`` and the specs of its tables (the task's
``ReferenceSpec``, each method's ``MethodSpec``, the Chapter 6 ``WrenchSpec``, the baselines'
``TuningSpec``, the latency study's ``SweepSpec``), with the checks a run's length must pass.

The file is read into these by :func:`swell.sim.scenario.parse_scenario`.
"""

from __future__ import annotations

import copy
import math
import numbers
from dataclasses import dataclass, field

import numpy as np

from swell.errors import ScenarioError
from swell.robots import RobotFile
from swell.sim.controllers import REGISTRY
from swell.sim.scenario_base import BaseSpec

__all__ = [
    "CONTROLLERS",
    "TORQUE_CONTROLLERS",
    "MethodSpec",
    "ReferenceSpec",
    "Scenario",
    "SweepSpec",
    "TuningSpec",
    "WrenchSpec",
    "check_seconds",
    "check_skip",
    "online_forecast",
]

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
        return online_forecast(self.methods, self.forecast_model)

    def shortened(self, duration: float, tuning_duration: float | None = None) -> Scenario:
        """A copy that runs for at most ``duration`` seconds (a scenario already shorter is
        kept whole), e.g. for tests or a batch of quick looks; see ``with_duration``."""
        check_seconds(duration, "duration")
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
        check_seconds(duration, "duration")
        out = copy.deepcopy(self)
        out.duration = float(duration)
        if out.duration < self.duration:
            out.skip = min(self.skip, 0.2 * out.duration)
        check_skip(out.skip, out.duration, "the run's 'duration'", "duration")
        out.data.update(duration=out.duration, skip=out.skip)
        if out.tuning is not None:
            if tuning_duration is not None:
                check_seconds(tuning_duration, "tuning.duration")
            out.tuning.duration = tuning_duration or min(out.tuning.duration, out.duration)
            out.data.setdefault("tuning", {})["duration"] = out.tuning.duration
        return out


def check_seconds(value: object, key: str) -> None:
    """``value`` must be a positive, finite number of seconds (``ScenarioError`` naming key)."""
    number = isinstance(value, numbers.Real) and not isinstance(value, bool)
    if not number or not math.isfinite(value) or value <= 0:
        message = f"'{key}' must be a positive, finite number of seconds, got {value!r}"
        raise ScenarioError(message, key)


def check_skip(skip: float, duration: float, what: str, key: str) -> None:
    """The metrics leave out the first ``skip`` seconds: the run (its length named ``what``)
    must last longer (``ScenarioError`` naming ``key``)."""
    if skip >= duration:
        raise ScenarioError(
            f"'skip' = {skip:g} s is not shorter than {what} = {duration:g} s: the metrics leave "
            "out the first 'skip' seconds (the start-up transient), so nothing would be left to "
            "measure",
            key,
        )


def online_forecast(methods: list[MethodSpec], forecast_model: str) -> bool:
    """Whether a method of the scenario forecasts the base with an online forecaster."""
    return forecast_model != "perfect" and any(m.horizon > 0 for m in methods)
