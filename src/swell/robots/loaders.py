"""Loading robots: the built-in models by name, and any user URDF or MJCF file."""

from __future__ import annotations

import importlib.metadata
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
import pinocchio as pin

from swell.errors import RobotModelError
from swell.robots.blasting import add_virtual_ball_joint
from swell.robots.custom import RobotFile
from swell.robots.files import lock_joints, read_model, visual_loader
from swell.robots.model import Robot

LIBRARY = Path(__file__).resolve().parent / "library"


def _from_model_file(
    path: str | Path,
    ee_frame: str,
    name: str | None,
    kind: str,
    build: Callable,
    locked_joints: Mapping[str, float] | None,
    visual: Callable[[pin.Model], pin.GeometryModel],
) -> Robot:
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{kind} file not found: {path}")
    model = read_model(path, kind, build)
    source = str(path)
    if locked_joints:
        model = lock_joints(model, locked_joints, label=name or str(path))
        locked = ", ".join(f"{k} = {v:g}" for k, v in locked_joints.items())
        source += f" (locked: {locked})"
    robot = Robot(model, ee_frame, name or model.name, source=source, visual_loader=visual)
    robot.model_file, robot.locked_joints = str(path.resolve()), dict(locked_joints or {})
    return robot


def from_urdf(
    path: str | Path,
    ee_frame: str,
    name: str | None = None,
    locked_joints: Mapping[str, float] | None = None,
) -> Robot:
    """A ``Robot`` from a URDF file, with ``ee_frame`` (a link or frame name) as end-effector.

    ``locked_joints``: joint name -> position (rad or m) of joints to fix (a gripper's fingers),
    removed from the controlled joints by ``pinocchio.buildReducedModel`` (``lock_joints``).
    Continuous joints become joints without position limits (``swell.robots.coordinates``).
    The robot's ``visual_model`` reads the URDF's visual meshes on first use (``package://``
    paths are looked for in the file's folder and those above it).

    Raises ``FileNotFoundError`` if the file does not exist and ``RobotModelError`` if it does
    not parse, has no frame ``ee_frame`` or no joint named in ``locked_joints``.
    """
    path = Path(path)
    build, visual = pin.buildModelFromUrdf, visual_loader(path, "URDF")
    return _from_model_file(path, ee_frame, name, "URDF", build, locked_joints, visual)


def from_mjcf(
    path: str | Path,
    ee_frame: str,
    name: str | None = None,
    locked_joints: Mapping[str, float] | None = None,
) -> Robot:
    """A ``Robot`` from a MuJoCo MJCF file (read by Pinocchio), ``ee_frame`` as end-effector;
    ``locked_joints`` as in ``from_urdf``.

    MJCF angles follow MuJoCo's ``<compiler angle=...>`` (degrees unless the file says radian).
    """
    path = Path(path)
    build, visual = pin.buildModelFromMJCF, visual_loader(path, "MJCF")
    return _from_model_file(path, ee_frame, name, "MJCF", build, locked_joints, visual)


def from_file(
    path: str | Path,
    ee_frame: str,
    name: str | None = None,
    locked_joints: Mapping[str, float] | None = None,
) -> Robot:
    """A ``Robot`` from a URDF (``.urdf``) or MJCF (``.xml``/``.mjcf``) file."""
    suffix = Path(path).suffix.lower()
    if suffix == ".urdf":
        return from_urdf(path, ee_frame, name, locked_joints)
    if suffix in (".xml", ".mjcf"):
        return from_mjcf(path, ee_frame, name, locked_joints)
    raise RobotModelError(
        f"unknown robot file type {suffix!r} for {path}: expected .urdf, .xml or .mjcf",
        robot=str(path),
    )


def example_robot_data_path(relative: str) -> Path:
    """Path of a file shipped by the ``example-robot-data`` wheel (under its cmeel prefix)."""
    try:
        files = importlib.metadata.files("example-robot-data") or []
    except importlib.metadata.PackageNotFoundError as exc:
        raise FileNotFoundError("the example-robot-data package is not installed") from exc
    for f in files:
        if str(f).endswith(relative):
            return Path(f.locate())
    raise FileNotFoundError(f"example-robot-data has no file ending in {relative!r}")


