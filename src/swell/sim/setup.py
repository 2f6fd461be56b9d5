"""What the runs of one scenario share: the base motion, the task, the check that the task is
reachable, and the forecaster.

``ScenarioRunner`` (``swell.sim.study``) builds these once per scenario and runs every method on
them, so every method is compared on the same base motion and the same task.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from swell.errors import ScenarioError, UnreachableError
from swell.robots import Robot
from swell.robots.ik import solve_ik
from swell.sim.reference import Waypoints
from swell.sim.scenario import Scenario

if TYPE_CHECKING:
    from swell.motion import BaseTrajectory


def build_base(scenario: Scenario, duration: float) -> BaseTrajectory:
    """The base motion (a ``BaseTrajectory`` at the control rate) covering ``duration`` s.

    Generated motion is generated that long (a hand-moved board is held still after its
    script); a motion log is read with the scenario's reader options, recentred
    (``base.recentre``, ``swell.motion.recentre``) and used whole, and must cover at least the
    warm-up and the scenario's duration (``ScenarioError`` naming ``base.file``)."""
    from swell.motion import PRESETS, generate, read
    from swell.motion.recentre import recentre
    from swell.motion.scripted import hand_moved_board, relative_target

    spec = scenario.base
    rate = scenario.rate
    if spec.kind == "preset":
        config = PRESETS[spec.preset]
        if spec.hs is not None:  # a rougher or calmer sea of the same kind
            config = replace(config, spectrum=replace(config.spectrum, hs=spec.hs))
        return generate(config, duration=duration, rate=rate, seed=spec.seed)
    if spec.kind == "relative_target":
        return relative_target(duration, rate=rate, **spec.options)
    if spec.kind == "hand_moved_board":
        board = hand_moved_board(rate=rate, **spec.options)
        if board.t[-1] < duration:
            return pad_still(board, duration, rate)
        return board
    if spec.kind == "still":
        return pad_still(None, duration, rate)
    trajectory = read(spec.file, spec.format, **spec.reader)
    if not hasattr(trajectory, "sample"):
        trajectory = trajectory.to_trajectory()
    trajectory = recentre(trajectory, spec.recentre)  # base.recentre: on the mean pose by default
    covered = float(trajectory.t[-1] - trajectory.t[0])
    # the least a run needs; the loop checks the horizon and latency on top (sample_ticks)
    controlled = scenario.warmup + scenario.duration
    if covered < controlled - 1e-9:
        raise ScenarioError(
            f"'base.file' {spec.file} covers {covered:.3f} s of motion, shorter than the run's "
            f"warm-up + duration ({scenario.warmup:g} s + {scenario.duration:g} s): give a "
            "longer log or a shorter 'duration'",
            "base.file",
        )
    return trajectory.resample(rate)


def pad_still(trajectory: BaseTrajectory | None, duration: float, rate: float) -> BaseTrajectory:
    """``trajectory`` followed by rest at its last pose until ``duration`` (or rest throughout)."""
    from swell.motion import BaseTrajectory

    t = np.arange(0.0, duration + 0.5 / rate, 1.0 / rate)
    n = t.size
    pos, quat = np.zeros((n, 3)), np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
    tw, acc = np.zeros((n, 6)), np.zeros((n, 6))
    meta = {"source": "still base", "measured_dofs": []}
    if trajectory is not None:
        m = len(trajectory)
        pos[:m], quat[:m] = trajectory.position, trajectory.quaternion
        tw[:m], acc[:m] = trajectory.twist_world, trajectory.acceleration_world
        pos[m:], quat[m:] = trajectory.position[-1], trajectory.quaternion[-1]
        meta = dict(trajectory.metadata)
        meta["policies"] = [*meta.get("policies", []), f"held still after {trajectory.t[-1]} s"]
    return BaseTrajectory(t, pos, quat, tw, acc, metadata=meta)


def build_reference(scenario: Scenario) -> Waypoints:
    ref = scenario.reference
    rotation = pin.rpy.rpyToMatrix(*ref.rpy)
    times = ref.times if len(ref.times) > 1 else np.array([0.0])
    return Waypoints(ref.points, times, rotation)


def check_reachable(scenario: Scenario, robot: Robot, base: BaseTrajectory) -> None:
    """Every waypoint of the task must be reachable from the base's pose at that time.

    ``ScenarioError`` names the key of the first unreachable point.
    """
    ref = scenario.reference
    rotation = pin.rpy.rpyToMatrix(*ref.rpy)
    if ref.kind in ("line", "shuttle"):  # the ends alternate; name them by key
        names = [
            "reference.start" if i % 2 == 0 else "reference.end" for i in range(len(ref.points))
        ]
        if ref.kind == "shuttle":
            names = [
                "reference.start" if np.allclose(p, ref.points[0]) else "reference.end"
                for p in ref.points
            ]
    elif ref.kind == "fixed":
        names = ["reference.position"]
    else:
        names = [f"reference.points[{i}]" for i in range(len(ref.points))]
    q = robot.home
    for point, time, key in zip(ref.points, ref.times, names, strict=True):
        t_abs = base.t[0] + scenario.warmup + min(time, scenario.duration)
        t_abs = min(t_abs, base.t[-1])
        T_world_base = base.pose(t_abs)
        target = T_world_base.actInv(pin.SE3(rotation, point))
        try:
            q = solve_ik(robot, target, q_init=q, what=f"'{key}'")
        except UnreachableError as exc:
            raise ScenarioError(
                f"{exc}: the task leaves the workspace of {robot.name!r}; move '{key}'"
            ) from exc


def forecaster_factory(scenario: Scenario) -> Callable[[], object]:
    from swell.forecast.pose import PoseForecaster
    from swell.forecast.specs import parse_spec

    model = scenario.forecast_model
    arma = model != "perfect" and parse_spec(model).family == "arma"  # "ar:P" is ARMA(P, 0)
    options = dict(scenario.forecast_options) if arma else {}
    window = scenario.forecast_window

    def make() -> object:
        return PoseForecaster(model, window=window, dt=scenario.dt, **options)

    return make
