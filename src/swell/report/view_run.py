"""A run folder read back for the 3-D view: the robot it ran and each method's logged motion.

What ``swell run`` leaves (``swell.report.outputs.write_run``) and the view reads:

- ``timeseries.npz``: per method ``METHOD/t``, ``METHOD/q``, ``METHOD/ee_position``,
  ``METHOD/position_error``, ``METHOD/base_position`` (n, 3), ``METHOD/base_rotation``
  (n, 3, 3) and ``METHOD/reference_position`` (n, 3), world frame (``RunLog.arrays``);
- ``robot.json``: which robot ran (``robot_description``), so the view rebuilds the same
  Pinocchio model: a built-in by name, or the URDF/MJCF file it was loaded from, checked
  against the logged joint names.

A folder that lacks any of these gives an ``InvalidArgumentError`` that says what is missing and
what writes it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from swell.errors import InvalidArgumentError, RobotModelError
from swell.robots import Robot

ROBOT_FILE = "robot.json"
TIMESERIES_FILE = "timeseries.npz"
NEEDED = ("t", "q", "ee_position", "base_position", "base_rotation")


def robot_description(robot: Robot) -> dict:
    """What ``robot.json`` holds: the robot's name, the file or description it was loaded from
    (``Robot.source``), its end-effector frame and joint names, and for a robot read from a
    file the file itself and the joints locked in it (``Robot.model_file``,
    ``Robot.locked_joints``)."""
    source = robot.source
    if source and Path(source).is_file():
        source = str(Path(source).resolve())
    doc = {
        "name": robot.name,
        "source": source,
        "ee_frame": robot.ee_frame,
        "joint_names": list(robot.joint_names),
    }
    if robot.model_file:
        doc["model_file"] = robot.model_file
        doc["locked_joints"] = {k: float(v) for k, v in robot.locked_joints.items()}
    return doc


def robot_from_description(doc: dict, where: str = ROBOT_FILE) -> Robot:
    """The ``Robot`` a ``robot_description`` names: the built-in of that name, else the model
    file of its ``source``; ``RobotModelError`` if neither exists or its joints differ."""
    from swell.robots import BUILTIN, load
    from swell.robots.loaders import from_file

    name, source = str(doc.get("name", "")), str(doc.get("source", ""))
    model_file = str(doc.get("model_file", ""))
    if name in BUILTIN:
        robot = load(name)
    elif model_file and Path(model_file).is_file():
        locked = {str(k): float(v) for k, v in dict(doc.get("locked_joints", {})).items()}
        robot = from_file(model_file, str(doc.get("ee_frame", "")), name or None, locked or None)
    elif source and Path(source).is_file():  # a folder written before model_file was kept
        robot = from_file(source, str(doc.get("ee_frame", "")), name or None)
    else:
        raise RobotModelError(
            f"{where}: robot {name!r} is not built in and its model file "
            f"{model_file or source!r} is not there; give the robot with --robot NAME",
            robot=name,
        )
    logged = list(doc.get("joint_names", robot.joint_names))
    if logged != list(robot.joint_names):
        raise RobotModelError(
            f"{where}: the run's robot {name!r} had joints {logged}, the model loaded now has "
            f"{robot.joint_names}",
            robot=name,
        )
    return robot


@dataclass(frozen=True)
class MethodMotion:
    """One method's logged motion: n ticks of time (s), joint positions, end-effector and
    reference positions (world, m), base pose ``T_world_base`` (position, rotation) and the
    position error (reference - actual, world, m; None if not logged)."""

    name: str
    t: np.ndarray
    q: np.ndarray
    ee_position: np.ndarray
    base_position: np.ndarray
    base_rotation: np.ndarray
    reference_position: np.ndarray | None
    position_error: np.ndarray | None

    @property
    def n(self) -> int:
        return len(self.t)


@dataclass(frozen=True)
class RunMotion:
    """A run folder read back: its scenario name, robot and each method's motion."""

    run_dir: Path
    scenario: str
    robot: Robot
    methods: dict[str, MethodMotion]