# Rethink's "neutral" pose for Sawyer, and bent, well-conditioned poses for the others
SAWYER_HOME = (0.0, -1.18, 0.0, 2.18, 0.0, 0.57, 3.3161)
UR3_HOME = (0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0)
ROBOLINK_HOME = (0.0, 0.5, 1.2, 0.0, 0.9, 0.0)


def _with_home(robot: Robot, home: tuple[float, ...]) -> Robot:
    robot.home = robot.check_q(np.array(home), "home")
    return robot


def _sawyer() -> Robot:
    return _with_home(from_urdf(LIBRARY / "sawyer.urdf", "right_hand", "sawyer"), SAWYER_HOME)


# Universal Robots UR3 datasheet: joint torques 56, 56, 28, 12, 12, 12 N m; speeds 180 deg/s for
# the base, shoulder and elbow and 360 deg/s for the wrists. The example-robot-data UR3 file
# carries the UR5's effort and speed figures (330/150/54 N m, 2.16/3.15/3.2 rad/s); swell
# replaces them with the UR3's own.
UR3_EFFORT = (56.0, 56.0, 28.0, 12.0, 12.0, 12.0)
UR3_VELOCITY = (np.pi, np.pi, np.pi, 2 * np.pi, 2 * np.pi, 2 * np.pi)


def _ur3() -> Robot:
    path = example_robot_data_path("ur_description/urdf/ur3_robot.urdf")
    try:
        model = pin.buildModelFromUrdf(str(path))
    except (RuntimeError, ValueError) as exc:
        raise RobotModelError(f"could not parse URDF {path}: {exc}", robot="ur3") from exc
    # Pinocchio 4 keeps lower and upper velocity/effort bounds; set both sides consistently
    model.upperEffortLimit = np.array(UR3_EFFORT)
    model.lowerEffortLimit = -np.array(UR3_EFFORT)
    model.effortLimit = np.array(UR3_EFFORT)
    model.upperVelocityLimit = np.array(UR3_VELOCITY)
    model.lowerVelocityLimit = np.array(UR3_VELOCITY)
    model.velocityLimit = np.array(UR3_VELOCITY)
    return Robot(
        model,
        "tool0",
        "ur3",
        source=f"example-robot-data {path.name} + UR3 datasheet",
        home=np.array(UR3_HOME),
        visual_loader=visual_loader(path, "URDF"),
    )


def _robolink() -> Robot:
    robot = from_urdf(LIBRARY / "robolink.urdf", "link6_tool", "robolink")
    return _with_home(robot, ROBOLINK_HOME)


def _robolink_blasting(nozzle_offset: float = 0.1) -> Robot:
    return add_virtual_ball_joint(_robolink(), offset=nozzle_offset, name="robolink_blasting")


BUILTIN: dict[str, Callable[..., Robot]] = {
    "sawyer": _sawyer,
    "ur3": _ur3,
    "robolink": _robolink,
    "robolink_blasting": _robolink_blasting,
}


def load(name: str | RobotFile, **options: float) -> Robot:
    """A built-in robot by name (``sawyer``, ``ur3``, ``robolink`` or ``robolink_blasting``),
    or the robot a ``RobotFile`` describes (a scenario's ``[robot]`` table).

    Options go to the model's builder (``robolink_blasting`` takes ``nozzle_offset`` in m, the
    distance from the nozzle outlet {6} to the virtual end-effector, default 0.1).
    """
    if isinstance(name, RobotFile):
        return name.load()
    if name not in BUILTIN:
        raise RobotModelError(
            f"unknown robot {name!r}; built-in robots: {', '.join(BUILTIN)}", robot=name
        )
    try:
        return BUILTIN[name](**options)
    except TypeError as exc:
        raise RobotModelError(f"bad options for robot {name!r}: {exc}", robot=name) from exc
