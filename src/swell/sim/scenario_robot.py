"""The scenario's ``robot`` key: a built-in robot's name, or a ``[robot]`` table describing the
user's own URDF or MJCF arm (``swell.robots.RobotFile``): its schema and its reading."""

from __future__ import annotations

from pathlib import Path

from swell.errors import InvalidArgumentError, RobotModelError, ScenarioError
from swell.robots import BUILTIN, RobotFile
from swell.sim.schema import Key, TableSchema, read_table


def builtin_robot(value: str | dict, where: str) -> None:
    """A robot name must be a built-in one (a ``[robot]`` table is read by ``ROBOT``)."""
    if isinstance(value, str) and value not in BUILTIN:
        raise ScenarioError(
            f"{where!r}: unknown robot {value!r}; built-in robots: {list(BUILTIN)} (or a "
            "[robot] table with a urdf or mjcf file)",
            where,
        )


ROBOT = TableSchema(
    "robot",
    (
        Key("urdf", "str", None, "a URDF file, relative to the scenario file (give urdf or "
            "mjcf); `package://` meshes are looked for in the folders above it"),
        Key("mjcf", "str", None, "a MuJoCo MJCF file, relative to the scenario file"),
        Key("ee_frame", "str", doc="the end-effector: a link or frame of the file"),
        Key("name", "str", None, "the robot's name (default: the file's name)"),
        Key("locked_joints", "table", {}, "joint name = position (rad or m) of joints held "
            "fixed and not controlled (a gripper's fingers)"),
        Key("velocity_limits", "table", {}, "joint name = speed limit (rad/s or m/s), "
            "replacing the file's"),
        Key("effort_limits", "table", {}, "joint name = torque limit (N m or N), replacing "
            "the file's"),
        Key("position_limits", "table", {}, "joint name = [lower, upper] (rad or m), "
            "replacing the file's (not for continuous joints, which have none)"),
        Key("home", "joint values", None, "where inverse kinematics starts: joint name = "
            "position, or a list of every controlled joint's position (default: mid-range; "
            "continuous joints 0)"),
    ),
    "Your own robot: a `[robot]` table in place of a built-in name (`robot = \"sawyer\"`). "
    "Continuous joints have no position limit; joint values are positions in rad or m.",
)  # fmt: skip


def robot_spec(value: str | dict, source: str) -> str | RobotFile:
    """The ``robot`` key: a built-in name as it is, or a ``[robot]`` table as a ``RobotFile``
    whose file is relative to the scenario file (``source``; the current folder without one),
    loaded once here so that a bad file, frame, joint name or value is refused before anything
    runs: ``ScenarioError`` naming the key (``robot.ee_frame``...) and the scenario file."""
    if isinstance(value, str):
        return value
    where = f" in {source}" if source else ""
    try:
        values = read_table(value, ROBOT)
    except ScenarioError as exc:
        raise ScenarioError(f"{exc}{where}", exc.key) from None
    given = [k for k in ("urdf", "mjcf") if values[k] is not None]
    if len(given) != 1:
        message = "give one robot file: 'robot.urdf' or 'robot.mjcf'"
        raise ScenarioError(f"{message}{where}", "robot.urdf")
    folder = Path(source).parent if source and Path(source).is_file() else Path.cwd()
    path = folder / values[given[0]]
    spec = RobotFile(
        path=path,
        format=given[0],
        ee_frame=values["ee_frame"],
        name=values["name"] or "",
        locked_joints=values["locked_joints"],
        velocity_limits=values["velocity_limits"],
        effort_limits=values["effort_limits"],
        position_limits=values["position_limits"],
        home=values["home"],
    )
    try:
        spec.load()
    except InvalidArgumentError as exc:
        key = f"robot.{exc.name}" if exc.name else "robot"
        raise ScenarioError(f"'{key}': {exc}{where}", key) from None
    except RobotModelError as exc:
        raise ScenarioError(f"'robot': {exc}{where}", "robot") from None
    return spec