def load_run_motion(
    run_dir: str | Path, robot: Robot | None = None, methods: list[str] | None = None
) -> RunMotion:
    """Read ``run_dir`` for the view (module docstring).

    ``robot`` replaces the one ``robot.json`` names (a folder written before it existed);
    ``methods`` picks entries (default: every method but sweep entries, ``METHOD@...``, unless
    there are only those).
    """
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise InvalidArgumentError(f"RUN_DIR {str(run_dir)!r} is not a folder", "run_dir")
    series_path = run_dir / TIMESERIES_FILE
    if not series_path.is_file():
        raise InvalidArgumentError(
            f"RUN_DIR {str(run_dir)!r} has no {TIMESERIES_FILE}: not the folder of a `swell run` "
            "(which writes it), or a run that kept a summary log only",
            "run_dir",
        )
    with np.load(series_path) as npz:
        arrays = {key: npz[key] for key in npz.files}
    by_method: dict[str, dict[str, np.ndarray]] = {}
    for key, value in arrays.items():
        method, _, signal = key.rpartition("/")
        by_method.setdefault(method, {})[signal] = value
    chosen = _choose(list(by_method), methods, series_path)
    motions = {name: _motion(name, by_method[name], series_path) for name in chosen}
    scenario = _scenario_name(run_dir)
    if robot is None:
        robot = _run_robot(run_dir)
    for motion in motions.values():
        if motion.q.shape[1] != robot.nv:  # logs hold joint positions (nv), not q (nq)
            raise InvalidArgumentError(
                f"{series_path}: method {motion.name!r} logged {motion.q.shape[1]} joint "
                f"positions, robot {robot.name!r} has {robot.nv}",
                "robot",
            )
    return RunMotion(run_dir, scenario, robot, motions)


def _choose(available: list[str], methods: list[str] | None, where: Path) -> list[str]:
    available = [m for m in available if m]
    if not available:
        raise InvalidArgumentError(f"{where} holds no method's time series", "run_dir")
    if methods:
        unknown = [m for m in methods if m not in available]
        if unknown:
            raise InvalidArgumentError(
                f"{where}: no method(s) {unknown}; the run has {available}", "methods"
            )
        return list(methods)
    overview = [m for m in available if "@" not in m]
    return overview or available


def _motion(name: str, signals: dict[str, np.ndarray], where: Path) -> MethodMotion:
    missing = [s for s in NEEDED if s not in signals]
    if missing:
        raise InvalidArgumentError(
            f"{where}: method {name!r} logged no {', '.join(missing)}; the view needs the base "
            "motion and joint positions of a full log (swell.sim.log.RunLog.arrays)",
            "run_dir",
        )
    return MethodMotion(
        name=name,
        t=np.asarray(signals["t"], dtype=float),
        q=np.atleast_2d(np.asarray(signals["q"], dtype=float)),
        ee_position=np.asarray(signals["ee_position"], dtype=float),
        base_position=np.asarray(signals["base_position"], dtype=float),
        base_rotation=np.asarray(signals["base_rotation"], dtype=float),
        reference_position=signals.get("reference_position"),
        position_error=signals.get("position_error"),
    )


def _scenario_name(run_dir: Path) -> str:
    metrics = run_dir / "metrics.json"
    try:
        return str(json.loads(metrics.read_text()).get("scenario", run_dir.name))
    except (OSError, ValueError):
        return run_dir.name


def _run_robot(run_dir: Path) -> Robot:
    path = run_dir / ROBOT_FILE
    if not path.is_file():
        raise InvalidArgumentError(
            f"RUN_DIR {str(run_dir)!r} has no {ROBOT_FILE} (runs written before the 3-D view "
            "lack it): give the robot with --robot NAME",
            "robot",
        )
    try:
        doc = json.loads(path.read_text())
    except ValueError as exc:
        raise InvalidArgumentError(f"{path}: not valid JSON ({exc})", "robot") from exc
    return robot_from_description(doc, str(path))
